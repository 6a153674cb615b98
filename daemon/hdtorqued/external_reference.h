// ExternalReference: the torque reference of an axis with `reference.type: external`, streamed by a
// client process through the shared-memory exchange (daemon/exchange, docs/client-interface.md).
// Owned by the axis' TorqueLaw; its RT methods allocate nothing, make no system call, never block.
//
// Per RT cycle k, in this order:
//   read_from_rt()             ExchangeRt::read_command_from_rt(): the client's newest write, if any
//                              (called from TorqueLaw::cycle_from_rt, before the law's step);
//   step_from_rt(g_k)          freshness_step_from_rt() with the safe generator's value g_k (safe:
//                              configured) -> r_k, the client feedforward f_k, the AFC request;
//                              once per cycle (a second call returns the same output);
//   publish_from_rt(state)     the state block of cycle k (source, reference in use, counters filled
//                              in here; the rest by the law), after the cycle fixed the applied u_k.
// A cycle in which the law is not stepped (fault, drive disabled, missed TPDO, identification run)
// steps the freshness machine in publish_from_rt, so it always counts real cycles.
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
#include <string>

#include "common/config_node.h"
#include "common/rt_annotations.h"
#include "daemon/control/reference.h"
#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/freshness.h"
#include "daemon/rt/spsc_ring.h"

namespace hdtorque::daemon {

// The `reference:` section of an axis with type external (docs/configuration.md).
struct ExternalReferenceConfig {
  exchange::FreshnessConfig freshness;
  double ramp_ms = 100.0;                   // -> freshness.ramp_cycles
  control::ReferenceConfig safe_reference;  // safe: configured (zero: constant 0, unused)
  std::string group = "hdtorque";           // group of the segment; "" = the service's own group
  mode_t mode = 0660;
};

// Non-RT: reads a `reference:` node whose type is external; throws ConfigError
// ("FILE:LINE: key.path: reason") for unknown keys, ranges, check_freshness_config() refusals,
// a safe_reference missing for safe: configured or given for safe: zero.
ExternalReferenceConfig load_external_reference_config(ConfigNode& n, double period_s);
// Non-RT: true when the node's `type` is "external" (the node is not consumed).
bool is_external_reference(const ConfigNode& n);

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

struct ExternalCounters {
  exchange::Source source = exchange::Source::fallback;
  std::uint32_t client_pid = 0;  // claim holder (0 = none)
  std::uint64_t to_held = 0, to_safe = 0, to_external = 0;
  std::uint64_t accepted = 0;
  std::array<std::uint64_t, exchange::kRejectCount> rejected{};
};

class ExternalReference {
 public:
  // `segment`: mapped and initialised, outliving this object; torque_limit_nm: the axis' controller
  // torque limit (the command check of validate_command()).
  ExternalReference(exchange::Segment* segment, const exchange::FreshnessConfig& cfg, double torque_limit_nm) noexcept
      : seg_(segment), rt_(segment, torque_limit_nm), cfg_(cfg), st_(exchange::freshness_init(cfg)) {
    out_.source = st_.source;
    source_.store(static_cast<std::uint32_t>(st_.source), std::memory_order_relaxed);
  }

  void read_from_rt() noexcept HDT_NONBLOCKING {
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
    c.client_pid = seg_->command.owner_pid.load(std::memory_order_relaxed);
    c.to_held = to_held_.load(std::memory_order_relaxed);
    c.to_safe = to_safe_.load(std::memory_order_relaxed);
    c.to_external = to_external_.load(std::memory_order_relaxed);
    c.accepted = accepted_.load(std::memory_order_relaxed);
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
  std::atomic<std::uint64_t> to_held_{0}, to_safe_{0}, to_external_{0}, accepted_{0};
  std::array<std::atomic<std::uint64_t>, exchange::kRejectCount> rejected_{};
};

}  // namespace hdtorque::daemon
