// The configuration side of the torque law (daemon/law/torque_law.h): the validation of each axis'
// controller/reference sections with the control library's loaders, and the AFC gain check behind
// `hdtorquectl gain`. Non-RT only; it never includes the law.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/control/controller.h"
#include "daemon/config/daemon_config.h"

namespace hdtorque::daemon {

// Non-RT, while loading (load_daemon_config, the rest of `axis` read): loads the axis' `controller:`
// section and its `reference:` section (nullptr: none) with the control library's loaders into
// axis.controller and axis.reference (reference.type external: axis.external, and axis.reference
// its safe reference) — throws ConfigError "FILE:LINE: key.path: reason" —, checks the cross-field
// rules that involve the drive (controller torque limit vs the drive's max torque) and copies the
// torque limit and counts per revolution into axis.scaling.
void bind_axis_config_non_rt(AxisConfig& axis, const ConfigNode& controller, const ConfigNode* reference,
                             double period_s);

// Non-RT: the check behind `hdtorquectl gain H G`: "" when giving harmonic `harmonic` the gain
// `gain` in AfcMode `mode` (dob or conventional; off is checked as dob) keeps the AFC loop within
// the bounds of check_afc_stability (afc_stability.h, over cfg.afc.check) with the other harmonics
// at current_gains (one per cfg.afc.harmonics entry, in its order), else the refusal, e.g.
// "gain 1e+06 for harmonic 2 on axis 0 refused: gain times period exceeds 1; largest stable gain 161".
std::string check_gain_change_non_rt(const control::ControllerConfig& cfg, control::AfcMode mode,
                                     const std::vector<double>& current_gains, int harmonic, double gain,
                                     std::size_t axis);

}  // namespace hdtorque::daemon
