// ExternalReference: the torque reference of an axis with `reference.type: external`, streamed by a
// client process through the shared-memory exchange (daemon/exchange, docs/client-interface.md).
// Owned by the axis' TorqueLaw; the service binds it as the axis' ReferenceSource
// (daemon/cycle/reference_source.h) in the BusCycle. Its RT methods allocate nothing, make no
// system call, never block.
//
// Per RT cycle k, in this order:
//   read_from_rt()             ExchangeRt::read_command_from_rt(): the client's newest write, if any
//                              (the cycle's read phase, before the law's update);
//   step_from_rt(g_k)          freshness_step_from_rt() with the safe generator's value g_k (safe:
//                              configured) -> r_k, the client feedforward f_k, the AFC request;
//                              once per cycle (a second call returns the same output), from the
//                              law's step (TorqueLaw::update_from_rt);
//   publish_from_rt(applied)   the state block of cycle k (the cycle's write phase, after its clamp
//                              fixed the applied u_k): y, u, statusword, faults from the cycle; θ, ω,
//                              the AFC part of u and the harmonics from the law's report
//                              (LawOutput::report); source, reference in use, counters here.
// A cycle in which the law is not stepped (fault, drive disabled, missed TPDO, identification run)
// steps the freshness machine in publish_from_rt with the law's report of the safe generator, so it
// always counts real cycles.
//
// The claim (non-RT, control-socket thread: claim_non_rt / release_non_rt, under a mutex the RT
// thread never takes): a client passes its sealed command file; it is checked and mapped read-only
// (exchange::map_command_file_non_rt), given a random 64-bit token that every command must carry,
// and published to the RT thread (ExchangeRt::publish_claim_non_rt). While a claim is held, a second
// claim is refused naming the holder, unless the holder's lease has expired: no fresh command for
// `lease_cycles` (and at least that long since the claim). A replaced command file is unmapped only
// once the RT thread reads the new claim.
//
// Every source switch (external -> held -> safe reference -> external) is pushed to an SPSC ring
// (RT producer, one non-RT consumer: poll_events_non_rt) and counted in atomics that any thread may
// read (counters_from_any). The exchange never decides the torque alone: the cycle still forces u
// to zero on a fault and bounds it by the stop ramp (LawInput::limit_nm), both after this step.
#pragma once

#include <sys/types.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "daemon/ctl/control_server.h"
#include "daemon/cycle/reference_source.h"
#include "common/rt_annotations.h"
#include "daemon/control/reference.h"
#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/exchange/freshness.h"
#include "daemon/config/external_reference_config.h"
#include "daemon/rt/spsc_ring.h"

namespace hdtorque::daemon {

// ExternalReferenceConfig, load_external_reference_config: daemon/config/external_reference_config.h.

// One source switch, as the non-RT side logs it.
struct ExternalEvent {
  exchange::Source from = exchange::Source::fallback;
  exchange::Source to = exchange::Source::fallback;
  std::uint64_t cycle = 0;        // freshness step count at the switch
  std::uint32_t client_pid = 0;   // pid of the last fresh command
  std::uint32_t stale_cycles = 0; // cycles without a fresh command (to held / safe); fresh streak (to external)
};

// Non-RT: "axis A: torque exchange source external -> held after 3 stale cycle(s) (client pid P, cycle K)".
std::string describe_external_event(const std::string& axis_name, const ExternalEvent& e);

// The answer to a claim or a release (the control handler turns it into a reply).
struct ClaimOutcome {
  enum class Kind { ok, held, bad_file, bad_token, busy };
  Kind kind = Kind::ok;
  std::string message;
  std::uint64_t token = 0;  // ok, claim: the token every command must carry
};

struct ExternalCounters {
  exchange::Source source = exchange::Source::fallback;
  std::uint32_t client_pid = 0;  // claim holder (0 = none)
  std::uint64_t to_held = 0, to_safe = 0, to_external = 0;
  std::uint64_t accepted = 0;
  std::uint64_t slew_limited = 0;  // cycles in which a slew limit cut the client's reference or feedforward
  std::array<std::uint64_t, exchange::kRejectCount> rejected{};
};

class ExternalReference final : public ReferenceSource {
 public:
  // `segment`: mapped and initialised, outliving this object; torque_limit_nm: the axis' controller
  // torque limit (the command check of validate_command()).
  ExternalReference(exchange::Segment* segment, const exchange::FreshnessConfig& cfg, double torque_limit_nm) noexcept
      : seg_(segment), rt_(segment, torque_limit_nm), cfg_(cfg), st_(exchange::freshness_init(cfg)) {
    out_.source = st_.source;
    source_.store(static_cast<std::uint32_t>(st_.source), std::memory_order_relaxed);
  }
  ~ExternalReference();

