// Freshness policy of an externally streamed torque reference: a pure state machine, one step()
// per RT cycle (freshness_step_from_rt: allocation-free, no syscall, no exception).
//
// A command is FRESH in a cycle when the RT reader accepted a new write (ReadStatus::accepted) whose
// (token, client_pid, client_seq) differs from the last fresh one. A new claim (new token, client_seq
// from 0 again) is therefore fresh at once; a client that rewrites the same client_seq is not.
// With s = cycles since the last fresh command and f = consecutive fresh cycles:
//
//   external --(s >= hold_cycles)--> held --(s >= fallback_cycles)--> safe reference
//   held --(one fresh command)--> external            (no ramp: the held value is the last one)
//   safe reference --(f >= resume_cycles)--> external (ramp from the safe value to the client's)
//
// The safe reference is zero torque (Source::fallback) or the axis's configured generator
// (Source::configured), per Config::safe. The axis starts in the safe reference. On every switch
// into the safe reference or back to external, the output is a linear blend over ramp_cycles
// from the last output value v0 to the (possibly moving) target x_k:
//     out_k = v0 + (i / ramp_cycles) (x_k − v0),   i = 1 .. ramp_cycles
// Reference and feedforward ramp alike (the safe feedforward is 0). Each switch is counted and
// returned as an Event for the non-RT side to log.
//
// Optional slew limit (Config::ref_slew_nm_per_cycle, ff_slew_nm_per_cycle; 0 = off): while the
// client's values are followed (external or held, ramp included), each output moves at most that
// far from the previous cycle's output:  out_k = out_{k-1} + clamp(x_k − out_{k-1}, ±slew). The
// safe reference is never slew-limited (its own ramp governs). Cycles in which either limit cut
// the change are counted (FreshnessState::slew_limited).
//
// Reference slope (layout version 4, kFlagReferenceRate): the slope of the last fresh command is
// passed on (FreshnessOutput::has_rate, reference_rate_nm_s) only while the client's reference is
// followed as it is: source external, no ramp, no slew limit cut this cycle. Held, on the safe
// reference or slew-limited: no slope (the service's preview is off then).
//
// A ramp is the service's own and known ahead: while one runs (and no slew limit cut this cycle),
// the output carries it (FreshnessOutput::ramp) and ramp_preview_nm() gives its value n cycles on,
//     out_{k+n} = v0 + min(1, (i + n) / ramp_cycles) (x_{k+n} − v0),
// with the target's value x_{k+n} supplied by the caller (the client's x_k + slope n T while it
// sends one, the configured generator's preview, or x_k), so that the IMC can follow the ramp
// without its filter's lag (docs/control.md, "Reference preview").
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>

#include "hdtorque/exchange.h"

