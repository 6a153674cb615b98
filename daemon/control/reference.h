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
#pragma once

#include <array>
#include <cstddef>
#include <utility>
#include <vector>

#include "common/rt_annotations.h"
namespace hdtorque::control {

enum class ReferenceType { constant, sine, gravity, eq14 };
const char* to_string(ReferenceType t) noexcept;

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
};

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
  void set_value_from_rt(double v_nm) noexcept { st_.value_nm = v_nm; }
  // RT-safe: v_nm becomes the base value (also what reset() restores) and every step's overlay is
  // shifted so that the level after each step is unchanged: a step "to X" then starts from v_nm.
  void rebase_from_rt(double v_nm) noexcept;
  void reset() noexcept;
  const State& state() const noexcept { return st_; }
  const ReferenceConfig& config() const noexcept { return cfg_; }

 private:
  ReferenceConfig cfg_{};
  std::array<std::pair<double, double>, kMaxSteps> steps_{};
  std::size_t n_steps_ = 0;
  State st_{};
};

}  // namespace hdtorque::control
