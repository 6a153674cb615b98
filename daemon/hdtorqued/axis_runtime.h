// AxisRuntime: what hdtorqued keeps of one axis at run time beside its law — the supervisor's phase
// machine and its actions, the heartbeat/EMCY consumers of the drive and of the sensor node, the
// last drive fault, the NMT state, the last snapshot, the late-sample reporting and the torque
// exchange segment. Owned by AxisRuntimes (axis_runtimes.h), which says who touches what.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "daemon/exchange/exchange_segment.h"
#include "daemon/hdtorqued/axis_supervisor.h"
#include "daemon/law/torque_law.h"
#include "daemon/cycle/cycle.h"
#include "daemon/config/daemon_config.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/nmt.h"

namespace hdtorque::daemon {

struct AxisRuntime {
  const AxisConfig* cfg = nullptr;
  TorqueLaw* law = nullptr;  // owned by the BusCycle
  std::unique_ptr<canopen::HeartbeatConsumer> hb;
  std::unique_ptr<canopen::EmcyConsumer> emcy;
  // The sensor node's (axes[].sensor_node), else null.
  std::unique_ptr<canopen::HeartbeatConsumer> sensor_hb;
  std::unique_ptr<canopen::EmcyConsumer> sensor_emcy;
  std::unique_ptr<AxisSupervisor::Actions> actions;
  std::unique_ptr<AxisSupervisor> sup;  // the phase machine (start-up, faults, heartbeat loss)
  std::uint16_t fault_code = 0;      // guarded by AxisRuntimes' faults_mu (read by the control thread)
  std::string fault_text;            // guarded by AxisRuntimes' faults_mu
  std::atomic<int> nmt_state{static_cast<int>(canopen::NmtState::boot_up)};
  AxisSnapshot snap;                 // last snapshot (guarded by AxisRuntimes' snap_mu)
  std::uint64_t late_seen = 0, bad_seen = 0;  // report_late_samples_non_rt() (supervisor thread)
  std::int64_t late_logged_ns = 0;
  bool late_episode = false;
  exchange::ExchangeSegment exchange;  // reference.type external: the sealed state file (handed to clients)
};

}  // namespace hdtorque::daemon
