#include "daemon/control/filters.h"

namespace hdtorque::control {

void SosFilter::reset(double x) noexcept {
  for (std::size_t i = 0; i < c_.count; ++i) {
    const Biquad& q = c_.sections[i];
    const double den = 1.0 + q.a1 + q.a2;
    const double g = den != 0.0 ? (q.b0 + q.b1 + q.b2) / den : 0.0;
    const double y = g * x;
    st_.s2[i] = q.b2 * x - q.a2 * y;
    st_.s1[i] = y - q.b0 * x;
    x = y;
  }
  for (std::size_t i = c_.count; i < SosCascade::kMaxSections; ++i) st_.s1[i] = st_.s2[i] = 0.0;
}

double SosFilter::dc_gain() const noexcept {
  double g = 1.0;
  for (std::size_t i = 0; i < c_.count; ++i) {
    const Biquad& q = c_.sections[i];
    g *= (q.b0 + q.b1 + q.b2) / (1.0 + q.a1 + q.a2);
  }
  return g;
}

}  // namespace hdtorque::control
