#include "daemon/hdtorqued/ident_jobs.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "daemon/ident/record.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

using ctl::CommandResult;
using ctl::ErrorKind;
using Phase = AxisSupervisor::Phase;

IdentJobs::IdentJobs(const DaemonConfig& config, ServiceBus& bus_owner, AxisRuntimes& axis_runtimes,
                     const std::atomic<int>& state)
    : cfg_(config), bus_(bus_owner), axes_(axis_runtimes), daemon_state_(state), jobs_(config.axes.size()) {}

IdentJobs::~IdentJobs() = default;

std::string IdentJobs::stop_text(const IdentRun& run) const {
  const IdentStop why = run.stop_from_any();
  char buf[256];
  if (why == IdentStop::motion_speed) {
    std::snprintf(buf, sizeof buf, "motor speed %.3g rad/s above identification.locked_max_speed_rad_s = %.3g rad/s "
                  "(is the output locked?)", run.stop_value_from_any(), cfg_.identification.locked_max_speed_rad_s);
    return buf;
  }
  if (why == IdentStop::motion_travel) {
    std::snprintf(buf, sizeof buf, "motor angle travelled %.3g rad above identification.locked_max_travel_rad = %.3g "
                  "rad (is the output locked?)", run.stop_value_from_any(), cfg_.identification.locked_max_travel_rad);
    return buf;
  }
  return to_string(why);
}

void IdentJobs::poll_non_rt(bool at_shutdown) {
  std::lock_guard<std::mutex> lk(ident_mu_);
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRuntime& a = axes_[i];
    if (!jobs_[i] || jobs_[i]->written || !jobs_[i]->plan) continue;
    IdentJob& j = *jobs_[i];
    const IdentRun& run = a.law->identification();
    const bool finished = run.finished_id_from_any() == j.plan->id;
    // At shutdown the RT loop has stopped: a run it had not finished (still ramping, or its start
    // never taken) is not touched by it any more.
    if (!finished && !at_shutdown) continue;
    const IdentState st = finished ? run.state_from_any() : IdentState::aborted;
    const bool taken = finished || run.state_from_any() == IdentState::running || run.state_from_any() == IdentState::ramping;
    const std::size_t n = taken ? std::min(run.samples_from_any(), j.plan->total_samples) : 0;
    ident::IdentRecord rec;
    rec.axis = a.cfg->name;
    rec.period_s = cfg_.period_s();
    rec.loop_delay_cycles = 1;
    rec.mode = j.locked ? "open_loop" : "imc";
    rec.excitation = j.exc.cfg;
    rec.lines = j.exc.lines;
    const auto first = [n](const auto& v) { return std::vector(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n)); };
    rec.excitation_nm = first(j.plan->excitation_nm);
    rec.u_nm = first(j.plan->u_nm);
    rec.y_nm = first(j.plan->y_nm);
    rec.saturated = first(j.plan->saturated);
    j.final_state = st == IdentState::done ? "done" : "aborted";
    j.stop_reason = stop_text(run);
    const IdentStop why = run.stop_from_any();
    if (at_shutdown && (!finished || why == IdentStop::request_changed || why == IdentStop::none))
      j.stop_reason = "service stopped (SIGTERM or SIGINT) during the run";
    rec.stop_reason = st == IdentState::done ? "" : j.stop_reason;
    rec.partial = st != IdentState::done || n < j.plan->total_samples;
    try {
      ident::commit_record_csv(j.tmp_record_path, j.record_path, rec);
    } catch (const std::exception& e) {
      j.error = e.what();
    }
    j.plan.reset();
    j.samples = n;
    j.written = true;
    if (st == IdentState::done && j.error.empty())
      spdlog::info("axis {}: identification done, {} samples, record {}", a.cfg->name, n, j.record_path);
    else
      spdlog::warn("axis {}: identification {} ({}) after {} samples; {}record {}{}{}", a.cfg->name, j.final_state,
                   j.stop_reason, n, rec.partial ? "partial " : "", j.record_path,
                   j.error.empty() ? "" : " NOT written: " + j.error,
                   at_shutdown ? "" : "; the axis holds zero torque until 'fault reset'");
  }
}