namespace hdtorque::exchange {

enum class SafeReference : std::uint8_t { zero, configured };

struct FreshnessConfig {
  std::uint32_t hold_cycles = 3;       // >= 1: stale cycles before the last reference is "held"
  std::uint32_t fallback_cycles = 20;  // > hold_cycles: stale cycles before the safe reference
  std::uint32_t resume_cycles = 5;     // >= 1: consecutive fresh cycles before external again
  std::uint32_t ramp_cycles = 100;     // 0 = jump; ramp_cycles = ramp_ms / T
  SafeReference safe = SafeReference::zero;
  bool safe_afc_on = false;            // AFC request while on the safe reference
  double ref_slew_nm_per_cycle = 0.0;  // >= 0: max change of the reference per cycle (0 = off)
  double ff_slew_nm_per_cycle = 0.0;   // >= 0: max change of the feedforward per cycle (0 = off)
};

// "" when usable, otherwise "key: reason" (non-RT; the configuration loader prefixes FILE:LINE).
inline std::string check_freshness_config(const FreshnessConfig& c) {
  if (c.hold_cycles < 1) return "hold_cycles: must be at least 1";
  if (c.fallback_cycles <= c.hold_cycles) return "fallback_cycles: must be larger than hold_cycles";
  if (c.resume_cycles < 1) return "resume_cycles: must be at least 1";
  return {};
}

// ramp_ms at period T (ns) as whole cycles, rounded to nearest.
inline std::uint32_t ramp_cycles_for(double ramp_ms, std::uint64_t period_ns) noexcept {
  if (!(ramp_ms > 0.0) || period_ns == 0) return 0;
  return static_cast<std::uint32_t>(ramp_ms * 1e6 / static_cast<double>(period_ns) + 0.5);
}

struct FreshnessInput {
  bool new_command = false;  // ExchangeRt returned ReadStatus::accepted this cycle
  Command command{};         // valid when new_command
  double configured_nm = 0.0;  // the configured generator's reference this cycle (safe == configured)
};

struct FreshnessEvent {
  Source from = Source::fallback;
  Source to = Source::fallback;
  std::uint64_t cycle = 0;        // step count at the switch
  std::uint32_t client_pid = 0;   // pid of the last fresh command
};

// A ramp in progress, as of this cycle's output: out_k = from_nm + (step / cycles) (target_nm − from_nm).
struct FreshnessRamp {
  double from_nm = 0.0;             // v0, the output in force when the ramp began
  std::uint32_t step = 0;           // i, 1 .. cycles
  std::uint32_t cycles = 0;         // ramp_cycles
  double target_nm = 0.0;           // x_k, the value ramped onto this cycle
  bool target_has_rate = false;     // target_rate_nm_s is the client's slope of x (source external)
  double target_rate_nm_s = 0.0;
};

struct FreshnessOutput {
  double reference_nm = 0.0;
  double feedforward_nm = 0.0;
  bool afc_on = false;
  Source source = Source::fallback;
  bool ramping = false;
  bool slew_limited = false;  // a slew limit cut the reference or feedforward this cycle
  bool has_rate = false;      // reference_rate_nm_s is the client's slope of reference_nm
  double reference_rate_nm_s = 0.0;
  bool has_ramp = false;      // `ramp` describes this cycle's reference (ramping, no slew limit cut)
  FreshnessRamp ramp{};
  bool has_event = false;
  FreshnessEvent event{};
};

struct FreshnessState {
  Source source = Source::fallback;  // set by freshness_init()
  bool seen = false;                 // a fresh command was ever taken
  std::uint32_t last_pid = 0;
  std::uint64_t last_token = 0;
  std::uint64_t last_seq = 0;
  double last_ref = 0.0, last_ff = 0.0;  // the client's last fresh values
  bool last_afc = false;
  bool last_has_rate = false;
  double last_rate = 0.0;          // the client's last fresh reference slope [Nm/s]
  std::uint32_t stale = 0;         // cycles since the last fresh command (saturating)
  std::uint32_t fresh_streak = 0;  // consecutive fresh cycles (saturating)
  std::uint32_t ramp_left = 0;
  double ramp_from_ref = 0.0, ramp_from_ff = 0.0;
  double out_ref = 0.0, out_ff = 0.0;  // last output
  std::uint64_t cycle = 0;
  std::uint64_t to_held = 0;      // switches external -> held
  std::uint64_t to_safe = 0;      // switches held -> safe reference
  std::uint64_t to_external = 0;  // switches held -> external and safe -> external
  std::uint64_t slew_limited = 0;  // cycles in which a slew limit cut the reference or feedforward
};

// x moved towards from `prev` by at most `max_step` (max_step <= 0: x unchanged); `cut` set when limited.
inline double slew_step_from_rt(double prev, double x, double max_step, bool& cut) noexcept {
  if (!(max_step > 0.0)) return x;
  if (x > prev + max_step) { cut = true; return prev + max_step; }
  if (x < prev - max_step) { cut = true; return prev - max_step; }
  return x;
}

inline Source safe_source(const FreshnessConfig& c) noexcept {
  return c.safe == SafeReference::zero ? Source::fallback : Source::configured;
}

inline FreshnessState freshness_init(const FreshnessConfig& c) noexcept {
  FreshnessState s;
  s.source = safe_source(c);
  s.stale = c.fallback_cycles;
  return s;
}

// Step 1: is this cycle's command a new one (token, pid or sequence changed)? Takes it, counts the
// stale and fresh streaks.
inline bool freshness_take_from_rt(FreshnessState& s, const FreshnessInput& in) noexcept {
  const bool fresh = in.new_command &&
                     (!s.seen || in.command.client_pid != s.last_pid || in.command.token != s.last_token ||
                      in.command.client_seq != s.last_seq);
  if (fresh) {
    s.seen = true;
    s.last_token = in.command.token;
    s.last_pid = in.command.client_pid;
    s.last_seq = in.command.client_seq;
    s.last_ref = in.command.reference_nm;
    s.last_ff = (in.command.flags & kFlagFeedforward) ? in.command.feedforward_nm : 0.0;
    s.last_afc = (in.command.flags & kFlagAfcOn) != 0;
    s.last_has_rate = (in.command.flags & kFlagReferenceRate) != 0;
    s.last_rate = s.last_has_rate ? in.command.reference_rate_nm_s : 0.0;
    s.stale = 0;
    if (s.fresh_streak < UINT32_MAX) ++s.fresh_streak;
  } else {
    if (s.stale < UINT32_MAX) ++s.stale;
    s.fresh_streak = 0;
  }
  return fresh;
}

// Step 2: external -> held -> safe and back (the counts of each switch); a switch to or from the safe
// reference starts the ramp from the output in force.
inline void freshness_switch_from_rt(const FreshnessConfig& c, FreshnessState& s, bool fresh) noexcept {
  const Source safe = safe_source(c);
  bool start_ramp = false;
  if (s.source == Source::external) {
    if (s.stale >= c.hold_cycles) { s.source = Source::held; ++s.to_held; }
  } else if (s.source == Source::held) {
    if (fresh) {
      s.source = Source::external;
      ++s.to_external;
    } else if (s.stale >= c.fallback_cycles) {
      s.source = safe;
      ++s.to_safe;
      start_ramp = true;
    }
  } else if (s.fresh_streak >= c.resume_cycles) {  // on the safe reference
    s.source = Source::external;
    ++s.to_external;
    start_ramp = true;
  }
  if (start_ramp) {
    s.ramp_left = c.ramp_cycles;
    s.ramp_from_ref = s.out_ref;
    s.ramp_from_ff = s.out_ff;
  }
}

// Step 3: the reference and feedforward of the source in force, through the ramp and (client values
// only) the slew limits; the client's reference rate when nothing shaped it.
inline void freshness_shape_from_rt(const FreshnessConfig& c, FreshnessState& s, const FreshnessInput& in,
                                    FreshnessOutput& o) noexcept {
  double ref = 0.0, ff = 0.0;
  if (s.source == Source::external || s.source == Source::held) {
    ref = s.last_ref;
    ff = s.last_ff;
    o.afc_on = s.last_afc;
  } else {
    ref = s.source == Source::configured ? in.configured_nm : 0.0;
    o.afc_on = c.safe_afc_on;
  }
  if (s.ramp_left > 0) {
    const std::uint32_t i = c.ramp_cycles - s.ramp_left + 1;
    const double a = static_cast<double>(i) / static_cast<double>(c.ramp_cycles);
    o.ramp.from_nm = s.ramp_from_ref;
    o.ramp.step = i;
    o.ramp.cycles = c.ramp_cycles;
    o.ramp.target_nm = ref;
    o.ramp.target_has_rate = s.source == Source::external && s.last_has_rate;
    o.ramp.target_rate_nm_s = o.ramp.target_has_rate ? s.last_rate : 0.0;
    ref = s.ramp_from_ref + a * (ref - s.ramp_from_ref);
    ff = s.ramp_from_ff + a * (ff - s.ramp_from_ff);
    --s.ramp_left;
    o.ramping = true;
  }
  if (s.source == Source::external || s.source == Source::held) {
    bool cut = false;
    ref = slew_step_from_rt(s.out_ref, ref, c.ref_slew_nm_per_cycle, cut);
    ff = slew_step_from_rt(s.out_ff, ff, c.ff_slew_nm_per_cycle, cut);
    if (cut) {
      ++s.slew_limited;
      o.slew_limited = true;
    }
    if (s.source == Source::external && !o.ramping && !cut && s.last_has_rate) {
      o.has_rate = true;
      o.reference_rate_nm_s = s.last_rate;
    }
  }
  o.has_ramp = o.ramping && !o.slew_limited;
  s.out_ref = ref;
  s.out_ff = ff;
  o.reference_nm = ref;
  o.feedforward_nm = ff;
}

// The ramp's output n_cycles (>= 0) after this cycle's, given the target's value then (x_ahead_nm);
// r.step + n_cycles at or past r.cycles: the target itself (the ramp is over by then).
inline double ramp_preview_nm(const FreshnessRamp& r, double n_cycles, double x_ahead_nm) noexcept {
  if (r.cycles == 0) return x_ahead_nm;
  const double a = std::min(1.0, (static_cast<double>(r.step) + std::max(0.0, n_cycles)) / static_cast<double>(r.cycles));
  return r.from_nm + a * (x_ahead_nm - r.from_nm);
}

// One cycle of the policy: take, switch, shape; a switch of the source is reported as an event.
inline FreshnessOutput freshness_step_from_rt(const FreshnessConfig& c, FreshnessState& s,
                                              const FreshnessInput& in) noexcept {
  FreshnessOutput o;
  ++s.cycle;
  const bool fresh = freshness_take_from_rt(s, in);
  const Source before = s.source;
  freshness_switch_from_rt(c, s, fresh);
  freshness_shape_from_rt(c, s, in, o);
  o.source = s.source;
  if (s.source != before) {
    o.has_event = true;
    o.event = FreshnessEvent{before, s.source, s.cycle, s.last_pid};
  }
  return o;
}

}  // namespace hdtorque::exchange
