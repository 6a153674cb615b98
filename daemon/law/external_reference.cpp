#include "daemon/law/external_reference.h"

#include <sys/random.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <unistd.h>

#include <algorithm>


namespace hdtorque::daemon {

static_assert(kLawReportHarmonics >= static_cast<int>(exchange::kMaxHarmonics),
              "the law reports every harmonic the state block has room for");

void ExternalReference::publish_from_rt(const ReferenceApplied& a) noexcept {
  exchange::State s;
  s.cycle = a.cycle;
  s.sync_time_ns = static_cast<std::uint64_t>(a.sync_ns);
  s.sensor_torque_nm = a.y_nm;
  s.motor_position_rad = a.law.theta_m_rad;
  s.motor_speed_rad_s = a.law.omega_m_rad_s;
  s.applied_torque_nm = a.u_nm;
  s.u_ff_nm = (a.fault_flags & kLawFaultNotControlling) ? 0.0 : a.law.u_afc_nm;
  const std::size_t n = std::min(static_cast<std::size_t>(a.law.harmonic_count), exchange::kMaxHarmonics);
  for (std::size_t i = 0; i < n; ++i) {
    s.afc_amplitude_nm[i] = std::hypot(a.law.harmonic_a_nm[i], a.law.harmonic_b_nm[i]);
    s.afc_harmonic[i] = static_cast<std::uint32_t>(a.law.harmonic_order[i]);
  }
  s.afc_count = static_cast<std::uint32_t>(n);
  s.statusword = a.statusword;
  s.fault_flags = a.fault_flags;
  s.afc_on = a.law.afc_on ? 1u : 0u;
  publish_from_rt(s, a.law.safe_reference_nm);
}

ExternalReference::~ExternalReference() {
  rt_.publish_claim_non_rt(nullptr);  // the RT thread is stopped before the law is destroyed
}

void ExternalReference::collect_retired_non_rt() {
  const std::uint64_t seen = rt_.seen_generation_from_any();
  std::erase_if(retired_, [seen](const Retired& r) { return r.successor_generation <= seen; });
}

void ExternalReference::publish_non_rt(Held next) {
  next.claim->generation = next_generation_++;
  const exchange::Claim* p = next.claim.get();
  if (current_.claim) retired_.push_back(Retired{std::move(current_), p->generation});
  current_ = std::move(next);
  holder_pid_.store(p->command != nullptr ? p->pid : 0, std::memory_order_relaxed);
  rt_.publish_claim_non_rt(p);
}

ClaimOutcome ExternalReference::claim_non_rt(int fd, std::uint32_t pid, std::uint32_t uid, const std::string& axis_name) {
  std::lock_guard<std::mutex> lk(claim_mu_);
  collect_retired_non_rt();
  ClaimOutcome o;
  const std::uint64_t now = cycle_.load(std::memory_order_relaxed);
  if (current_.claim && current_.claim->command != nullptr) {
    const std::uint64_t held_for = now - current_.since_cycle;
    const std::uint32_t stale = stale_.load(std::memory_order_relaxed);
    if (held_for < lease_cycles_ || stale < lease_cycles_) {
      o.kind = ClaimOutcome::Kind::held;
      o.message = "axis " + axis_name + " is claimed by pid " + std::to_string(current_.claim->pid) + " (uid " +
                  std::to_string(current_.uid) + "); the claim is free after " + std::to_string(lease_cycles_) +
                  " cycles without a fresh command (now " + std::to_string(stale) + ")";
      return o;
    }
  }
  if (retired_.size() >= 8) {
    o.kind = ClaimOutcome::Kind::busy;
    o.message = "axis " + axis_name + ": the RT thread has not yet taken the previous claims; try again";
    return o;
  }
  exchange::SegmentResult mr = exchange::map_command_file_non_rt(fd, axis_name, lock_memory_);
  if (!mr.ok) {
    o.kind = ClaimOutcome::Kind::bad_file;
    o.message = mr.message;
    return o;
  }
  std::uint64_t token = 0;
  while (token == 0) {
    if (::getrandom(&token, sizeof token, 0) != static_cast<ssize_t>(sizeof token)) {
      o.kind = ClaimOutcome::Kind::busy;
      o.message = std::string("getrandom: ") + std::strerror(errno);
      return o;
    }
  }
  const bool took_over = current_.claim && current_.claim->command != nullptr;
  const std::uint32_t old_pid = took_over ? current_.claim->pid : 0;
  Held h;
  h.claim = std::make_unique<exchange::Claim>();
  h.claim->command = mr.segment.get();
  h.claim->preview = mr.segment.preview();  // version 4 only
  h.claim->token = token;
  h.claim->pid = pid;
  h.file = std::move(mr.segment);
  h.since_cycle = now;
  h.uid = uid;
  publish_non_rt(std::move(h));
  o.token = token;
  o.message = "axis " + axis_name + " claimed by pid " + std::to_string(pid) +
              (took_over ? " (the lease of pid " + std::to_string(old_pid) + " had expired)" : "") +
              (mr.lock_message.empty() ? "" : "; " + mr.lock_message);
  return o;
}

ClaimOutcome ExternalReference::release_non_rt(std::uint64_t token) {
  std::lock_guard<std::mutex> lk(claim_mu_);
  collect_retired_non_rt();
  ClaimOutcome o;
  if (!current_.claim || current_.claim->command == nullptr || current_.claim->token != token || token == 0) {
    o.kind = ClaimOutcome::Kind::bad_token;
    o.message = "not the token of the current claim";
    return o;
  }
  Held h;
  h.claim = std::make_unique<exchange::Claim>();  // command nullptr: no claim
  publish_non_rt(std::move(h));
  o.message = "released";
  return o;
}

ctl::CommandResult serve_exchange_request_non_rt(const ctl::ExchangeCommand& cmd, const ctl::PeerCredentials& peer,
                                                ctl::Descriptors& fds, ExternalReference& x,
                                                const exchange::ExchangeSegment& state, const ExternalReferenceConfig& xc) {
  if (!xc.group.empty()) {
    bool member = peer.known && (peer.uid == 0 || peer.uid == ::geteuid() || peer.gid == xc.group_id ||
                                 std::find(peer.groups.begin(), peer.groups.end(), xc.group_id) != peer.groups.end());
    if (!member)
      return ctl::CommandResult::fail(ctl::ErrorKind::denied, "axis " + cmd.axis + ": uid " + std::to_string(peer.uid) +
                                                                  " is not a member of group '" + xc.group +
                                                                  "' (axes[].reference.group)");
  }
  switch (cmd.action) {
    case ctl::ExchangeAction::open:
      fds.out.push_back(state.fd());
      return ctl::CommandResult::success("state file of axis " + cmd.axis + " (" +
                                         std::to_string(sizeof(exchange::Segment)) + " bytes, sealed, map it read-only)");
    case ctl::ExchangeAction::claim: {
      if (fds.in.size() != 1)
        return ctl::CommandResult::fail(ctl::ErrorKind::range,
                                        "exchange claim: attach exactly one sealed command file (SCM_RIGHTS), got " +
                                            std::to_string(fds.in.size()));
      const ClaimOutcome o = x.claim_non_rt(fds.in[0], static_cast<std::uint32_t>(peer.pid),
                                             static_cast<std::uint32_t>(peer.uid), cmd.axis);
      if (o.kind == ClaimOutcome::Kind::ok) {
        char tok[24];
        std::snprintf(tok, sizeof tok, "%016llx", static_cast<unsigned long long>(o.token));
        return ctl::CommandResult::success(std::string("token=") + tok + " " + o.message);
      }
      return ctl::CommandResult::fail(o.kind == ClaimOutcome::Kind::bad_file ? ctl::ErrorKind::range : ctl::ErrorKind::state,
                                      o.message);
    }
    case ctl::ExchangeAction::release: {
      const ClaimOutcome o = x.release_non_rt(cmd.token);
      if (o.kind != ClaimOutcome::Kind::ok) return ctl::CommandResult::fail(ctl::ErrorKind::range, "exchange release: " + o.message);
      return ctl::CommandResult::success("released");
    }
  }
  return ctl::CommandResult::fail(ctl::ErrorKind::internal, "unknown exchange action");
}

std::string describe_external_event(const std::string& axis_name, const ExternalEvent& e) {
  char buf[256];
  if (e.to == exchange::Source::external) {
    std::snprintf(buf, sizeof buf,
                  "axis %s: torque exchange source %s -> %s after %u fresh cycle(s) (client pid %u, cycle %llu)",
                  axis_name.c_str(), exchange::source_name(e.from), exchange::source_name(e.to), e.stale_cycles,
                  e.client_pid, static_cast<unsigned long long>(e.cycle));
  } else {
    std::snprintf(buf, sizeof buf,
                  "axis %s: torque exchange source %s -> %s after %u stale cycle(s) (client pid %u, cycle %llu)",
                  axis_name.c_str(), exchange::source_name(e.from), exchange::source_name(e.to), e.stale_cycles,
                  e.client_pid, static_cast<unsigned long long>(e.cycle));
  }
  return buf;
}

}  // namespace hdtorque::daemon
