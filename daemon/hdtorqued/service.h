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
//   control socket ctl::ControlServer calling this class' ControlHandler methods.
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
#include <mutex>
#include <string>
#include <vector>

#include "daemon/ctl/control_server.h"
#include "daemon/hdtorqued/controller_binding.h"
#include "daemon/hdtorqued/cycle.h"
#include "daemon/hdtorqued/daemon_config.h"
#include "daemon/hdtorqued/telemetry_writer.h"

namespace hdtorque::daemon {

class Service final : public ctl::ControlHandler {
 public:
  explicit Service(DaemonConfig cfg);
  ~Service() override;

  // Runs until `stop` becomes true (signal handler) or a fatal error; returns the exit code.
  int run(const std::atomic<bool>& stop);

  ctl::StatusReport status_non_rt() override;
  ctl::StatsReport stats_non_rt() override;
  ctl::CommandResult afc_non_rt(const ctl::AfcCommand& cmd) override;
  ctl::CommandResult reference_non_rt(const ctl::ReferenceCommand& cmd) override;
  ctl::CommandResult gain_non_rt(const ctl::GainCommand& cmd) override;
  ctl::CommandResult record_non_rt(const ctl::RecordCommand& cmd) override;
  ctl::CommandResult fault_reset_non_rt(const ctl::FaultResetCommand& cmd) override;
  // identify start|abort (ident_run.h): checks, builds the excitation and the record buffer, hands
  // them to the RT side; the supervisor loop writes the record CSV when the run has ended.
  ctl::CommandResult identify_non_rt(const ctl::IdentifyCommand& cmd) override;
  // tare [axis] [cycles] (tare_store.h): checks the axes are at rest, has the loop average the sensor
  // at zero torque, stores and applies the offset; returns when the measurement is over.
  ctl::CommandResult tare_non_rt(const ctl::TareCommand& cmd) override;
  ctl::CommandResult exchange_non_rt(const ctl::ExchangeCommand& cmd, const ctl::PeerCredentials& peer,
                                     ctl::Descriptors& fds) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hdtorque::daemon
