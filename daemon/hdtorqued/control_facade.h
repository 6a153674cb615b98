// ControlFacade: hdtorqued's control-socket commands (ctl::ControlHandler): status, stats, afc,
// reference, gain, record, fault reset, identify, tare, exchange. It keeps no state of its own: it
// reads from and queues into the owners — the bus (BusCycle's AxisShared, the statistics), the axes'
// runtimes (supervisor, snapshot, fault records), the AFC warm start, the identification jobs and
// the telemetry writer.
//
// Threads: every method runs on the control-socket thread (ctl::ControlServer); what it reads from
// the RT side is atomic or a snapshot, and the locks it takes are the owners' (through their
// methods). tare_non_rt() blocks that thread until the measurement is over.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "daemon/ctl/control_server.h"
#include "daemon/hdtorqued/afc_map_service.h"
#include "daemon/hdtorqued/axis_runtimes.h"
#include "daemon/hdtorqued/ident_jobs.h"
#include "daemon/hdtorqued/service_bus.h"
#include "daemon/hdtorqued/telemetry_writer.h"

namespace hdtorque::daemon {

class ControlFacade final : public ctl::ControlHandler {
 public:
  // state: the daemon state, 0 starting, 1 running, 2 fault, 3 stopping (the supervisor's); t0: the
  // daemon's start (uptime).
  ControlFacade(const DaemonConfig& config, std::int64_t t0, const std::atomic<int>& state, ServiceBus& bus_owner,
                AxisRuntimes& axis_runtimes, AfcMapService& afc_maps, IdentJobs& ident_jobs,
                TelemetryWriter& telemetry)
      : cfg_(config), t_start_(t0), daemon_state_(state), bus_(bus_owner), axes_(axis_runtimes), afc_(afc_maps),
        ident_(ident_jobs), writer_(telemetry) {}

  ctl::StatusReport status_non_rt() override;
  ctl::StatsReport stats_non_rt() override;
  ctl::CommandResult afc_non_rt(const ctl::AfcCommand& cmd) override;
  ctl::CommandResult reference_non_rt(const ctl::ReferenceCommand& cmd) override;
  ctl::CommandResult gain_non_rt(const ctl::GainCommand& cmd) override;
  ctl::CommandResult record_non_rt(const ctl::RecordCommand& cmd) override;
  ctl::CommandResult fault_reset_non_rt(const ctl::FaultResetCommand& cmd) override;
  // identify start|abort: IdentJobs (ident_jobs.h).
  ctl::CommandResult identify_non_rt(const ctl::IdentifyCommand& cmd) override;
  // tare [axis] [cycles] (tare_store.h): checks the axes are at rest, has the loop average the sensor
  // at zero torque, stores and applies the offset; returns when the measurement is over.
  ctl::CommandResult tare_non_rt(const ctl::TareCommand& cmd) override;
  ctl::CommandResult exchange_non_rt(const ctl::ExchangeCommand& cmd, const ctl::PeerCredentials& peer,
                                     ctl::Descriptors& fds) override;

 private:
  // One axis of `status` (uptime_s: the report's).
  ctl::AxisStatus axis_status(std::size_t i, double uptime_s);
  // Why axis i cannot be tared now, else nullopt.
  std::optional<ctl::CommandResult> tare_refusal(std::size_t i);
  // Waits while the loop makes progress until every target's measurement ended or the loop stalled
  // for `stall_limit`.
  void wait_for_tare(const std::vector<std::size_t>& targets, std::chrono::milliseconds stall_limit);
  // Axis i's measurement ended: the tare stored and applied (appended to `done`), else why (`failed`).
  void finish_tare(std::size_t i, std::chrono::milliseconds stall_limit, std::string& done, std::string& failed);

  const DaemonConfig& cfg_;
  const std::int64_t t_start_;
  const std::atomic<int>& daemon_state_;
  ServiceBus& bus_;
  AxisRuntimes& axes_;
  AfcMapService& afc_;
  IdentJobs& ident_;
  TelemetryWriter& writer_;
};

}  // namespace hdtorque::daemon