ctl::IdentStatus IdentJobs::status_non_rt(std::size_t i) {
  ctl::IdentStatus d;
  AxisRuntime& a = axes_[i];
  d.hold = a.law->ident_hold_from_any();
  std::lock_guard<std::mutex> lk(ident_mu_);
  if (!jobs_[i]) return d;
  const IdentJob& j = *jobs_[i];
  const IdentRun& run = a.law->identification();
  const std::size_t n_per = j.exc.table.size();
  const std::size_t settle = static_cast<std::size_t>(j.exc.cfg.settle_periods) * n_per;
  d.mode = j.locked ? "locked" : "free";
  d.periods = j.periods;
  d.total_samples = j.exc.total_samples();
  d.record_path = j.record_path;
  std::size_t s = j.samples;
  if (j.written) {
    d.state = j.final_state;
    d.stop_reason = j.stop_reason;
    d.error = j.error;
  } else {
    // Until the record is written the run is not over for the client.
    const IdentState rs = run.state_from_any();
    const bool taken = run.finished_id_from_any() == j.plan->id || rs == IdentState::running ||
                       rs == IdentState::ramping;  // (no other run can be active: refused at start)
    s = taken ? run.samples_from_any() : 0;
    d.state = !taken || rs == IdentState::running ? "running" : "ramping";
    if (taken && rs != IdentState::running) d.stop_reason = stop_text(run);
  }
  d.samples = s;
  d.settling = s < settle && d.state == "running";
  if (n_per > 0 && s >= settle)
    d.period = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(j.periods), (s - settle) / n_per + 1));
  if (s >= d.total_samples) d.period = j.periods;
  return d;
}

bool IdentJobs::busy_non_rt(std::size_t i) {
  std::lock_guard<std::mutex> lk(ident_mu_);
  return active(i);
}

bool IdentJobs::active(std::size_t i) const {
  const auto& j = jobs_[i];
  return j && !j->written;
}

ctl::CommandResult IdentJobs::identify_non_rt(const ctl::IdentifyCommand& cmd) {
  if (cmd.axis && (*cmd.axis < 0 || static_cast<std::size_t>(*cmd.axis) >= axes_.size()))
    return CommandResult::fail(ErrorKind::range, "axis " + std::to_string(*cmd.axis) + " does not exist (" +
                                                     std::to_string(axes_.size()) + " configured)");
  return cmd.start ? start_non_rt(cmd) : abort_non_rt(cmd);
}

ctl::CommandResult IdentJobs::abort_non_rt(const ctl::IdentifyCommand& cmd) {
  std::lock_guard<std::mutex> lk(ident_mu_);
  std::size_t sent = 0;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    if (cmd.axis && static_cast<std::size_t>(*cmd.axis) != i) continue;
    if (!active(i)) continue;
    LawCommand c;
    c.kind = LawCommand::Kind::ident_abort;
    if (!bus_.cycle().axis(i).commands.try_push(c))
      return CommandResult::fail(ErrorKind::state, "command queue of axis " + std::to_string(i) + " is full; retry");
    spdlog::warn("control: identification abort requested on axis {}", axes_[i].cfg->name);
    ++sent;
  }
  if (sent == 0)
    return CommandResult::fail(ErrorKind::state, cmd.axis ? "no identification runs on axis " + std::to_string(*cmd.axis)
                                                          : std::string("no identification runs"));
  return CommandResult::success("identification abort requested (torque ramps to the bias, then to zero)");
}

// The axis must be running when the run is handed over; checked before the work and again after it.
std::optional<ctl::CommandResult> IdentJobs::not_running(std::size_t i) {
  AxisRuntime& a = axes_[i];
  AxisShared& sh = bus_.cycle().axis(i);
  const std::string name = "axis " + std::to_string(i) + " (" + a.cfg->name + ")";
  if (daemon_state_.load() == 3) return CommandResult::fail(ErrorKind::state, "the service is stopping");
  const bool enabled = cia402::decode_statusword(sh.statusword.load()) == cia402::State::operation_enabled;
  if (a.sup->phase_from_any() != Phase::running || !enabled || sh.request.load() != AxisRequest::run ||
      !sh.controlling.load())
    return CommandResult::fail(ErrorKind::state,
                               name + " is not operation enabled and running (phase " +
                                   AxisSupervisor::phase_name(a.sup->phase_from_any()) + ", CiA 402 " +
                                   cia402::state_name(cia402::decode_statusword(sh.statusword.load())) +
                                   "): identification needs a running axis");
  return std::nullopt;
}

