// What `hdtorquectl status` says an axis is waiting for, and its last error: plain text from the
// supervisor's phase, the loop's flags and the fault records, so that a newcomer sees why an axis
// does not control (a wrong node id: "waiting for boot-up of node 5 (no answer since 12 s)").
// Non-RT, no clock of its own: the caller gives the times.
#pragma once

#include <cstdint>
#include <deque>
#include <string>

#include "daemon/ctl/control_server.h"
#include "daemon/hdtorqued/axis_supervisor.h"

namespace hdtorque::daemon {

struct AxisWaitInputs {
  AxisSupervisor::Phase phase = AxisSupervisor::Phase::boot;
  double phase_s = 0.0;          // seconds in the phase
  int node_id = 1;
  bool controlling = false;      // the loop ran the control law in its last cycle
  bool stale = true;             // TPDOs missing
  bool tpdo_seen = false;
  std::string cia402_state;      // decoded statusword
  bool ident_hold = false;       // zero torque after a stopped identification run
  std::string last_boot_error;   // text of the axis' last "boot" fault record, "" when none
};

// "" when the axis is controlling and nothing is pending; otherwise e.g.
// "boot-up of node 5 (no answer since 12 s)" or "'hdtorquectl fault reset' (fault held)".
std::string axis_waiting_for(const AxisWaitInputs& in);

// The most recent fault record of axis AXIS: "boot: no boot-up (705 00) within 3000 ms (12.0 s ago)";
// "" when the axis has none. now_s: seconds since the daemon started (FaultRecord::t_s's clock).
std::string axis_last_error(const std::deque<ctl::FaultRecord>& records, int axis, double now_s);
// The text of the most recent record of AXIS from SOURCE, "" when none.
std::string axis_last_error_text(const std::deque<ctl::FaultRecord>& records, int axis, const std::string& source);

}  // namespace hdtorque::daemon
