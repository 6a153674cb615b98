// The reports of the control socket: what `status` and `stats` answer (StatusReport, StatsReport and
// their parts), filled by the daemon's ControlHandler and rendered by control_render.h. Plain data,
// non-RT. LatencyReport and CycleReport are the socket's copies of the cycle's figures (the cycle's own
// are rt::LatencySummary and the bus cycle's CycleStats).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace hdtorque::ctl {

struct HarmonicStatus {
  int harmonic = 0;
  double gain = 0.0;
  double amplitude_nm = 0.0;  // |feedforward| of this harmonic = hypot(a_cos, a_sin)
  double cos_nm = 0.0;        // the adapted cosine coefficient
  double sin_nm = 0.0;        // the adapted sine coefficient
  bool frozen = false;        // stopped by the divergence guard
};

struct IdentStatus {
  std::string state = "idle";    // idle, running, ramping, done, aborted
  std::string mode;              // "locked" or "free"
  int period = 0;                // 1..periods while measuring; 0 while settling
  int periods = 0;
  bool settling = false;
  std::uint64_t samples = 0;     // recorded so far
  std::uint64_t total_samples = 0;
  std::string stop_reason;       // done: "completed"; aborted: why
  std::string record_path;
  std::string error;             // the record could not be written: why
  bool hold = false;             // zero torque after a stopped run, until `fault reset`
};

// reference.type external: the axis' torque exchange (docs/client-interface.md).
struct ExchangeStatus {
  bool active = false;           // the axis has an external reference
  std::string path;              // /dev/shm/hdtorque.<instance>.<axis>
  std::string source;            // external, held, fallback, configured
  std::uint32_t client_pid = 0;  // claim holder, 0 = none
  std::uint64_t to_held = 0, to_safe = 0, to_external = 0, accepted = 0;
  std::vector<std::pair<std::string, std::uint64_t>> rejected;  // by reason, in Reject order
  std::uint64_t slew_limited = 0;  // cycles in which a slew limit cut the client's reference or feedforward
};

struct AxisStatus {
  int index = 0;
  int node_id = 0;
  std::string name;              // from config, may be empty
  std::string nmt_state;         // "operational", "pre-operational", "stopped", "boot-up", "unknown"
  std::string cia402_state;      // "operation enabled", "switch on disabled", "fault", ...
  std::uint16_t statusword = 0;
  bool fault = false;
  std::uint16_t fault_code = 0;  // 0x603F / EMCY error code
  std::string fault_text;        // decoded, e.g. "overcurrent"
  std::string afc_kind;          // "off", "conventional", "dob"
  std::string afc_state;         // "adapting", "frozen", "off"
  std::vector<HarmonicStatus> harmonics;
  std::string reference_kind;    // "constant", "step", "sine", "gravity", "eq14"
  double reference_nm = 0.0;     // the current r
  double torque_nm = 0.0;        // the current y (sensor)
  double command_nm = 0.0;       // the current u
  double theta_m_rad = 0.0;
  double omega_m_rad_s = 0.0;
  double torque_step_nm = 0.0;   // output Nm per 0x6071 step (‰): rated · gear ratio · efficiency / 1000; 0 unknown
  double tare_nm = 0.0;          // sensor tare subtracted from y (hdtorquectl tare)
  std::optional<double> torque_actual_nm;  // 0x6077 in output Nm, with pdo.torque_actual
  std::uint64_t guard_events = 0;  // AFC freezes/resets by the divergence guard
  IdentStatus identification;
  ExchangeStatus exchange;
  std::string phase;             // the supervisor's phase: "booting", "enabling", "running", ...
  bool controlling = false;      // the control law ran in the last cycle (operation enabled, fresh TPDOs)
  std::string waiting_for;       // "" or what the service waits for, e.g. "boot-up of node 5 (no answer since 12 s)"
  std::string last_error;        // "" or the axis' most recent fault record, with its age
};

struct LatencyReport {  // microseconds
  double min_us = 0.0, avg_us = 0.0, p99_us = 0.0, max_us = 0.0;
};

struct CycleReport {
  double period_us = 0.0;
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;      // cycles whose work ended after the next wake-up time
  std::uint64_t missed_tpdos = 0;  // TPDOs not received by the deadline (all axes)
  std::uint64_t ring_drops = 0;    // telemetry samples dropped because the ring was full
  std::uint64_t bus_errors = 0;    // CAN error frames seen
  std::uint64_t tx_dropped = 0;    // sends that failed (ENOBUFS/EAGAIN)
  LatencyReport wakeup;            // wake-up lateness
  LatencyReport turnaround;        // SYNC sent -> RPDO sent
};

struct FaultRecord {
  double t_s = 0.0;          // seconds since the daemon started
  int axis = -1;             // -1: the bus / the daemon itself
  std::string source;        // "emcy", "statusword", "heartbeat", "bus-off", "tpdo-timeout", ...
  std::uint16_t code = 0;
  std::string text;
};

struct StatusReport {
  std::string daemon_state;  // "starting", "running", "fault", "stopping"
  std::string version;
  std::string interface;     // e.g. "can0"
  double uptime_s = 0.0;
  std::vector<AxisStatus> axes;
  CycleReport cycle;
  bool recording = false;
  std::string record_path;
  std::uint64_t record_rows = 0;
  std::uint64_t faults_total = 0;
  std::vector<FaultRecord> recent_faults;  // the most recent ones, oldest first
};

struct Histogram {
  std::string name;   // "wakeup_lateness", "turnaround"
  std::string unit;   // "us"
  std::vector<double> upper_edges;     // bin i counts values <= upper_edges[i] (and > edge i-1)
  std::vector<std::uint64_t> counts;   // upper_edges.size() + 1 entries; the last one: overflow
};

struct Counter {
  std::string name;
  std::uint64_t value = 0;
};

struct StatsReport {
  CycleReport cycle;
  std::vector<Histogram> histograms;
  std::vector<Counter> counters;  // anything else worth counting (per axis counters: "axis0.xxx")
};

}  // namespace hdtorque::ctl
