// Service::Impl: the state hdtorqued's threads share around one BusCycle (service.h), and the
// supervisor's steps on it. Private to the program: service.cpp (start-up phases, supervisor loop,
// shutdown) and control_handler.cpp (the control-socket commands) include it.
//
// Threads that touch it: the supervisor (caller of Service::run) owns the non-RT socket, the axes'
// supervisors and the identification jobs' record writing; the control-socket thread reads snapshots
// and counters and queues commands; the RT thread sees only BusCycle (AxisShared, CycleStats).
// Locks: faults_mu (fault records, Axis::fault_code/text), snap_mu (Axis::snap), ident_mu (IdentJob).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "daemon/exchange/exchange_segment.h"
#include "daemon/hdtorqued/afc_map_store.h"
#include "daemon/hdtorqued/axis_supervisor.h"
#include "daemon/hdtorqued/service.h"
#include "daemon/hdtorqued/socket_io.h"
#include "daemon/ident/excitation.h"
#include "daemon/rt/clock.h"
#include "daemon/rt/rt_setup.h"
#include "drivers/can/can_socket.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/nmt.h"

namespace hdtorque::daemon {

struct Service::Impl {
  struct Axis {
    const AxisConfig* cfg = nullptr;
    TorqueLaw* law = nullptr;
    std::unique_ptr<canopen::HeartbeatConsumer> hb;
    std::unique_ptr<canopen::EmcyConsumer> emcy;
    // The sensor node's (axes[].sensor_node), else null.
    std::unique_ptr<canopen::HeartbeatConsumer> sensor_hb;
    std::unique_ptr<canopen::EmcyConsumer> sensor_emcy;
    std::unique_ptr<AxisSupervisor::Actions> actions;
    std::unique_ptr<AxisSupervisor> sup;  // the phase machine (start-up, faults, heartbeat loss)
    std::uint16_t fault_code = 0;      // guarded by Impl::faults_mu (read by the control thread)
    std::string fault_text;            // guarded by Impl::faults_mu
    std::atomic<int> nmt_state{static_cast<int>(canopen::NmtState::BootUp)};
    AxisSnapshot snap;                 // last snapshot (control thread)
    std::uint64_t late_seen = 0, bad_seen = 0;  // report_late_samples() (supervisor thread)
    std::int64_t late_logged_ns = 0;
    bool late_episode = false;
    // Identification run of this axis (guarded by Impl::ident_mu): the plan stays here until the RT
    // side has finished with it and the record is written.
    struct IdentJob {
      std::unique_ptr<IdentPlan> plan;
      ident::Excitation exc;
      std::string record_path;
      std::string tmp_record_path;   // written at the end, then renamed to record_path (record.h)
      bool locked = true;
      int periods = 0;
      bool written = false;          // the run ended and the record was written (or failed to be)
      std::size_t samples = 0;       // recorded, once written
      std::string final_state;       // "done" / "aborted"
      std::string stop_reason;
      std::string error;
    };
    std::unique_ptr<IdentJob> ident_job;
    exchange::ExchangeSegment exchange;  // reference.type external: the sealed state file (handed to clients)
    // AFC warm start (afc_map_service.cpp): the drive's 0x1018 read at the boot (supervisor thread;
    // read by the control thread under map_mu), the map file and what became of it.
    std::mutex map_mu;
    ActuatorIdentity identity;
    bool identity_known = false;
    std::string map_path;
    bool map_loaded = false;          // entries were taken from map_path at this start
    std::uint32_t map_events_seen = 0;
  };

  DaemonConfig cfg;
  std::int64_t t_start = rt::monotonic_ns();
  can::CanSocket rt_sock, nrt_sock;
  std::unique_ptr<NonRtIo> nrt;
  std::unique_ptr<SocketCycleIo> rt_io;
  std::unique_ptr<TelemetryRing> ring = std::make_unique<TelemetryRing>();
  std::unique_ptr<CycleStats> stats = std::make_unique<CycleStats>();
  std::unique_ptr<BusCycle> cycle;
  std::unique_ptr<TelemetryWriter> writer;
  std::unique_ptr<ctl::ControlServer> server;
  std::vector<std::unique_ptr<Axis>> axes;
  rt::RtThread rt_thread;  // rt.stack_kib of stack, signals blocked (rt_setup.h)
  std::atomic<bool> rt_stop{false};
  std::atomic<int> rt_setup_state{0};  // 0 pending, 1 ok/degraded, -1 refused
  std::string rt_setup_failures;
  std::atomic<int> daemon_state{0};    // 0 starting, 1 running, 2 fault, 3 stopping
  std::mutex faults_mu;
  std::deque<ctl::FaultRecord> faults;
  std::atomic<std::uint64_t> faults_total{0};
  std::mutex snap_mu;
  bool ready_sent = false;
  std::mutex ident_mu;
  std::uint64_t ident_ids = 0;
  std::atomic<bool> ident_building{false};  // an `identify start` builds its excitation (no lock held)