std::optional<ctl::CommandResult> IdentJobs::sample_cap_refusal(const ctl::IdentifyCommand& cmd) const {
  constexpr int kSettle = 1;
  const std::uint64_t total = static_cast<std::uint64_t>(kSettle + std::max(cmd.periods, 0)) *
                              static_cast<std::uint64_t>(std::max(cmd.samples, 0));
  const std::uint64_t cap = cfg_.identification.max_samples;
  if (total <= cap) return std::nullopt;
  // 25 bytes per sample (excitation, u, y: 8 each; saturated: 1), plus the table twice.
  const double mb = (static_cast<double>(total) * 25.0 + static_cast<double>(cmd.samples) * 16.0) / 1e6;
  char msg[512];
  std::snprintf(msg, sizeof msg,
                "identification of (%d settle + %d periods) x %d samples = %llu samples refused: above "
                "identification.max_samples = %llu; it would hold %.0f MB of memory (25 bytes per sample, locked "
                "with the service's memory) and take %.0f s; lower --samples or --periods, or raise "
                "identification.max_samples",
                kSettle, cmd.periods, cmd.samples, static_cast<unsigned long long>(total),
                static_cast<unsigned long long>(cap), mb, static_cast<double>(total) * cfg_.period_s());
  return CommandResult::fail(ErrorKind::range, msg);
}

std::optional<ctl::CommandResult> IdentJobs::prepare_job(const ctl::IdentifyCommand& cmd, IdentJob& job,
                                                         ident::ExcitationConfig& ec) const {
  try {
    ec.kind = ident::parse_excitation_kind(cmd.excitation);
  } catch (const ident::IdentError& e) {
    return CommandResult::fail(ErrorKind::range, std::string("excitation refused: ") + e.what());
  }
  ec.amplitude_nm = cmd.amplitude_nm;
  ec.bias_nm = cmd.bias_nm;
  ec.f_lo_hz = cmd.f_lo_hz;
  ec.f_hi_hz = cmd.f_hi_hz;
  ec.samples_per_period = cmd.samples;
  ec.periods = cmd.periods;
  ec.settle_periods = 1;
  ec.seed = static_cast<std::uint32_t>(cmd.seed);
  try {
    job.exc = ident::make_excitation(ec, cfg_.period_s());  // O(N log N), no lock held
  } catch (const ident::IdentError& e) {
    return CommandResult::fail(ErrorKind::range, std::string("excitation refused: ") + e.what());
  }
  // The record is written beside its path and renamed at the end (the previous file kept until then):
  // the temporary file is created now, so an unwritable directory is refused before any torque.
  try {
    job.tmp_record_path = ident::reserve_record_file(cmd.record_path);
  } catch (const ident::IdentError& e) {
    return CommandResult::fail(ErrorKind::failed, e.what());
  }
  return std::nullopt;
}

std::unique_ptr<IdentPlan> IdentJobs::make_plan(const ctl::IdentifyCommand& cmd, const IdentJob& job,
                                                const ident::ExcitationConfig& ec, double limit,
                                                double max_out) const {
  auto plan = std::make_unique<IdentPlan>();
  plan->mode = cmd.locked ? IdentMode::locked : IdentMode::free;
  plan->table = job.exc.table;
  plan->settle_samples = static_cast<std::size_t>(ec.settle_periods) * job.exc.table.size();
  plan->total_samples = job.exc.total_samples();
  plan->bias_nm = cmd.bias_nm;
  plan->limit_nm = limit;
  plan->max_output_nm = max_out;
  plan->max_saturation_share = cfg_.identification.max_saturation_share;
  plan->ramp_cycles = static_cast<std::uint32_t>(static_cast<std::uint64_t>(cfg_.identification.ramp_ms) * 1000 /
                                                 cfg_.cycle.period_us);
  plan->max_missed = cfg_.identification.max_missed_tpdos;
  plan->max_speed_rad_s = cfg_.identification.locked_max_speed_rad_s;
  plan->max_travel_rad = cfg_.identification.locked_max_travel_rad;
  plan->allocate_record_non_rt();  // every sample of the run, before the hand-over
  return plan;
}

