// Loading the control Configs from YAML (non-RT; target hdt_control_yaml).
//
// Every function validates completely and throws hdtorque::ConfigError ("FILE:LINE: key: reason"),
// including design errors (unstable or improper transfer functions, Q_do cut-off at or above
// Nyquist, a delay the delay line cannot hold, a period the filters cannot run at). finish() is
// called on every map read, so unknown keys are errors with a "did you mean".
// load_controller_config also checks the AFC loop of both modes (dob with gain_dob, conventional
// with gain_conventional) with check_afc_stability (afc_stability.h) over afc.check and refuses an
// unstable or badly damped loop at harmonics[i].gain_*, naming the largest gain that passes.
// Harmonic orders must be distinct.
//
// controller:                      (all keys optional; defaults in brackets)
//   plant_model: {num: [4.83e10], den: [1, 998.95, 1.22e6, 7.28e7, 4.84e10]}   [paper eq. 1]
//   loop_delay_cycles: 1           [1]     bus latch delay L
//   model_delay_cycles: 1.5        [L + 0.5]
//   torque_limit_nm: 98            [98]
//   imc: {design: standard, wc_rad_s: 200, order: 4}   design: standard | input_disturbance
//                                                      (order default 6 for input_disturbance)
//   dob: {order: 4, cutoff_hz: 180, prewarp: true}
//   afc:
//     mode: dob                    [dob]   off | conventional | dob
//     harmonics: [{order: 2, gain_dob: 100, gain_conventional: 3.5}, {order: 4, ...}]
//     phase_advance: true          predict_angle: true
//     adaptive_phase: false        adaptive_phase_forgetting: 0.8   adaptive_phase_prior_nm: 0.05
//     max_amplitude_nm: 10  (<= torque_limit_nm)   min_speed_rad_s: 1.0  (> 0)
//     check: {speed_min_rps: 0.5, speed_max_rps: 40, speeds: 60, min_phase_margin_deg: 15,
//             max_sensitivity_db: 14}   range and bounds of the AFC loop stability check
//     guard: {enabled: true, warmup_windows: 2, growth_ratio: 4, floor_nm: 0.5, hold_s: 0.5}
//   estimator: {counts_per_rev: 6000, modulo_counts: 0, speed_filter_hz: 50, max_jump_counts: 0}
//
// reference:
//   type: constant | sine | gravity | eq14
//   value_nm, offset_nm, amplitude_nm, frequency_hz, gear_ratio, theta0_rad, step_nm,
//   switch_angle_rad (only the keys of the chosen type are accepted)
//   steps: [[t_s, value_nm], ...]   (any type)
//   preview: off                   [off]   off | auto | cycles in [0, 200] (0 = off): the IMC gets
//                                          r(k + n), n = the controller's reference delay (auto)
#pragma once

#include "common/config_node.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/design/design_torque_controller.h"

namespace hdtorque::control {

// period_s: the loop period the controller will run at (validated here too).
ControllerConfig load_controller_config(ConfigNode& controller_section, double period_s);
// period_s > 0: a sine reference at or above the Nyquist frequency 1/(2 period_s) is refused.
ReferenceConfig load_reference_config(ConfigNode& reference_section, double period_s = 0.0);

// Parses "off" | "conventional" | "conventional_afc" | "dob" | "dob_afc" (false on anything else).
bool parse_afc_mode(const std::string& s, AfcMode& out);

}  // namespace hdtorque::control
