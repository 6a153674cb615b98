// Hand-over of the AFC's per-harmonic state from the RT thread to the non-RT side (TorqueLaw).
//
// After every step and every command the RT side (publish_from_rt) copies each harmonic's estimate
// X_h = a − j b, gain, freeze and guard counters into one HarmonicSnapshot and publishes it through
// a Mailbox (newest value wins, never torn), and turns each change of a harmonic's trip or re-arm
// counter into a GuardEvent pushed onto an SpscRing (a full ring drops the event and counts it; it
// never blocks; the snapshot's counters stay exact).
// Non-RT: snapshot_non_rt() takes the newest snapshot (under a mutex of the reader side: the
// Mailbox has a single reader; status, telemetry and the supervisor may ask); the supervisor polls
// the events (poll_guard_events_non_rt), per harmonic at most the newest trip and the newest
// re-arm since the previous poll, in the order they happened.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <mutex>

#include "common/rt_annotations.h"
#include "daemon/control/afc.h"
#include "daemon/rt/mailbox.h"
#include "daemon/rt/spsc_ring.h"

namespace hdtorque::daemon {

// The most harmonics an axis' AFC runs (the loader refuses more: control_yaml.cpp).
inline constexpr std::size_t kMaxHarmonics = control::Afc::kMaxHarmonics;

// One action of the AFC's divergence guard on one harmonic, as the non-RT side reports it.
struct GuardEvent {
  int harmonic = 0;                 // order h of the harmonic
  bool rearmed = false;             // false: frozen by the guard; true: re-armed by a reset
  control::GuardReason reason = control::GuardReason::none;  // of the (last) trip
  double residual_nm = 0.0;         // window residual that tripped it
  double limit_nm = 0.0;            // what it was compared with (0: not a comparison)
  double amplitude_nm = 0.0;        // |X_h| just before it was zeroed
  double at_bound_s = 0.0;          // time spent at the amplitude bound
  double wander_nm = 0.0;           // rms of X − mean X in the last window
  std::uint32_t trips = 0;          // trips of this harmonic so far
  std::uint32_t rearms = 0;         // re-arms of this harmonic so far
  std::uint32_t auto_rearms = 0;    // of which automatic (afc.guard.rearm_after_s)
  bool automatic = false;           // rearmed: this re-arm was automatic (not an afc reset)
};

// The harmonics of one axis' AFC at one instant.
struct HarmonicSnapshot {
  struct Harmonic {
    int order = 0;
    double a_nm = 0.0;              // cos amplitude
    double b_nm = 0.0;              // sin amplitude
    double gain = 0.0;              // of the active mode
    bool frozen = false;
    std::uint32_t trips = 0;        // AfcHarmonicState::guard_events
    std::uint32_t rearms = 0;
    std::uint32_t auto_rearms = 0;  // AfcHarmonicState::auto_rearms_total
  };
  int count = 0;
  std::array<Harmonic, kMaxHarmonics> h{};
};

class HarmonicPublisher {
 public:
  // Room for two trips and two re-arms of every harmonic between two polls of the supervisor.
  static constexpr std::size_t kEventRingSize = 4 * kMaxHarmonics;

  // Non-RT. Until the first publish_from_rt the snapshot holds the orders only (values zero).
  explicit HarmonicPublisher(const control::Afc& afc);

  // RT: publishes the state of `afc` (the one given at construction).
  void publish_from_rt(const control::Afc& afc) noexcept HDT_NONBLOCKING;

  // Non-RT, any thread: the newest snapshot.
  HarmonicSnapshot snapshot_non_rt() const;
  // Non-RT, a single caller: the guard's actions since the previous call, oldest first (per
  // harmonic the newest trip and the newest re-arm); how many were written (<= max). Actions that
  // do not fit stay for the next call.
  int poll_guard_events_non_rt(GuardEvent* out, int max);
  // Events the RT side could not push because the ring was full (any thread).
  std::uint64_t dropped_events_from_any() const noexcept { return events_.drops(); }

 private:
  mutable rt::Mailbox<HarmonicSnapshot> mailbox_;  // written by RT, read under mu_
  rt::SpscRing<GuardEvent, kEventRingSize> events_;
  int count_ = 0;
  std::array<int, kMaxHarmonics> orders_{};  // constant after construction
  // RT only: the counters already turned into events.
  std::array<std::uint32_t, kMaxHarmonics> pushed_trips_{};
  std::array<std::uint32_t, kMaxHarmonics> pushed_rearms_{};
  std::array<std::uint32_t, kMaxHarmonics> pushed_auto_rearms_{};
  // Non-RT: the newest snapshot taken from the mailbox.
  mutable std::mutex mu_;
  mutable HarmonicSnapshot latest_{};
  // Non-RT (poll): per harmonic the actions taken from the ring and not yet reported.
  struct Pending {
    GuardEvent last{};              // the newest event (trip details of the newest trip, counters)
    bool trip = false;
    bool rearm = false;
    bool automatic = false;         // one of the re-arms was automatic
    bool trip_last = false;         // the newest action was a trip
  };
  std::array<Pending, kMaxHarmonics> pending_{};
};

}  // namespace hdtorque::daemon
