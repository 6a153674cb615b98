// design_torque_controller(): designs and discretises every block of the TorqueController
// (daemon/control/controller.h) from a ControllerConfig (non-RT; allocates, may throw).
//
// For the sample period T (config.period_s), the plant model P(s), the bus delay L and the
// internal-model delay D: P, Q_im (standard or input-disturbance, lti.h), Q_im P^-1 and the
// Butterworth Q_do are discretised with the bilinear transform (Q_do pre-warped at its cut-off if
// dob.prewarp), Q_do P^-1 is formed in z with the shared z = -1 roots cancelled, and the AFC's
// phase tables are tabulated on [0, Nyquist] (afc.h: Afc::Tables). The result is the plain value
// ControllerDesign (daemon/control/controller_design.h) the RT controller is constructed from:
//     TorqueController ctl(design_torque_controller(cfg));
//
// Throws DesignError (lti.h) naming the offending key ("period_s", "imc.order", "dob.cutoff_hz",
// "afc.harmonics[1].gain_dob", ...); the YAML loader turns it into a ConfigError with file:line:key.
#pragma once

#include "daemon/control/controller_design.h"
#include "daemon/design/lti.h"

namespace hdtorque::control {

ControllerDesign design_torque_controller(const ControllerConfig& cfg);

// Validates a configuration by designing it (throws DesignError); non-RT.
void validate(const ControllerConfig& cfg);

}  // namespace hdtorque::control
