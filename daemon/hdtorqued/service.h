// Service: hdtorqued's threads and sequences around one BusCycle (non-RT except the RT thread
// it starts).
//
// Threads:
//   RT thread      RT setup (priority, mlockall, pre-faulted stack, affinity, name), then
//                  BusCycle::run_from_rt on the RT socket (kernel filter: the axes' TPDOs only).
//   supervisor     (the caller of run()) owns the non-RT socket (SDO answers, heartbeats, EMCY,
//                  error frames): start-up, fault handling, heartbeat supervision, shutdown,
//                  systemd notifications, periodic statistics in the log.
//   telemetry      TelemetryWriter: drains the ring into the CSV.
//   control socket ctl::ControlServer calling ControlFacade (control_facade.h).
// The RT thread is reached only through AxisShared atomics/rings; nothing here blocks it.
//
// Per axis (supervisor): boot (NMT reset comm, identity, PDO mapping, 0x1006, 0x1017, mode 10,
// NMT start) -> enable (CiA 402, driven by the loop) -> run. Statusword fault or EMCY: zero torque,
// read 0x603F, log it decoded, reset per fault_policy. Heartbeat lost: zero torque (no RPDOs),
// wait for the boot-up, boot again, resume. Unexpected boot-up (drive rebooted): the same.
// Shutdown (stop flag): ramp to zero, disable, NMT pre-operational, flush telemetry, return 0.
#pragma once

#include <atomic>
#include <memory>

#include "daemon/config/daemon_config.h"

namespace hdtorque::daemon {

// The owners behind it (bus, axes' runtimes, AFC warm start, identification jobs, the control
// facade): service_impl.h.
class Service final {
 public:
  explicit Service(DaemonConfig cfg);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Runs until `stop` becomes true (signal handler) or a fatal error; returns the exit code.
  int run(const std::atomic<bool>& stop);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hdtorque::daemon
