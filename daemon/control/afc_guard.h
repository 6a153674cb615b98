// Divergence guard of the AFC, one harmonic at a time (AfcGuard, called by Afc::step on the RT
// thread, once per sample per harmonic that is not frozen).
//
// Per sample, after the estimate X_h was updated (adapted: |ωm| >= min_speed and h ωm below Nyquist):
//   - non-finite X_h: trip (even with the guard disabled);
//   - amplitude bound: t_bound += T while |X_h| was clipped to max_amplitude_nm, else
//     t_bound = max(0, t_bound − T/4) (leaky: oscillating at the bound counts); trip when
//     t_bound >= hold_s.
// Per window of the motor angle θm (half a revolution for even h, a whole one for odd h: every other
// harmonic of the window averages out), over the n samples of the window:
//     residual  r_h = |2 mean(ε e^{-j h θm})|
//     wander    w_h = sqrt(mean |X|² − |mean X|²)                 (rms of X − mean X)
// and, after warmup_windows windows (the minimum includes the first ones: the ripple before the
// AFC acted), with confirm = confirm_windows consecutive windows:
//   - growth:  r_h > growth_ratio · max(min r_h so far, floor_nm), confirm in a row;
//   - wander:  w_h > wander_ratio · max(|mean X|, floor_nm) while adapting, confirm in a row (an
//              adaptation beyond its stable gain rotates or swings X instead of settling while the
//              residual at the harmonic stays small);
//   - creep:   mean of r_h over the last creep_windows windows > creep_ratio · max(r_ref, floor_nm),
//              r_ref the largest residual of the warm-up windows and of the first creep_reference_s
//              (a slow rise to a few times the ripple before the AFC acted, below the growth limit),
//              and > creep_noise_ratio · the noise floor of the same windows (rms over them):
//              n_h = 2 sqrt(max(0, var(ε) − Σ_j r_j² / 2) / n), r_j the residual over the window of
//              every harmonic the AFC runs (this one included): the rms a residual of n samples of
//              what ε has besides those harmonics would have if it were white (at high speed a
//              window has few samples and its residual is mostly noise);
//   - a non-finite residual.
// Re-arm: a harmonic frozen by a trip is re-armed by Afc::reset(), or, with rearm_after_s > 0, once
// that time (of AFC on) has passed since the trip, at most max_auto_rearms times between two resets.
// Switching the AFC off and on never re-arms and never restarts the evidence: off pauses the window
// in progress (paused_from_rt: it completes over the samples taken while on), on raises the minimum
// to the level before the AFC acted (resumed_from_rt: the estimates start from zero again); the
// warm-up, the consecutive-window counts, the time at the bound and the creep record carry on.
//
// The guard only decides (AfcGuard::Verdict); Afc zeroes and freezes the estimate and counts the
// trip (AfcHarmonicState). The windows are measured also with the guard disabled when
// measure_windows is set: the adaptive phase (afc_adaptive_phase.h) works on the same windows.
#pragma once

#include <array>
#include <complex>
#include <cstddef>
#include <cstdint>

#include "common/rt_annotations.h"
namespace hdtorque::control {

// YAML controller.afc.guard (control_yaml.cpp).
struct AfcGuardConfig {
  bool enabled = true;
  int warmup_windows = 2;           // residual windows after arming before the minimum is tracked
  double growth_ratio = 4.0;        // trip when the residual grows this much over its best
  double floor_nm = 0.5;            // residuals below this never trip
  double hold_s = 0.5;              // amplitude pinned at the bound this long: trip
  int confirm_windows = 2;          // residual growth / wander must last this many consecutive windows
  double wander_ratio = 3.0;        // trip when rms(X − mean X) > wander_ratio · max(|mean X|, floor_nm)
  // Slow creep: trip when the mean residual of the last creep_windows windows exceeds
  // creep_ratio · max(reference, floor_nm) (0 windows: rule off). The reference is the largest
  // residual of the first windows: the warm-up windows and at least creep_reference_s after
  // arming (at high speed the first windows are short and the ripple has not built up yet).
  static constexpr int kMaxCreepWindows = 32;
  double creep_ratio = 1.5;
  int creep_windows = 6;            // 0 .. kMaxCreepWindows
  double creep_reference_s = 0.1;
  // The creep limit is at least creep_noise_ratio times the noise floor of the same windows (what
  // ε besides the AFC's harmonics gives a window's residual; 0: not used).
  double creep_noise_ratio = 3.0;
  // Automatic re-arm (off by default): a harmonic frozen by the guard is re-armed (estimate zeroed,
  // guard restarted) after rearm_after_s, at most max_auto_rearms times; then it stays frozen until
  // reset(). A spike or a transient fault then costs the cancellation for rearm_after_s, not until
  // an operator resets it; a configuration that keeps diverging is latched after a few tries.
  double rearm_after_s = 0.0;       // 0: no automatic re-arm
  int max_auto_rearms = 3;
};

enum class GuardReason : std::uint8_t {
  none = 0, residual_growth = 1, amplitude_bound = 2, non_finite = 3, estimate_wander = 4, residual_creep = 5
};
const char* to_string(GuardReason r) noexcept;

class AfcGuard {
 public:
  using Config = AfcGuardConfig;
  static constexpr std::size_t kMaxDemods = 8;  // harmonics whose ripple the noise floor leaves out

