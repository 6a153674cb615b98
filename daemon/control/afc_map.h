// Warm start of the AFC (docs/afc-map.md): the converged estimate X_h of every harmonic, per motor
// speed bin and per load (reference) bin, kept in a table while the AFC adapts, saved to a per-axis
// file by the daemon and loaded at its next start, so that the feedforward starts from the map and
// the AFC adapts on the residual only.
//
// RT behaviour (AfcMap::step_from_rt, called by Afc::step while the AFC is on, O(harmonics) per
// cycle, nothing allocated):
//  - Bins: |ωm| against speed_edges_rps, the reference r (set_load_from_rt) against load_edges_nm;
//    a bin is left only when the value is past the edge by `hysteresis` (relative, at least 1e-3
//    of the unit), so that a speed hovering at an edge does not toggle the estimate.
//  - Recording: on every adapting cycle of a harmonic (on, not frozen, not in its switch-on
//    envelope, gain > 0) the entry of the current bin follows its estimate X as an exponential
//    mean over min_revolutions of motor angle, E ← E + min(1, |ωm| T / (2π N)) (X − E) (the first
//    sample sets E; N = 0: E = X), and the entry's adapted angle grows by |ωm| T; an entry adapted
//    over min_revolutions is valid (used and saved).
//  - Use: after a reset of the AFC (the axis taken under control, `afc on`) and at every bin change,
//    each harmonic whose entry in the bin is valid starts from it (no envelope: the ripple is there
//    already, the map cancels it from the first cycle; after a reset the adaptation gain rises over
//    switch_on_gain_ramp_s, since ξ carries the settling of the DOB and IMC); otherwise it keeps its
//    estimate. After a reset the start waits (at most one revolution) for a bin with entries: the
//    speed estimate has to be known first.
//  - Discard rule (DOB-AFC): the harmonics that started from the map are held at it (no adaptation)
//    for two motor revolutions; the first holds the settling of the enable, over the second ξ is fitted
//    per harmonic (ξ ≈ c0 + Re(Ξ e^{jhθ})); with X̄ the estimate (the map's) and G the
//    DOB-AFC loop from u_ff to ξ, the level without the map is |Ξ + G X̄| (the loop's fixed point:
//    Ξ = Ξ0 − G X). When |Ξ| > max(discard_ratio · |Ξ + G X̄|, discard_floor_nm) for a harmonic that
//    started from the map, the map made the ripple worse than the IMC alone: every estimate goes to 0,
//    the table is cleared and the adaptation starts from zero; otherwise the adaptation starts from
//    the map (its gain rising over switch_on_gain_ramp_s). The verdict is published (event()). A bin
//    change or a speed outside the adaptation range before the verdict ends the check without one.
//  - A guard trip of a harmonic invalidates its entry in the current bin.
// Non-RT: the table is filled before the map is made ready (ready_non_rt), read through a snapshot
// the RT side takes on request (service_from_rt), or directly once the RT loop has stopped.
#pragma once

#include <atomic>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/rt_annotations.h"

namespace hdtorque::control {

class Afc;

// YAML controller.afc.map (docs/configuration.md).
struct AfcMapConfig {
  bool enabled = false;                               // load at start-up and save on a clean stop
  std::vector<double> speed_edges_rps{2.0, 4.0, 8.0, 16.0, 32.0};  // |motor speed| bin edges, ascending
  std::vector<double> load_edges_nm{};                // reference bin edges (output Nm), ascending; none: one bin
  double hysteresis = 0.03;                           // relative margin past an edge before a bin changes
  double min_revolutions = 2.0;                       // motor revolutions adapted in a bin before its entry counts
  double discard_ratio = 1.0;                         // residual / level without the map that discards it
  double discard_floor_nm = 0.01;                     // residuals below this never discard
};

struct AfcMapEntry {
  double a_nm = 0.0, b_nm = 0.0;  // X_h = a − j b: u_ff = a cos hθ + b sin hθ
  double revolutions = 0.0;       // motor revolutions adapted in this bin
  bool valid = false;
};

enum class AfcMapVerdict : std::uint8_t { none = 0, accepted = 1, discarded = 2 };

// The outcome of the check after a start from the map (for the daemon's log line).
struct AfcMapEvent {
  AfcMapVerdict verdict = AfcMapVerdict::none;
  int order = 0;                  // the harmonic that decided (discarded), or the worst ratio (accepted)
  double residual_nm = 0.0;       // |Ξ| with the map
  double level_nm = 0.0;          // |Ξ + G X̄|, the estimated level without it
  double speed_rps = 0.0;         // mean |ωm| of the revolution
};

class AfcMap {
 public:
  static constexpr std::size_t kMaxSpeedBins = 16;
  static constexpr std::size_t kMaxLoadBins = 8;
  static constexpr std::size_t kMaxHarmonics = 8;

  // Non-RT. orders: the AFC's harmonics (at most kMaxHarmonics); period_s: the cycle.
  AfcMap(const AfcMapConfig& cfg, const std::vector<int>& orders, double period_s);

