// ContinuousTf: a continuous-time transfer function as plain data, the plant model a
// ControllerConfig carries (designing from it is the design library's: daemon/design/lti.h).
//
// Coefficients in descending powers of s, exactly as written in the paper's eq. 1:
//     H(s) = (b_0 s^m + ... + b_m) / (a_0 s^n + ... + a_n).
#pragma once

#include <vector>

namespace hdtorque::control {

// Coefficients in descending powers of s (eq. 1 style).
struct ContinuousTf {
  std::vector<double> num;
  std::vector<double> den;
};

// The paper's nominal plant P(s) (eq. 1).
inline ContinuousTf paper_plant_model() { return {{4.83e10}, {1.0, 998.95, 1.22e6, 7.28e7, 4.84e10}}; }

}  // namespace hdtorque::control
