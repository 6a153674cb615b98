// The configuration side of the bus cycle (daemon/cycle/cycle.h): its narrow BusCycleConfig and each
// axis' PDO layout (daemon/cycle/cst_pdo_layout.h) from the validated DaemonConfig. Non-RT (set-up).
#pragma once

#include "daemon/cycle/bus_cycle_config.h"
#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/config/daemon_config.h"

namespace hdtorque::daemon {

BusCycleConfig make_bus_cycle_config_non_rt(const DaemonConfig& cfg);

// The layout of one configured axis (the mapping written at start-up and the cycle's codecs).
CstPdoLayout make_cst_pdo_layout(const AxisConfig& axis);

}  // namespace hdtorque::daemon