  // Per harmonic; a default State is the guard just armed.
  struct State {
    double residual_nm = 0.0;         // r_h of the last window
    double residual_min_nm = 0.0;
    double guard_time_s = 0.0;        // time covered by the completed windows since arming
    double residual_start_nm = 0.0;   // creep reference: largest residual of the first windows
    std::array<double, Config::kMaxCreepWindows> creep_ring{};  // residuals after the reference
    std::uint32_t creep_seen = 0;     // windows written into creep_ring
    double creep_mean_nm = 0.0;       // mean of the last creep_windows residuals (once that many were seen)
    std::array<double, Config::kMaxCreepWindows> noise_ring{};  // noise floors² of the same windows
    double noise_nm = 0.0;            // noise floor of the last window
    double noise_mean_nm = 0.0;       // rms of the last creep_windows noise floors
    double window_e_sum = 0.0;        // Σε, Σε² and Σ ε e^{-j h_j θm} per harmonic j over the window
    double window_ee_sum = 0.0;
    std::array<std::complex<double>, kMaxDemods> window_demod_sums{};
    std::uint32_t windows = 0;        // residual windows completed since arming
    std::uint32_t over_windows = 0;   // consecutive windows above the growth limit
    double window_start_rad = 0.0;    // where the window (or its part since the last on) began
    double window_last_rad = 0.0;     // θm of the window's last sample
    double window_travel_rad = 0.0;   // angle the window covered before the last off
    bool window_resume = false;       // the AFC was off since the window's last sample
    std::uint32_t window_n = 0;
    std::complex<double> window_sum{};
    std::complex<double> window_x_sum{};
    double window_xx_sum = 0.0;       // Σ|X|² over the window (wander of the estimate)
    double wander_nm = 0.0;           // w_h of the last window
    std::uint32_t wander_windows = 0; // consecutive windows with wander above the limit
    double at_bound_s = 0.0;          // leaky time at the amplitude bound
    double frozen_s = 0.0;            // time since the trip (automatic re-arm)
  };

  // What one sample did to the estimate, and where it was taken.
  struct Sample {
    bool adapt = false;               // |ωm| >= min_speed (the wander rule judges only then)
    bool adapted = false;             // X_h was updated in this sample
    bool at_bound = false;            // ... and clipped to the amplitude bound
    std::complex<double> x{};         // X_h = a − j b after the update
    std::complex<double> demod{};     // ε e^{-j h θm}
    double eps = 0.0;                 // ε (the noise floor)
    const std::complex<double>* demods = nullptr;  // ε e^{-j h_j θm} of every harmonic the AFC runs
    std::size_t n_demods = 0;                      // (at most kMaxDemods; 0: this one's only)
    double theta_m_rad = 0.0;
  };

  struct Verdict {
    GuardReason trip = GuardReason::none;  // none: no trip
    double limit_nm = 0.0;            // what tripped it was compared with (0: not a comparison)
    bool window_done = false;         // a window completed with this sample (even if it tripped)
    std::complex<double> residual{};  // ... its residual phasor 2 mean(ε e^{-jhθm})
    std::complex<double> mean_x{};    // ... and the mean estimate
  };

  AfcGuard() = default;
  // bound_nm: the amplitude bound max_amplitude_nm; measure_windows: measure the windows even with
  // the guard disabled (for the adaptive phase).
  AfcGuard(const Config& cfg, double bound_nm, double period_s, bool measure_windows) noexcept
      : cfg_(cfg), bound_nm_(bound_nm), T_(period_s), measure_windows_(measure_windows) {}

  // RT: applies the sample rules, then adds the sample to the window of harmonic `order` and, when
  // the window completes, the window rules.
  Verdict step_from_rt(State& s, int order, const Sample& in) const noexcept HDT_NONBLOCKING;
  // RT: a harmonic frozen by a trip counts time; true when it is due for an automatic re-arm
  // (`auto_rearms`: automatic re-arms since the last reset).
  bool rearm_due_from_rt(State& s, std::uint32_t auto_rearms) const noexcept HDT_NONBLOCKING;
  // RT: after a trip (the window restarts, the time at the bound and since the trip from zero).
  static void tripped_from_rt(State& s) noexcept HDT_NONBLOCKING;
  // RT: after a switch between conventional and dob (ε changes meaning: the window in progress,
  // the window counts and the minimum restart; the time at the bound and the creep record stay).
  static void mode_changed_from_rt(State& s) noexcept HDT_NONBLOCKING;
  // RT: the AFC goes off (its estimates are zeroed): the window in progress is paused (its sums and
  // the angle it covered kept: it goes on with the samples after the next on and completes once the
  // samples taken while on cover the window's angle); nothing restarts.
  static void paused_from_rt(State& s) noexcept HDT_NONBLOCKING;
  // RT: the AFC comes back on from off, its estimates from zero: the minimum residual is raised to
  // the creep reference (the residual before the AFC first acted, which is where it is again); the
  // warm-up is not repeated and the window, the consecutive counts, the time at the bound and the
  // creep record carry on.
  static void resumed_from_rt(State& s) noexcept HDT_NONBLOCKING;

  const Config& config() const noexcept { return cfg_; }

 private:
  static void drop_window(State& s) noexcept HDT_NONBLOCKING;
  // The steps of step_from_rt (afc_guard.cpp).
  bool sample_rules_from_rt(State& s, const Sample& in, Verdict& v) const noexcept HDT_NONBLOCKING;
  static bool accumulate_from_rt(State& s, int order, const Sample& in, std::size_t nd) noexcept HDT_NONBLOCKING;
  void close_window_from_rt(State& s, std::size_t nd, Verdict& v) const noexcept HDT_NONBLOCKING;
  bool creep_from_rt(State& s, double& creep_limit) const noexcept HDT_NONBLOCKING;
  void window_rules_from_rt(State& s, const Sample& in, Verdict& v) const noexcept HDT_NONBLOCKING;
  Config cfg_{};
  double bound_nm_ = 0.0;
  double T_ = 1e-3;
  bool measure_windows_ = true;
};

}  // namespace hdtorque::control