  // ---- start-up phases of Service::run (service.cpp) ----
  // RT socket (kernel filter: the axes' TPDOs) and non-RT socket (SDO answers, heartbeats, EMCY,
  // error frames). false: logged, run() returns 1.
  bool open_sockets();
  // Laws, supervisors, heartbeat/EMCY consumers per axis (and the torque exchange segment of an axis
  // on reference.type external, before the RT thread that reads it); the BusCycle on the RT socket.
  // false: a segment could not be created (or locked with rt.require_realtime), logged; run() returns 1.
  bool build_axes();
  // The telemetry writer thread (and the recording of telemetry.file).
  void start_telemetry();
  // The control socket serving `handler`, placed by the runtime directory rule (ctl/runtime_dir.h);
  // a failure is logged and the service goes on without it.
  void start_control_socket(ctl::ControlHandler& handler);
  // The RT thread (RT set-up, then BusCycle::run_from_rt). false: refused (rt.require_realtime), logged.
  bool start_rt_thread();
  // The supervisor loop until `stop`: axes' phase machines, non-RT frames, guard events, torque
  // exchange source switches, heartbeats, late samples, identification records, sd_notify
  // READY/STATUS, periodic statistics.
  void supervise_until(const std::atomic<bool>& stop);
  // shutdown.h on this bus (exchange segments unlinked once the RT loop has stopped), then the control
  // socket, the telemetry flush and the final statistics.
  void shut_down();

  // ---- supervisor steps (service.cpp) ----
  // Writes the record of every run the RT side has finished with; at_shutdown (the RT loop has
  // stopped): of every run not yet written, as a partial record stopped by the shutdown.
  void poll_identification(bool at_shutdown = false);
  // The stop reason for status and record (motion guard: with the value and the limit).
  std::string ident_stop_text(const IdentRun& run) const;
  void record_fault(int axis, const std::string& source, std::uint16_t code, const std::string& text);
  AxisShared& shared(std::size_t i) { return cycle->axis(i); }
  // Frames that are not part of a running SDO/boot exchange.
  void dispatch(const can::CanFrame& f);
  bool boot_axis(std::size_t i);
  // Reads 0x603F; false when it could not be read. Logged and recorded either way.
  bool read_error_code(std::size_t i, std::uint16_t& code_out);
  // NMT enter pre-operational to the axis' node on the non-RT socket (logged).
  void enter_pre_operational(std::size_t i);
  void supervise_axis(std::size_t i);
  struct AxisActions;  // AxisSupervisor::Actions of one axis
  void poll_heartbeats();
  // The sensor node of axis i failed (its heartbeat, a reboot, an EMCY): fault text, supervisor.
  void sensor_fault(std::size_t i, const std::string& source, std::uint16_t code, const std::string& text);
  bool boot_sensor_node(std::size_t i);  // its start-up (boot_config.h), before the drive's
  void report_late_samples();
  void notify(const std::string& s);
  std::string status_line();
  void log_stats();

  // ---- AFC warm start (afc_map_service.cpp) ----
  // build_axes: the map file of each axis; a map not enabled is ready (empty) at once.
  void prepare_afc_maps();
  // boot_axis, after a successful boot: reads 0x1018, loads and checks the map (first boot), or
  // clears the learnt table when the drive's identity changed (a later boot). Logged.
  void afc_map_after_boot(std::size_t i);
  // Supervisor loop: one log line per warm-start verdict (accepted / discarded).
  void poll_afc_map_events();
  // Writes axis i's map to `file` ("" : its map file): from a snapshot, or after_stop directly from
  // the table (the RT loop has stopped). "" and `done` set on success, else why.
  std::string save_afc_map(std::size_t i, const std::string& file, bool after_stop, std::string& done);
  // shut_down, the RT loop stopped: saves each enabled map (controller.afc.map.enabled).
  void save_afc_maps_at_stop();

  // ---- control thread (control_handler.cpp) ----
  // The identification part of `status`.
  ctl::IdentStatus ident_status(std::size_t i);
};

double seconds_since(std::int64_t t0);

}  // namespace hdtorque::daemon