  // Non-RT: the lease (cycles without a fresh command after which a claim may be taken over) and
  // whether command files are mlocked. Before the first claim.
  void set_claim_policy_non_rt(std::uint32_t lease_cycles, bool lock_memory) {
    lease_cycles_ = lease_cycles;
    lock_memory_ = lock_memory;
  }
  // Non-RT (control-socket thread): a claim with the client's command file `fd` (not taken over)
  // by process `pid` / user `uid` (SO_PEERCRED).
  ClaimOutcome claim_non_rt(int fd, std::uint32_t pid, std::uint32_t uid, const std::string& axis_name);
  // Non-RT: gives the claim back when `token` is the claim's.
  ClaimOutcome release_non_rt(std::uint64_t token);
  // Non-RT: the service's state file (its descriptor is handed to clients).
  const exchange::Segment* state_segment() const noexcept { return seg_; }

  void read_from_rt() noexcept HDT_NONBLOCKING override {
    read_ = rt_.read_command_from_rt();
    stepped_ = false;
  }

  const exchange::FreshnessOutput& step_from_rt(double configured_nm) noexcept HDT_NONBLOCKING {
    if (stepped_) return out_;
    stepped_ = true;
    exchange::FreshnessInput in;
    in.new_command = read_.status == exchange::ReadStatus::accepted;
    in.command = read_.command;
    in.configured_nm = configured_nm;
    out_ = exchange::freshness_step_from_rt(cfg_, st_, in);
    read_ = exchange::CommandRead{};  // taken: not seen again by a second step without a read
    cycle_.store(st_.cycle, std::memory_order_relaxed);
    stale_.store(st_.stale, std::memory_order_relaxed);
    if (out_.slew_limited) slew_limited_.store(st_.slew_limited, std::memory_order_relaxed);
    if (out_.has_event) {
      ExternalEvent e;
      e.from = out_.event.from;
      e.to = out_.event.to;
      e.cycle = out_.event.cycle;
      e.client_pid = out_.event.client_pid;
      e.stale_cycles = e.to == exchange::Source::external ? st_.fresh_streak : st_.stale;
      (void)events_.try_push(e);  // a full ring drops the line, the counters still count
      to_held_.store(st_.to_held, std::memory_order_relaxed);
      to_safe_.store(st_.to_safe, std::memory_order_relaxed);
      to_external_.store(st_.to_external, std::memory_order_relaxed);
      source_.store(static_cast<std::uint32_t>(st_.source), std::memory_order_relaxed);
    }
    return out_;
  }

  // The state block of the cycle from what the cycle applied and the law's report (header comment).
  void publish_from_rt(const ReferenceApplied& applied) noexcept HDT_NONBLOCKING override;
  // `s` carries the measured and applied values of the cycle; source, reference, switch counters
  // and client_seq_seen are filled in here, rejected[] and writer_pid by ExchangeRt.
  void publish_from_rt(exchange::State s, double configured_nm) noexcept HDT_NONBLOCKING {
    (void)step_from_rt(configured_nm);
    s.source = static_cast<std::uint32_t>(out_.source);
    s.reference_nm = out_.reference_nm;
    s.stale_switches = st_.to_held + st_.to_safe;
    s.resume_switches = st_.to_external;
    s.client_seq_seen = st_.last_seq;
    rt_.publish_state_from_rt(s);
    for (std::size_t i = 0; i < exchange::kRejectCount; ++i)
      rejected_[i].store(rt_.rejected(static_cast<exchange::Reject>(i)), std::memory_order_relaxed);
    accepted_.store(rt_.accepted(), std::memory_order_relaxed);
  }