ctl::CommandResult IdentJobs::start_non_rt(const ctl::IdentifyCommand& cmd) {
  const std::size_t i = static_cast<std::size_t>(cmd.axis.value_or(0));
  AxisRuntime& a = axes_[i];
  {
    std::lock_guard<std::mutex> lk(ident_mu_);
    for (std::size_t k = 0; k < axes_.size(); ++k)
      if (active(k))
        return CommandResult::fail(ErrorKind::state, "an identification already runs on axis " + std::to_string(k) +
                                                         " (identify abort stops it)");
  }
  // One start at a time: the excitation is built below without ident_mu, which the supervisor takes
  // every loop (poll_non_rt) and `status` takes too.
  bool expected = false;
  if (!building_.compare_exchange_strong(expected, true))
    return CommandResult::fail(ErrorKind::state, "another identification start is being prepared; retry");
  struct Building {
    std::atomic<bool>& flag;
    ~Building() { flag.store(false); }
  } building_guard{building_};
  if (auto r = not_running(i)) return *r;
  const double limit = a.cfg->scaling.torque_limit_nm;
  const std::string name = "axis " + std::to_string(i) + " (" + a.cfg->name + ")";
  if (std::abs(cmd.bias_nm) + cmd.amplitude_nm > limit)
    return CommandResult::fail(ErrorKind::range, "|bias| + amplitude = " + std::to_string(std::abs(cmd.bias_nm) + cmd.amplitude_nm) +
                                                     " Nm exceeds the torque limit " + std::to_string(limit) + " Nm of " + name);
  // The sample cap, before anything is allocated.
  if (auto r = sample_cap_refusal(cmd)) return *r;
  const double max_out = cfg_.identification.max_output_for(limit);

  auto job = std::make_unique<IdentJob>();
  ident::ExcitationConfig ec;
  if (auto r = prepare_job(cmd, *job, ec)) return *r;
  auto plan = make_plan(cmd, *job, ec, limit, max_out);
  return hand_over(cmd, std::move(job), std::move(plan), ec, max_out);
}

ctl::CommandResult IdentJobs::hand_over(const ctl::IdentifyCommand& cmd, std::unique_ptr<IdentJob> job,
                                        std::unique_ptr<IdentPlan> plan, const ident::ExcitationConfig& ec,
                                        double max_out) {
  const std::size_t i = static_cast<std::size_t>(cmd.axis.value_or(0));
  AxisRuntime& a = axes_[i];
  AxisShared& sh = bus_.cycle().axis(i);
  const std::string name = "axis " + std::to_string(i) + " (" + a.cfg->name + ")";
  std::lock_guard<std::mutex> lk(ident_mu_);
  auto refuse = [&](CommandResult r) {
    ident::discard_record_file(job->tmp_record_path);
    return r;
  };
  if (auto r = not_running(i)) return refuse(*r);
  plan->id = ++ident_ids_;
  LawCommand c;
  if (!a.law->prepare_identification_non_rt(plan.get(), c))
    return refuse(CommandResult::fail(ErrorKind::state, "a previous identification start of " + name + " is not yet taken; retry"));
  if (!sh.commands.try_push(c)) {
    a.law->cancel_identification_non_rt(plan.get());
    return refuse(CommandResult::fail(ErrorKind::state, "command queue of " + name + " is full; retry"));
  }
  job->plan = std::move(plan);
  job->record_path = cmd.record_path;
  job->locked = cmd.locked;
  job->periods = cmd.periods;
  char msg[320];
  std::snprintf(msg, sizeof msg, "identification started on axis %zu: %s, %.1f s (1 settle + %d periods of %d samples), "
                "%zu lines %.3g..%.3g Hz (%s), record %s", i, cmd.locked ? "locked (open loop)" : "free (IMC)",
                job->exc.duration_s(), cmd.periods, cmd.samples, job->exc.lines.size(), cmd.f_lo_hz, cmd.f_hi_hz,
                ident::to_string(ec.kind),
                cmd.record_path.c_str());
  spdlog::info("control: {}; amplitude {} Nm peak, bias {} Nm, |y| limit {} Nm{}", msg, cmd.amplitude_nm, cmd.bias_nm,
               max_out, cmd.locked ? fmt::format(", motion guard |w_m| <= {} rad/s, |dtheta_m| <= {} rad",
                                                 cfg_.identification.locked_max_speed_rad_s,
                                                 cfg_.identification.locked_max_travel_rad)
                                   : std::string());
  jobs_[i] = std::move(job);
  return CommandResult::success(msg);
}

}  // namespace hdtorque::daemon
