// ControllerConfig: the parameters of the TorqueController (controller.h) as plain data: period,
// plant model, delays, IMC, DOB, AFC and the torque limit. Loaded from YAML by the design library
// (daemon/design/control_yaml.h), validated and discretised there (design_torque_controller.h).
#pragma once

#include <cstdint>

#include "daemon/control/afc.h"
#include "daemon/control/angle_estimator.h"
#include "daemon/control/continuous_tf.h"

namespace hdtorque::control {

enum class ImcDesign : std::uint8_t {
  standard,            // Q_im = wc^n / (s + wc)^n (paper eq. 4)
  input_disturbance,   // Q_im = N(s) / (s + wc)^n, 1 − Q_im z^-D = 0 at the first resonance (design/lti.h)
};

struct ImcConfig {
  ImcDesign design = ImcDesign::standard;
  double wc_rad_s = 200.0;
  int order = 4;            // >= relative degree of the plant model (+ 2 for input_disturbance)
};

struct DobConfig {
  int order = 4;            // Butterworth order, >= relative degree of the plant model
  double cutoff_hz = 180.0;
  bool prewarp = true;      // bilinear pre-warped at the cut-off
};

struct ControllerConfig {
  double period_s = 1e-3;
  ContinuousTf plant_model = paper_plant_model();
  double loop_delay_cycles = 1.0;   // L: bus latch delay (CAN: 1)
  double model_delay_cycles = 1.5;  // D: delay of v into the internal model and the DOB
  ImcConfig imc{};
  DobConfig dob{};
  AfcConfig afc{};
  double torque_limit_nm = 98.0;    // |u| <= limit (drive's 0x6072 referred to the load side)
  AngleEstimatorConfig estimator{}; // not used by TorqueController; for who builds the estimator
};

}  // namespace hdtorque::control
