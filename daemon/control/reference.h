// Torque reference generators: r[k] = f(t_k, θm[k]) + steps(t_k), evaluated once per cycle.
//
//   constant:  r = value_nm
//   sine:      r = offset_nm + amplitude_nm sin(2π frequency_hz t)
//   gravity:   r = offset_nm − amplitude_nm sin((θm − theta0_rad) / gear_ratio)     (paper: 35.4, 50)
//   eq14:      gravity − step_nm while |θm − theta0_rad| <= switch_angle_rad (10π), else + step_nm
// steps: an additive piecewise-constant overlay, steps[i] = (t_i, v_i): adds v_i for t >= t_i
// (until the next step), e.g. an aperiodic ±1.2 Nm square wave; a single entry is a step.
// set_value_from_rt() overrides the base value of a `constant` reference (hdtorquectl);
// rebase_from_rt() does so keeping the levels after the steps (a step from the current reference).
// RT-safe; nothing allocates after construction.
//
// Preview (two-degree-of-freedom reference path, `preview`): preview_from_rt() gives r(k + n), the
// reference n cycles ahead, for the IMC (ControllerInput::r_preview_nm), so that the torque is not
// late by the closed loop's delay. It knows only what the generator schedules: time t + n T (sine,
// steps), the motor angle predicted with the speed θm + ωm n T (gravity, eq14); a value set at run
// time (set_value_from_rt, rebase_from_rt) is not known before it is set.
#pragma once

#include <array>
#include <cstddef>
#include <utility>
#include <vector>

#include "common/rt_annotations.h"
namespace hdtorque::control {

enum class ReferenceType { constant, sine, gravity, eq14 };
const char* to_string(ReferenceType t) noexcept;

// off: the IMC gets r(k) (no preview); automatic: n = the controller's reference delay
// (TorqueController::reference_delay_cycles: Q_im's group delay at DC plus the bus delay L);
// cycles: n = preview_cycles.
enum class PreviewMode { off, automatic, cycles };
inline constexpr double kMaxPreviewCycles = 200.0;

struct ReferenceConfig {
  ReferenceType type = ReferenceType::constant;
  double value_nm = 0.0;          // constant
  double offset_nm = 0.0;         // sine, gravity, eq14
  double amplitude_nm = 35.4;     // sine, gravity, eq14
  double frequency_hz = 1.0;      // sine
  double gear_ratio = 50.0;       // gravity, eq14
  double theta0_rad = 0.0;        // gravity, eq14
  double step_nm = 1.2;           // eq14
  double switch_angle_rad = 10.0 * 3.14159265358979323846;  // eq14
  std::vector<std::pair<double, double>> steps;             // (t_s, value_nm), t ascending
  PreviewMode preview = PreviewMode::off;
  double preview_cycles = 0.0;                              // PreviewMode::cycles, in [0, kMaxPreviewCycles]
};

// The preview n in cycles for a reference (0: none); auto_cycles is the controller's reference delay.
inline double preview_cycles(const ReferenceConfig& c, double auto_cycles) noexcept {
  switch (c.preview) {
    case PreviewMode::off: return 0.0;
    case PreviewMode::automatic: return auto_cycles;
    case PreviewMode::cycles: return c.preview_cycles;
  }
  return 0.0;
}

class ReferenceGenerator {
 public:
  static constexpr std::size_t kMaxSteps = 64;
  struct State {
    double r_nm = 0.0;
    double value_nm = 0.0;    // current base value of a constant reference
    std::size_t next_step = 0;
    double overlay_nm = 0.0;
  };

  ReferenceGenerator() = default;
  // Throws std::invalid_argument for more than kMaxSteps steps or unsorted times.
  explicit ReferenceGenerator(const ReferenceConfig& cfg);
  double step(double t_s, double theta_m_rad) noexcept HDT_NONBLOCKING;  // RT-safe
  // RT-safe, changes nothing: r at t_s + ahead_s with the angle θm + ωm ahead_s, the steps scheduled
  // up to t_s + ahead_s included. Call after step() of the same cycle (ahead_s >= 0).
  double preview_from_rt(double t_s, double theta_m_rad, double omega_m_rad_s, double ahead_s) const noexcept
      HDT_NONBLOCKING;
  void set_value_from_rt(double v_nm) noexcept { st_.value_nm = v_nm; }
  // RT-safe: v_nm becomes the base value (also what reset() restores) and every step's overlay is
  // shifted so that the level after each step is unchanged: a step "to X" then starts from v_nm.
  void rebase_from_rt(double v_nm) noexcept;
  void reset() noexcept;
  const State& state() const noexcept { return st_; }
  const ReferenceConfig& config() const noexcept { return cfg_; }

 private:
  double base(double t_s, double theta_m_rad, double value_nm) const noexcept HDT_NONBLOCKING;

  ReferenceConfig cfg_{};
  std::array<std::pair<double, double>, kMaxSteps> steps_{};
  std::size_t n_steps_ = 0;
  State st_{};
};

}  // namespace hdtorque::control
