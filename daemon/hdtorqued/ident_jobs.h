// IdentJobs: hdtorqued's identification runs (`hdtorquectl identify`, ident_run.h), one job per axis
// at most: the start (checks, the excitation and the record buffer built, handed to the RT side),
// the abort, the status, and the record CSV written when the RT side has finished with the run.
//
// Threads: identify_non_rt(), status_non_rt() and busy_non_rt() on the control-socket thread;
// poll_non_rt() on the supervisor thread (every loop, and once at shutdown with the RT loop stopped).
// The RT side sees only the IdentPlan handed over through TorqueLaw and the axis' command queue.
// Lock: ident_mu guards the jobs and the run ids; the excitation is built without it (an
// `identify start` at a time: `building`).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "daemon/ctl/control_server.h"
#include "daemon/hdtorqued/axis_runtimes.h"
#include "daemon/hdtorqued/service_bus.h"
#include "daemon/ident/excitation.h"

namespace hdtorque::daemon {

class IdentJobs {
 public:
  // state: the service's daemon state (3: stopping), read before a start is handed over.
  IdentJobs(const DaemonConfig& config, ServiceBus& bus_owner, AxisRuntimes& axis_runtimes,
            const std::atomic<int>& state);
  ~IdentJobs();
  IdentJobs(const IdentJobs&) = delete;
  IdentJobs& operator=(const IdentJobs&) = delete;

  // identify start|abort: checks, builds the excitation and the record buffer, hands them to the
  // RT side; poll_non_rt() writes the record CSV when the run has ended.
  ctl::CommandResult identify_non_rt(const ctl::IdentifyCommand& cmd);
  // The identification part of `status` for axis i.
  ctl::IdentStatus status_non_rt(std::size_t i);
  // A run of axis i whose record is not yet written.
  bool busy_non_rt(std::size_t i);
  // Writes the record of every run the RT side has finished with; at_shutdown (the RT loop has
  // stopped): of every run not yet written, as a partial record stopped by the shutdown.
  void poll_non_rt(bool at_shutdown = false);

 private:
  // Identification run of one axis: the plan stays here until the RT side has finished with it and
  // the record is written.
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

  ctl::CommandResult abort_non_rt(const ctl::IdentifyCommand& cmd);
  ctl::CommandResult start_non_rt(const ctl::IdentifyCommand& cmd);
  // Why axis i cannot take a run now (not running, or the service stopping), else nullopt.
  std::optional<ctl::CommandResult> not_running(std::size_t i);
  // The refusal of a run above identification.max_samples, else nullopt.
  std::optional<ctl::CommandResult> sample_cap_refusal(const ctl::IdentifyCommand& cmd) const;
  // The job's excitation and temporary record file; a refusal when either cannot be made.
  std::optional<ctl::CommandResult> prepare_job(const ctl::IdentifyCommand& cmd, IdentJob& job,
                                                ident::ExcitationConfig& ec) const;
  std::unique_ptr<IdentPlan> make_plan(const ctl::IdentifyCommand& cmd, const IdentJob& job,
                                       const ident::ExcitationConfig& ec, double limit, double max_out) const;
  // Under ident_mu: the plan handed to axis i's law and queue, the job kept.
  ctl::CommandResult hand_over(const ctl::IdentifyCommand& cmd, std::unique_ptr<IdentJob> job,
                               std::unique_ptr<IdentPlan> plan, const ident::ExcitationConfig& ec, double max_out);
  bool active(std::size_t i) const;  // (ident_mu held)
  // The stop reason for status and record (motion guard: with the value and the limit).
  std::string stop_text(const IdentRun& run) const;

  const DaemonConfig& cfg_;
  ServiceBus& bus_;
  AxisRuntimes& axes_;
  const std::atomic<int>& daemon_state_;
  std::mutex ident_mu_;
  std::vector<std::unique_ptr<IdentJob>> jobs_;  // one slot per axis (guarded by ident_mu)
  std::uint64_t ident_ids_ = 0;                  // guarded by ident_mu
  std::atomic<bool> building_{false};  // an `identify start` builds its excitation (no lock held)
};

}  // namespace hdtorque::daemon
