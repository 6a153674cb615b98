#include "daemon/hdtorqued/axis_waiting.h"

#include <cmath>
#include <cstdio>

namespace hdtorque::daemon {

namespace {

std::string secs(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.0f s", std::floor(s < 0.0 ? 0.0 : s));
  return buf;
}

}  // namespace

std::string axis_waiting_for(const AxisWaitInputs& in) {
  using Phase = AxisSupervisor::Phase;
  const std::string node = "node " + std::to_string(in.node_id);
  if (in.ident_hold) return "'hdtorquectl fault reset' (zero torque after a stopped identification run)";
  switch (in.phase) {
    case Phase::boot:
      if (in.last_boot_error.find("no boot-up") != std::string::npos)
        return "boot-up of " + node + " (no answer since " + secs(in.phase_s) + ")";
      if (!in.last_boot_error.empty())
        return "the start-up of " + node + " to succeed (failing since " + secs(in.phase_s) + ", retried every 1 s)";
      return "boot-up and start-up of " + node + " (since " + secs(in.phase_s) + ")";
    case Phase::enabling:
      if (!in.tpdo_seen || in.stale) return "TPDOs from " + node + " (none fresh since " + secs(in.phase_s) + ")";
      return "operation enabled on " + node + " (CiA 402 " + (in.cia402_state.empty() ? "?" : in.cia402_state) +
             ", since " + secs(in.phase_s) + ")";
    case Phase::running:
      if (in.controlling) return {};
      return "TPDOs from " + node + " (control paused, zero torque)";
    case Phase::fault_wait: return "the automatic fault reset of " + node;
    case Phase::fault_held: return "'hdtorquectl fault reset' (fault held at zero torque)";
    case Phase::lost: return "heartbeat or boot-up of " + node + " (lost since " + secs(in.phase_s) + ")";
    case Phase::stopped: return "'hdtorquectl fault reset' (stopped after a heartbeat loss)";
    case Phase::wait_reset:
      return "'hdtorquectl fault reset' (" + node + " back after a heartbeat loss or reboot; fault_policy.on_heartbeat_return = wait)";
    case Phase::sensor_fault:
      return "'hdtorquectl fault reset' (the torque sensor's node failed; zero torque)";
  }
  return {};
}

std::string axis_last_error(const std::deque<ctl::FaultRecord>& records, int axis, double now_s) {
  for (auto it = records.rbegin(); it != records.rend(); ++it) {
    if (it->axis != axis) continue;
    char ago[48];
    std::snprintf(ago, sizeof ago, " (%.1f s ago)", now_s - it->t_s < 0.0 ? 0.0 : now_s - it->t_s);
    char code[16] = "";
    if (it->code != 0) std::snprintf(code, sizeof code, " 0x%04X", static_cast<unsigned>(it->code));
    return it->source + code + ": " + it->text + ago;
  }
  return {};
}

std::string axis_last_error_text(const std::deque<ctl::FaultRecord>& records, int axis, const std::string& source) {
  for (auto it = records.rbegin(); it != records.rend(); ++it)
    if (it->axis == axis && it->source == source) return it->text;
  return {};
}

}  // namespace hdtorque::daemon
