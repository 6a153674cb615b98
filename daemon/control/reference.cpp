#include "daemon/control/reference.h"

#include <cmath>
#include <stdexcept>

namespace hdtorque::control {

const char* to_string(ReferenceType t) noexcept {
  switch (t) {
    case ReferenceType::constant: return "constant";
    case ReferenceType::sine: return "sine";
    case ReferenceType::gravity: return "gravity";
    case ReferenceType::eq14: return "eq14";
  }
  return "?";
}

ReferenceGenerator::ReferenceGenerator(const ReferenceConfig& cfg) : cfg_(cfg) {
  if (cfg.steps.size() > kMaxSteps)
    throw std::invalid_argument("at most " + std::to_string(kMaxSteps) + " reference steps are supported");
  for (std::size_t i = 0; i < cfg.steps.size(); ++i) {
    if (i > 0 && cfg.steps[i].first < cfg.steps[i - 1].first)
      throw std::invalid_argument("reference step times must be ascending");
    steps_[i] = cfg.steps[i];
  }
  n_steps_ = cfg.steps.size();
  reset();
}

void ReferenceGenerator::reset() noexcept {
  st_ = State{};
  st_.value_nm = cfg_.value_nm;
}

void ReferenceGenerator::rebase_from_rt(double v) noexcept {
  const double shift = v - cfg_.value_nm;
  cfg_.value_nm = v;
  for (std::size_t i = 0; i < n_steps_; ++i) {
    steps_[i].second -= shift;
    if (i < cfg_.steps.size()) cfg_.steps[i].second -= shift;  // in place: no allocation
  }
  if (st_.next_step > 0) st_.overlay_nm -= shift;
  st_.value_nm = v;
}

double ReferenceGenerator::base(double t, double theta, double value) const noexcept {
  switch (cfg_.type) {
    case ReferenceType::constant: return value;
    case ReferenceType::sine: return cfg_.offset_nm + cfg_.amplitude_nm * std::sin(2.0 * M_PI * cfg_.frequency_hz * t);
    case ReferenceType::gravity:
      return cfg_.offset_nm - cfg_.amplitude_nm * std::sin((theta - cfg_.theta0_rad) / cfg_.gear_ratio);
    case ReferenceType::eq14: {
      const double g = cfg_.offset_nm - cfg_.amplitude_nm * std::sin((theta - cfg_.theta0_rad) / cfg_.gear_ratio);
      return std::abs(theta - cfg_.theta0_rad) <= cfg_.switch_angle_rad ? g - cfg_.step_nm : g + cfg_.step_nm;
    }
  }
  return 0.0;
}

double ReferenceGenerator::step(double t, double theta) noexcept {
  while (st_.next_step < n_steps_ && t >= steps_[st_.next_step].first) {
    st_.overlay_nm = steps_[st_.next_step].second;
    ++st_.next_step;
  }
  st_.r_nm = base(t, theta, st_.value_nm) + st_.overlay_nm;
  return st_.r_nm;
}

double ReferenceGenerator::preview_from_rt(double t, double theta, double omega, double ahead) const noexcept {
  const double ta = t + ahead;
  double overlay = st_.overlay_nm;
  for (std::size_t i = st_.next_step; i < n_steps_ && ta >= steps_[i].first; ++i) overlay = steps_[i].second;
  return base(ta, theta + omega * ahead, st_.value_nm) + overlay;
}

}  // namespace hdtorque::control
