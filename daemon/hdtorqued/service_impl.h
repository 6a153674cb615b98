// Service::Impl: the owners hdtorqued's threads share around one BusCycle (service.h), and the
// sequence of Service::run over them. Private to the program: service.cpp includes it.
//
// Owners (each with its own header, saying which thread calls what, and its own lock):
//   bus      ServiceBus     sockets, BusCycle, RT thread and its set-up state (no lock: atomics)
//   axes     AxisRuntimes   supervisors, heartbeat/EMCY consumers, fault records, snapshots
//                           (faults_mu, snap_mu)
//   afc      AfcMapService  the AFC warm start (map_mu of each axis)
//   ident    IdentJobs      identification runs and their records (ident_mu)
//   control  ControlFacade  the control-socket commands over the owners (no state, no lock)
// Impl itself keeps only what the supervisor thread sequences: the telemetry writer, the control
// server, daemon_state (atomic, read by the control thread) and the READY notification.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "daemon/hdtorqued/afc_map_service.h"
#include "daemon/hdtorqued/axis_runtimes.h"
#include "daemon/hdtorqued/control_facade.h"
#include "daemon/hdtorqued/ident_jobs.h"
#include "daemon/hdtorqued/service.h"
#include "daemon/hdtorqued/service_bus.h"
#include "daemon/rt/clock.h"

namespace hdtorque::daemon {

struct Service::Impl {
  explicit Impl(DaemonConfig c) : cfg(std::move(c)) {}

  DaemonConfig cfg;
  std::int64_t t_start = rt::monotonic_ns();
  std::atomic<int> daemon_state{0};    // 0 starting, 1 running, 2 fault, 3 stopping
  ServiceBus bus{cfg};
  AfcMapService afc{cfg};
  AxisRuntimes axes{cfg, bus, afc, t_start};
  IdentJobs ident{cfg, bus, axes, daemon_state};
  std::unique_ptr<TelemetryWriter> writer;
  std::unique_ptr<ControlFacade> control;
  std::unique_ptr<ctl::ControlServer> server;
  bool ready_sent = false;

  // ---- start-up phases of Service::run (service.cpp) ----
  // Laws, axes' runtimes (axis_runtimes.h), the BusCycle, the stored sensor tares, the AFC maps.
  // false: logged; run() returns 1.
  bool build_axes();
  // The telemetry writer thread (and the recording of telemetry.file).
  void start_telemetry();
  // The control socket serving the ControlFacade, placed by the runtime directory rule
  // (ctl/runtime_dir.h); a failure is logged and the service goes on without it.
  void start_control_socket();
  // The RT thread (ServiceBus). false: refused (rt.require_realtime), logged, telemetry stopped.
  bool start_rt_thread();
  // The supervisor loop until `stop`: axes' phase machines, non-RT frames, guard events, torque
  // exchange source switches, heartbeats, late samples, identification records, sd_notify
  // READY/STATUS, periodic statistics.
  void supervise_until(const std::atomic<bool>& stop);
  // shutdown.h on this bus (exchange segments unlinked once the RT loop has stopped), then the control
  // socket, the telemetry flush and the final statistics.
  void shut_down();

  void notify(const std::string& s);
  std::string status_line();
};

}  // namespace hdtorque::daemon
