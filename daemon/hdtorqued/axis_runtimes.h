// AxisRuntimes: the axes of hdtorqued at run time (AxisRuntime each) and what the supervisor does
// with them on the non-RT socket — start-up of the drive and of its sensor node, the 0x603F read,
// NMT pre-operational, heartbeat and EMCY handling, late-sample reports, the law's guard and
// exchange events in the log — and the fault records `hdtorquectl status` shows.
//
// Threads: every *_non_rt method except those marked below runs on the supervisor thread (the owner
// of the non-RT socket). The control-socket thread calls snapshot_non_rt(), fault_of_from_any(),
// fault_records_from_any(), faults_total_from_any() and the AxisSupervisor's *_from_any accessors.
// Locks: faults_mu (the fault records, AxisRuntime::fault_code/text), snap_mu (AxisRuntime::snap).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "daemon/ctl/control_server.h"
#include "daemon/hdtorqued/afc_map_service.h"
#include "daemon/hdtorqued/axis_runtime.h"
#include "daemon/hdtorqued/service_bus.h"

namespace hdtorque::daemon {

// Seconds of CLOCK_MONOTONIC since t0 (ns): the clock of the fault records.
double seconds_since(std::int64_t t0);

class AxisRuntimes {
 public:
  // t0: the daemon's start (FaultRecord::t_s counts from it).
  AxisRuntimes(const DaemonConfig& config, ServiceBus& bus_owner, AfcMapService& afc_maps, std::int64_t t0);
  ~AxisRuntimes();
  AxisRuntimes(const AxisRuntimes&) = delete;
  AxisRuntimes& operator=(const AxisRuntimes&) = delete;

  // Laws, supervisors, heartbeat/EMCY consumers per axis (and the torque exchange segment of an axis
  // on reference.type external, before the RT thread that reads it); the laws are appended to
  // `laws` for the BusCycle, and each axis' reference source (its law's external reference, or
  // none) is bound on the bus (ServiceBus::bind_reference_sources_non_rt). false: a segment could
  // not be created (or locked with rt.require_realtime), logged.
  bool build_non_rt(std::vector<std::unique_ptr<AxisLaw>>& laws);

  std::size_t size() const { return axes_.size(); }
  AxisRuntime& operator[](std::size_t i) { return *axes_[i]; }
  const std::vector<std::unique_ptr<AxisRuntime>>& all() const { return axes_; }

  // ---- supervisor loop ----
  void supervise_axis_non_rt(std::size_t i);
  // Frames that are not part of a running SDO/boot exchange.
  void dispatch_non_rt(const can::CanFrame& f);
  void poll_heartbeats_non_rt();
  // Late samples (sample counter) and bad counters: at most one log line per axis and second, one
  // fault record per episode.
  void report_late_samples_non_rt();
  // The laws' AFC divergence guard and torque exchange events: one log line each.
  void log_law_events_non_rt();
  // Every axis' supervisor is in running.
  bool all_running_non_rt() const;
  // "NAME: phase; NAME: phase" for the systemd STATUS line.
  std::string phases_non_rt() const;

  // ---- control thread ----
  // The axis' snapshot, refreshed from the loop's when it published a new one.
  AxisSnapshot snapshot_non_rt(std::size_t i);
  struct Fault {
    std::uint16_t code = 0;
    std::string text;
  };
  Fault fault_of_from_any(std::size_t i);
  std::deque<ctl::FaultRecord> fault_records_from_any();
  std::uint64_t faults_total_from_any() const { return faults_total_.load(); }

 private:
  struct AxisActions;  // AxisSupervisor::Actions of one axis
  void record_fault(int axis, const std::string& source, std::uint16_t code, const std::string& text);
  // The sensor node of axis i failed (its heartbeat, a reboot, an EMCY): fault text, supervisor.
  void sensor_fault(std::size_t i, const std::string& source, std::uint16_t code, const std::string& text);
  bool boot_axis(std::size_t i);
  bool boot_sensor_node(std::size_t i);  // its start-up (boot_config.h), before the drive's
  // Reads 0x603F; false when it could not be read. Logged and recorded either way.
  bool read_error_code(std::size_t i, std::uint16_t& code_out);
  // NMT enter pre-operational to the axis' node on the non-RT socket (logged).
  void enter_pre_operational(std::size_t i);
  AxisShared& shared(std::size_t i) { return bus_.shared(i); }

  const DaemonConfig& cfg_;
  ServiceBus& bus_;
  AfcMapService& afc_;
  const std::int64_t t_start_;
  std::vector<std::unique_ptr<AxisRuntime>> axes_;
  std::mutex faults_mu_;
  std::deque<ctl::FaultRecord> faults_;
  std::atomic<std::uint64_t> faults_total_{0};
  std::mutex snap_mu_;
};

}  // namespace hdtorque::daemon