  const AfcMapConfig& config() const noexcept { return cfg_; }
  std::size_t speed_bins() const noexcept { return n_speed_; }
  std::size_t load_bins() const noexcept { return n_load_; }
  std::size_t harmonic_count() const noexcept { return n_h_; }
  int order(std::size_t i) const noexcept { return orders_[i]; }
  std::size_t entry_count() const noexcept { return n_speed_ * n_load_ * n_h_; }
  std::size_t index(std::size_t speed_bin, std::size_t load_bin, std::size_t harmonic) const noexcept {
    return (speed_bin * n_load_ + load_bin) * n_h_ + harmonic;
  }
  // The bin of a speed (rad/s, sign ignored) and a load (Nm), without hysteresis.
  std::size_t speed_bin_of(double omega_rad_s) const noexcept;
  std::size_t load_bin_of(double load_nm) const noexcept;

  // Non-RT, only while the RT side does not use the table (before ready_non_rt(), or after the RT
  // loop stopped): the entries themselves.
  std::vector<AfcMapEntry>& entries_non_rt() { return entries_; }
  const std::vector<AfcMapEntry>& entries_non_rt() const { return entries_; }
  // Non-RT: the table is filled; the RT side may use it from now on (release).
  void ready_non_rt() noexcept { ready_.store(true, std::memory_order_release); }
  bool ready_from_any() const noexcept { return ready_.load(std::memory_order_acquire); }
  // Non-RT: the RT side clears the table at its next cycle (e.g. another drive after a reboot).
  void request_clear_non_rt() noexcept { clear_req_.fetch_add(1, std::memory_order_acq_rel); }
  // Non-RT: asks for a snapshot and waits for it up to timeout_ms (the RT loop serves it every
  // cycle); false on timeout. The copy is in snapshot_non_rt().
  bool take_snapshot_non_rt(int timeout_ms);
  const std::vector<AfcMapEntry>& snapshot_non_rt() const { return snapshot_; }
  // Non-RT: the newest warm-start verdict (seq() counts them).
  std::uint32_t event_seq_from_any() const noexcept { return event_seq_.load(std::memory_order_acquire); }
  AfcMapEvent event_non_rt() const noexcept { return event_; }
  std::uint32_t discards_from_any() const noexcept { return discards_.load(std::memory_order_relaxed); }

  // RT: the reference of this cycle (the load bin); called by the law before the controller's step.
  void set_load_from_rt(double r_nm) noexcept HDT_NONBLOCKING { load_nm_ = r_nm; }
  // RT: the AFC was reset or switched on: the next step starts from the map.
  void on_reset_from_rt() noexcept HDT_NONBLOCKING;
  // RT: forget every entry (`afc reset`).
  void clear_from_rt() noexcept HDT_NONBLOCKING;
  // RT, every cycle (also while the law is not stepped): snapshot and clear requests.
  void service_from_rt() noexcept HDT_NONBLOCKING;
  // RT, by Afc::step while the AFC is on (adapt: the speed is in the adaptation range).
  void step_from_rt(Afc& afc, double eps_dob, double theta_m_rad, double omega_m_rad_s, bool adapt) noexcept
      HDT_NONBLOCKING;

 private:
  std::size_t bin_with_hysteresis_from_rt(double w_abs, double load) const noexcept HDT_NONBLOCKING;
  void check_from_rt(Afc& afc, double eps_dob, double theta, double omega) noexcept HDT_NONBLOCKING;
  void accumulate_check_from_rt(const Afc& afc, double xi, double theta, std::size_t n) noexcept HDT_NONBLOCKING;
  void judge_check_from_rt(Afc& afc, std::size_t n) noexcept HDT_NONBLOCKING;
  void publish_from_rt(const AfcMapEvent& e) noexcept HDT_NONBLOCKING;

  AfcMapConfig cfg_;
  double T_ = 1e-3;
  std::size_t n_speed_ = 1, n_load_ = 1, n_h_ = 0;
  double speed_edges_[kMaxSpeedBins]{};  // rad/s
  double load_edges_[kMaxLoadBins]{};
  int orders_[kMaxHarmonics]{};
  std::vector<AfcMapEntry> entries_;
  std::vector<AfcMapEntry> snapshot_;

  std::atomic<bool> ready_{false};
  std::atomic<std::uint32_t> clear_req_{0};
  std::uint32_t clear_done_ = 0;
  std::atomic<std::uint32_t> snap_req_{0};
  std::atomic<std::uint32_t> snap_done_{0};
  std::atomic<std::uint32_t> event_seq_{0};
  std::atomic<std::uint32_t> discards_{0};
  AfcMapEvent event_{};

  // RT state.
  double load_nm_ = 0.0;
  std::size_t bin_ = static_cast<std::size_t>(-1);  // speed_bin * n_load + load_bin; -1: none yet
  bool warm_pending_ = false;
  double pending_rad_ = 0.0;  // motor angle adapted at while pending (gives up after a revolution)
  std::uint32_t seen_trips_[kMaxHarmonics]{};
  // The discard check over the second revolution after a start from the map.
  struct Sums {
    double x = 0, xc = 0, xs = 0, c = 0, s = 0, cc = 0, ss = 0, cs = 0, xa = 0, xb = 0;
  };
  bool checking_ = false;
  bool check_wait_ = false;        // the first revolution: waited out
  double hold_a_[kMaxHarmonics]{}, hold_b_[kMaxHarmonics]{};  // the map's values, held until the verdict
  bool checked_[kMaxHarmonics]{};  // the harmonic started from the map
  Sums sums_[kMaxHarmonics]{};
  double check_theta0_ = 0.0, check_omega_sum_ = 0.0;
  std::uint32_t check_n_ = 0;
};

}  // namespace hdtorque::control