  const exchange::FreshnessOutput& output() const noexcept { return out_; }
  // The read of this cycle (between read_from_rt and step_from_rt; tests).
  const exchange::CommandRead& last_read() const noexcept { return read_; }
  const exchange::FreshnessState& state() const noexcept { return st_; }
  const exchange::FreshnessConfig& config() const noexcept { return cfg_; }

  // Non-RT, one caller: the switches since the previous call, oldest first.
  int poll_events_non_rt(ExternalEvent* out, int max) {
    int n = 0;
    while (n < max && events_.try_pop(out[n])) ++n;
    return n;
  }
  ExternalCounters counters_from_any() const noexcept {
    ExternalCounters c;
    c.source = static_cast<exchange::Source>(source_.load(std::memory_order_relaxed));
    c.client_pid = holder_pid_.load(std::memory_order_relaxed);
    c.to_held = to_held_.load(std::memory_order_relaxed);
    c.to_safe = to_safe_.load(std::memory_order_relaxed);
    c.to_external = to_external_.load(std::memory_order_relaxed);
    c.accepted = accepted_.load(std::memory_order_relaxed);
    c.slew_limited = slew_limited_.load(std::memory_order_relaxed);
    for (std::size_t i = 0; i < exchange::kRejectCount; ++i) c.rejected[i] = rejected_[i].load(std::memory_order_relaxed);
    return c;
  }

 private:
  exchange::Segment* seg_;
  exchange::ExchangeRt rt_;
  exchange::FreshnessConfig cfg_;
  exchange::FreshnessState st_;
  exchange::FreshnessOutput out_{};
  exchange::CommandRead read_{};
  bool stepped_ = false;
  rt::SpscRing<ExternalEvent, 64> events_;
  std::atomic<std::uint32_t> source_{0};
  std::atomic<std::uint64_t> to_held_{0}, to_safe_{0}, to_external_{0}, accepted_{0}, slew_limited_{0};
  std::array<std::atomic<std::uint64_t>, exchange::kRejectCount> rejected_{};
  std::atomic<std::uint64_t> cycle_{0};   // freshness steps, published by the RT thread
  std::atomic<std::uint32_t> stale_{0};   // cycles since the last fresh command
  std::atomic<std::uint32_t> holder_pid_{0};

  // The claim, non-RT only (claim_mu_).
  struct Held {
    std::unique_ptr<exchange::Claim> claim;  // what the RT thread reads (nullptr: never claimed)
    exchange::ExchangeSegment file;          // the holder's command file, read-only
    std::uint64_t since_cycle = 0;
    std::uint32_t uid = 0;
  };
  struct Retired {
    Held held;
    std::uint64_t successor_generation = 0;
  };
  void publish_non_rt(Held next);
  void collect_retired_non_rt();
  std::mutex claim_mu_;
  Held current_;
  std::vector<Retired> retired_;
  std::uint64_t next_generation_ = 1;
  std::uint32_t lease_cycles_ = 1000;
  bool lock_memory_ = false;
};

// Non-RT (control-socket thread): one `exchange open|claim|release` request for the axis whose
// external reference is `x`, state file `state` and configuration `xc` (group check, then the
// state file's descriptor, the claim with the one descriptor passed, or the release).
ctl::CommandResult serve_exchange_request_non_rt(const ctl::ExchangeCommand& cmd, const ctl::PeerCredentials& peer,
                                                ctl::Descriptors& fds, ExternalReference& x,
                                                const exchange::ExchangeSegment& state, const ExternalReferenceConfig& xc);

}  // namespace hdtorque::daemon
