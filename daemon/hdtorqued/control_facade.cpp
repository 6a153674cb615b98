// The control-socket commands of hdtorqued (ControlFacade, control_facade.h).
#include "daemon/hdtorqued/control_facade.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <vector>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

#include "common/version.h"
#include "daemon/hdtorqued/axis_waiting.h"
#include "daemon/config/tare_store.h"
#include "daemon/ident/record.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

namespace {
using Phase = AxisSupervisor::Phase;

ctl::LatencyReport to_ctl(const rt::LatencySummary& s) {
  ctl::LatencyReport o;
  o.min_us = s.min_us;
  o.avg_us = s.avg_us;
  o.p99_us = s.p99_us;
  o.max_us = s.max_us;
  return o;
}

template <typename F>
ctl::CommandResult for_axes(std::size_t n, std::optional<int> axis, F&& f) {
  if (axis && (*axis < 0 || static_cast<std::size_t>(*axis) >= n))
    return ctl::CommandResult::fail(ctl::ErrorKind::range,
                                    "axis " + std::to_string(*axis) + " does not exist (" +
                                        std::to_string(n) + " configured)");
  for (std::size_t i = 0; i < n; ++i)
    if (!axis || static_cast<std::size_t>(*axis) == i) {
      auto r = f(i);
      if (!r.ok()) return r;
    }
  return ctl::CommandResult::success();
}
}  // namespace

ctl::StatusReport ControlFacade::status_non_rt() {
  ctl::StatusReport r;
  static const char* states[] = {"starting", "running", "fault", "stopping"};
  r.daemon_state = states[std::clamp(daemon_state_.load(), 0, 3)];
  r.version = std::string(kVersion) + " (git " + kGitRevision + ")";
  r.interface = cfg_.bus.interface;
  r.uptime_s = seconds_since(t_start_);
  for (std::size_t i = 0; i < axes_.size(); ++i) r.axes.push_back(axis_status(i, r.uptime_s));
  r.cycle = stats_non_rt().cycle;
  r.recording = writer_.recording();
  r.record_path = writer_.path();
  r.record_rows = writer_.rows();
  r.faults_total = axes_.faults_total_from_any();
  const std::deque<ctl::FaultRecord> faults = axes_.fault_records_from_any();
  r.recent_faults.assign(faults.begin(), faults.end());
  return r;
}

namespace {
// The AFC harmonics of a law for `status`.
std::vector<ctl::HarmonicStatus> harmonic_status(const TorqueLaw& law) {
  std::vector<ctl::HarmonicStatus> out;
  int orders[16];
  double c[16], sn[16];
  const int nh = law.harmonics(orders, c, sn, 16);
  double gains[16] = {};
  bool frozen[16] = {};
  const int ng = law.harmonic_gains(gains, frozen, 16);
  for (int h = 0; h < nh; ++h) {
    ctl::HarmonicStatus hs;
    hs.harmonic = orders[h];
    hs.cos_nm = c[h];
    hs.sin_nm = sn[h];
    hs.amplitude_nm = std::hypot(c[h], sn[h]);
    if (h < ng) {
      hs.gain = gains[h];
      hs.frozen = frozen[h];
    }
    out.push_back(hs);
  }
  return out;
}

// The torque exchange part of `status` (reference.type external).
void exchange_status(const ExternalReference& x, const exchange::ExchangeSegment& seg, ctl::AxisStatus& st) {
  const ExternalCounters xc = x.counters_from_any();
  st.reference_kind = "external";
  st.exchange.active = true;
  st.exchange.path = seg.path();
  st.exchange.source = exchange::source_name(xc.source);
  st.exchange.client_pid = xc.client_pid;
  st.exchange.to_held = xc.to_held;
  st.exchange.to_safe = xc.to_safe;
  st.exchange.to_external = xc.to_external;
  st.exchange.accepted = xc.accepted;
  st.exchange.slew_limited = xc.slew_limited;
  for (std::size_t k = 0; k < exchange::kRejectCount; ++k)
    st.exchange.rejected.emplace_back(exchange::reject_name(static_cast<exchange::Reject>(k)), xc.rejected[k]);
}
}  // namespace

ctl::AxisStatus ControlFacade::axis_status(std::size_t i, double uptime_s) {
  AxisRuntime& a = axes_[i];
  const AxisSnapshot snap = axes_.snapshot_non_rt(i);
  ctl::AxisStatus st;
  st.index = static_cast<int>(i);
  st.node_id = a.cfg->node_id;
  st.name = a.cfg->name;
  st.nmt_state = canopen::nmt_state_name(static_cast<canopen::NmtState>(a.nmt_state.load()));
  st.statusword = bus_.cycle().axis(i).statusword.load();
  st.cia402_state = cia402::state_name(cia402::decode_statusword(st.statusword));
  st.fault = (st.statusword & cia402::kSwFault) != 0 ||
             a.sup->phase_from_any() == Phase::fault_held || a.sup->phase_from_any() == Phase::wait_reset ||
             a.sup->phase_from_any() == Phase::sensor_fault;
  {
    const AxisRuntimes::Fault f = axes_.fault_of_from_any(i);
    st.fault_code = f.code;
    st.fault_text = f.text;
  }
  st.afc_kind = control::to_string(a.law->afc_mode_from_any());
  st.afc_state = a.law->afc_mode_from_any() == control::AfcMode::off ? "off" : "adapting";
  st.harmonics = harmonic_status(*a.law);
  st.reference_kind = control::to_string(static_cast<control::ReferenceType>(a.law->active_reference_type()));
  st.reference_nm = snap.out.r_nm;
  st.torque_nm = snap.y_nm;
  st.command_nm = snap.out.u_nm;
  st.theta_m_rad = snap.out.theta_m_rad;
  st.omega_m_rad_s = snap.out.omega_m_rad_s;
  st.torque_step_nm = bus_.cycle().axis(i).rated_output_nm.load() / 1000.0;
  st.tare_nm = bus_.cycle().axis(i).tare_nm.load();
  if (a.cfg->pdo.torque_actual) st.torque_actual_nm = snap.torque_actual_nm;
  st.identification = ident_.status_non_rt(i);
  if (const ExternalReference* x = a.law->external()) exchange_status(*x, a.exchange, st);
  {
    const std::int64_t since = a.sup->phase_since_from_any();
    const double phase_start_s = static_cast<double>(since - t_start_) * 1e-9;
    AxisWaitInputs w;
    w.phase = a.sup->phase_from_any();
    w.phase_s = since == 0 ? uptime_s : seconds_since(since);
    w.node_id = a.cfg->node_id;
    w.controlling = bus_.cycle().axis(i).controlling.load();
    w.stale = bus_.cycle().axis(i).stale.load();
    w.tpdo_seen = bus_.cycle().axis(i).tpdo_seen.load();
    w.cia402_state = st.cia402_state;
    w.ident_hold = a.law->ident_hold_from_any();
    const std::deque<ctl::FaultRecord> faults = axes_.fault_records_from_any();
    for (auto it = faults.rbegin(); it != faults.rend(); ++it)
      if (it->axis == static_cast<int>(i) && it->source == "boot" && (since == 0 || it->t_s >= phase_start_s - 0.5)) {
        w.last_boot_error = it->text;
        break;
      }
    st.phase = AxisSupervisor::phase_name(w.phase);
    st.controlling = w.controlling;
    st.waiting_for = axis_waiting_for(w);
    st.last_error = axis_last_error(faults, static_cast<int>(i), uptime_s);
  }
  return st;
}

ctl::StatsReport ControlFacade::stats_non_rt() {
  ctl::StatsReport r;
  r.cycle.period_us = cfg_.cycle.period_us;
  r.cycle.cycles = bus_.stats().cycles.load();
  r.cycle.overruns = bus_.stats().overruns.load();
  r.cycle.missed_tpdos = bus_.stats().missed_tpdos.load();
  r.cycle.ring_drops = bus_.ring().drops();
  r.cycle.bus_errors = bus_.bus_errors_from_any();
  r.cycle.tx_dropped = bus_.stats().tx_dropped.load();
  r.cycle.wakeup = to_ctl(bus_.stats().wakeup.summary_non_rt());
  r.cycle.turnaround = to_ctl(bus_.stats().turnaround.summary_non_rt());
  {
    // Coarse views of the 1 µs histograms for `hdtorquectl stats`.
    static constexpr std::uint64_t kEdgesUs[] = {10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000};
    constexpr std::size_t kN = sizeof(kEdgesUs) / sizeof(kEdgesUs[0]);
    const std::pair<const char*, const rt::LatencyHistogram*> hs[] = {
        {"wakeup_lateness", &bus_.stats().wakeup}, {"turnaround", &bus_.stats().turnaround}};
    for (const auto& [name, hist] : hs) {
      ctl::Histogram h;
      h.name = name;
      h.unit = "us";
      std::uint64_t counts[kN + 1];
      hist->rebin_non_rt(kEdgesUs, kN, counts);
      for (std::size_t i = 0; i < kN; ++i) h.upper_edges.push_back(static_cast<double>(kEdgesUs[i]));
      h.counts.assign(counts, counts + kN + 1);
      r.histograms.push_back(std::move(h));
    }
  }
  r.counters.push_back({"skipped_periods", bus_.stats().skipped_periods.load()});
  r.counters.push_back({"foreign_frames", bus_.stats().foreign_frames.load()});
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const std::string p = "axis" + std::to_string(i) + ".";
    r.counters.push_back({p + "missed_tpdos", bus_.cycle().axis(i).missed_tpdos.load()});
    r.counters.push_back({p + "late_tpdos", bus_.cycle().axis(i).late_tpdos.load()});
    if (cfg_.axes[i].sample_counter_mapped()) {
      r.counters.push_back({p + "tpdo_lateness_last_cycles", bus_.cycle().axis(i).last_lateness_cycles.load()});
      r.counters.push_back({p + "tpdo_lateness_max_cycles", bus_.cycle().axis(i).max_lateness_cycles.load()});
      r.counters.push_back({p + "bad_sample_counters", bus_.cycle().axis(i).bad_sample_counters.load()});
    }
    r.counters.push_back({p + "controller_resets", bus_.cycle().axis(i).law_resets.load()});
    r.counters.push_back({p + "reboots", axes_[i].sup->reboots_from_any()});
    r.counters.push_back({p + "heartbeat_losses", axes_[i].sup->heartbeat_losses_from_any()});
    r.counters.push_back({p + "afc_guard_trips", axes_[i].law->guard_trips_from_any()});
    r.counters.push_back({p + "afc_guard_rearms", axes_[i].law->guard_rearms_from_any()});
  }
  return r;
}

ctl::CommandResult ControlFacade::afc_non_rt(const ctl::AfcCommand& cmd) {
  if (cmd.action == ctl::AfcAction::save) {  // the warm-start map (afc_map_service.h)
    if (!cmd.file.empty() && !cmd.axis && axes_.size() > 1)
      return ctl::CommandResult::fail(ctl::ErrorKind::malformed, "afc save FILE: name the axis (--axis) with several axes");
    std::string done_all;
    auto r = for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
      std::string done;
      const std::string err = afc_.save_non_rt(i, cmd.file, false, done);
      if (!err.empty())
        return ctl::CommandResult::fail(ctl::ErrorKind::state, axes_[i].cfg->name + ": AFC map not saved: " + err);
      spdlog::info("control: axis {}: AFC map saved: {}", axes_[i].cfg->name, done);
      done_all += (done_all.empty() ? "" : "; ") + axes_[i].cfg->name + ": " + done;
      return ctl::CommandResult::success();
    });
    if (r.ok()) r.message = "AFC map saved: " + done_all;
    return r;
  }
  LawCommand c;
  c.kind = cmd.action == ctl::AfcAction::on    ? LawCommand::Kind::afc_on
           : cmd.action == ctl::AfcAction::off ? LawCommand::Kind::afc_off
                                               : LawCommand::Kind::afc_reset;
  c.afc_kind = cmd.kind == ctl::AfcKindRequest::conventional ? 1
               : cmd.kind == ctl::AfcKindRequest::dob        ? 2
                                                             : 0;
  auto r = for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    return bus_.cycle().axis(i).commands.try_push(c)
               ? ctl::CommandResult::success()
               : ctl::CommandResult::fail(ctl::ErrorKind::state, "command queue of axis " +
                                                                     std::to_string(i) + " is full");
  });
  if (r.ok()) {
    r.message = "AFC command sent";
    spdlog::info("control: afc {} ({} axes)", cmd.action == ctl::AfcAction::on ? "on"
                                              : cmd.action == ctl::AfcAction::off ? "off" : "reset",
                 cmd.axis ? 1 : axes_.size());
  }
  return r;
}

ctl::CommandResult ControlFacade::reference_non_rt(const ctl::ReferenceCommand& cmd) {
  // Validate against every targeted axis first.
  auto check = for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    const double lim = axes_[i].cfg->scaling.torque_limit_nm;
    const double peak = std::abs(cmd.value_nm) + std::abs(cmd.amplitude_nm) + std::abs(cmd.offset_nm) +
                        std::abs(cmd.from_nm.value_or(0.0));
    if (peak > 2.0 * lim)
      return ctl::CommandResult::fail(ctl::ErrorKind::range,
                                      "reference beyond twice the torque limit of axis " + std::to_string(i));
    return ctl::CommandResult::success();
  });
  if (!check.ok()) return check;
  const double t_now = static_cast<double>(bus_.cycle().sync_count()) * cfg_.period_s();
  return for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    TorqueLaw& law = *axes_[i].law;
    control::ReferenceConfig rc;
    switch (cmd.kind) {
      case ctl::ReferenceKind::constant:
        rc.type = control::ReferenceType::constant;
        rc.value_nm = cmd.value_nm;
        break;
      case ctl::ReferenceKind::step:
        rc.type = control::ReferenceType::constant;
        rc.value_nm = cmd.from_nm.value_or(0.0);  // without `from`: rebased on the RT side
        rc.steps = {{t_now + cmd.at_s, cmd.value_nm - rc.value_nm}};
        break;
      case ctl::ReferenceKind::sine:
        rc.type = control::ReferenceType::sine;
        rc.amplitude_nm = cmd.amplitude_nm;
        rc.frequency_hz = cmd.frequency_hz;
        rc.offset_nm = cmd.offset_nm;
        break;
      case ctl::ReferenceKind::gravity:
        rc.type = control::ReferenceType::gravity;
        rc.amplitude_nm = cmd.amplitude_nm > 0 ? cmd.amplitude_nm : 35.4;
        rc.gear_ratio = cmd.ratio;
        break;
      case ctl::ReferenceKind::eq14:
        rc.type = control::ReferenceType::eq14;
        break;
      case ctl::ReferenceKind::configured:
        rc = law.configured_reference();
        break;
    }
    const bool from_current = cmd.kind == ctl::ReferenceKind::step && !cmd.from_nm;
    const auto q = law.queue_reference_non_rt(rc, from_current, bus_.cycle().axis(i).commands);
    if (q == TorqueLaw::QueueResult::previous_pending)
      return ctl::CommandResult::fail(ctl::ErrorKind::state,
                                      "previous reference change of axis " + std::to_string(i) +
                                          " not yet taken by the loop; retry");
    if (q == TorqueLaw::QueueResult::queue_full)
      return ctl::CommandResult::fail(ctl::ErrorKind::state, "command queue full");
    spdlog::info("control: axis {} reference {}", i, control::to_string(rc.type));
    return ctl::CommandResult::success("reference set");
  });
}

ctl::CommandResult ControlFacade::gain_non_rt(const ctl::GainCommand& cmd) {
  auto check = for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    int orders[16];
    double c[16], s[16];
    const int n = axes_[i].law->harmonics(orders, c, s, 16);
    for (int h = 0; h < n; ++h)
      if (orders[h] == cmd.harmonic) return ctl::CommandResult::success();
    return ctl::CommandResult::fail(ctl::ErrorKind::range, "harmonic " + std::to_string(cmd.harmonic) +
                                                               " is not configured on axis " +
                                                               std::to_string(i));
  });
  if (!check.ok()) return check;
  // The AFC loop must stay stable with the new gain (afc_stability.h; active mode and gains).
  auto stable = for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    const std::string why = axes_[i].law->check_gain_change_non_rt(cmd.harmonic, cmd.gain, i);
    return why.empty() ? ctl::CommandResult::success() : ctl::CommandResult::fail(ctl::ErrorKind::range, why);
  });
  if (!stable.ok()) return stable;
  LawCommand c;
  c.kind = LawCommand::Kind::gain;
  c.harmonic = cmd.harmonic;
  c.a = cmd.gain;
  return for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    return bus_.cycle().axis(i).commands.try_push(c)
               ? ctl::CommandResult::success("gain set")
               : ctl::CommandResult::fail(ctl::ErrorKind::state, "command queue full");
  });
}

ctl::CommandResult ControlFacade::record_non_rt(const ctl::RecordCommand& cmd) {
  if (!cmd.start) {
    writer_.stop_recording();
    return ctl::CommandResult::success("recording stopped, " + std::to_string(writer_.rows()) + " rows");
  }
  const std::string err = writer_.start_recording(cmd.path);
  if (!err.empty()) return ctl::CommandResult::fail(ctl::ErrorKind::failed, err);
  spdlog::info("telemetry: recording to {}", cmd.path);
  return ctl::CommandResult::success("recording to " + cmd.path);
}

ctl::CommandResult ControlFacade::fault_reset_non_rt(const ctl::FaultResetCommand& cmd) {
  return for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    axes_[i].sup->request_manual_reset();
    LawCommand release;  // also leaves the zero-torque hold after a stopped identification run
    release.kind = LawCommand::Kind::ident_release;
    (void)bus_.cycle().axis(i).commands.try_push(release);
    return ctl::CommandResult::success("fault reset requested");
  });
}

ctl::CommandResult ControlFacade::identify_non_rt(const ctl::IdentifyCommand& cmd) {
  return ident_.identify_non_rt(cmd);
}

// tare: every targeted axis must be at rest — operation enabled with fresh TPDOs, the request
// enable or run, not under identification (nor its zero-torque hold), |omega_m| at most
// identification.locked_max_speed_rad_s. The loop then holds torque 0, skips
// BusCycle::kTareSettleCycles samples and averages `cycles` of them (a missed sample, travel beyond
// identification.locked_max_travel_rad or another request ends it as disturbed: nothing changes).
// The mean sensor torque (before any tare) is the new tare: stored atomically, then applied.
ctl::CommandResult ControlFacade::tare_non_rt(const ctl::TareCommand& cmd) {
  using ctl::CommandResult;
  using ctl::ErrorKind;
  std::vector<std::size_t> targets;
  auto pick = for_axes(axes_.size(), cmd.axis, [&](std::size_t i) {
    targets.push_back(i);
    return CommandResult::success();
  });
  if (!pick.ok()) return pick;
  if (daemon_state_.load() == 3) return CommandResult::fail(ErrorKind::state, "the service is stopping");
  for (std::size_t i : targets)
    if (auto r = tare_refusal(i)) return *r;
  for (std::size_t i : targets) {
    AxisShared& sh = bus_.cycle().axis(i);
    sh.tare_sum_nm.store(0.0);
    sh.tare_samples.store(0);
    sh.tare_disturbed.store(false);
    sh.tare_cycles.store(static_cast<std::uint32_t>(cmd.cycles), std::memory_order_release);
  }
  spdlog::info("control: tare of {} axis(es), {} samples at zero torque", targets.size(), cmd.cycles);
  // Waits while the loop makes progress: given up when no SYNC went out for a second (in lockstep
  // plus the TPDO timeout, since wall-clock time per cycle is not bounded there).
  const auto stall_limit = std::chrono::milliseconds(
      1000 + (cfg_.cycle.lockstep ? static_cast<std::int64_t>(cfg_.cycle.lockstep_tpdo_timeout_ms) : 0));
  wait_for_tare(targets, stall_limit);
  std::string done;
  std::string failed;
  for (std::size_t i : targets) finish_tare(i, stall_limit, done, failed);
  if (!failed.empty())
    return CommandResult::fail(ErrorKind::failed, failed + (done.empty() ? "" : " (done: " + done + ")"));
  return CommandResult::success(done);
}

std::optional<ctl::CommandResult> ControlFacade::tare_refusal(std::size_t i) {
  using ctl::CommandResult;
  using ctl::ErrorKind;
  const std::string name = "axis " + std::to_string(i) + " (" + axes_[i].cfg->name + ")";
  if (ident_.busy_non_rt(i) || axes_[i].law->ident_hold_from_any())
    return CommandResult::fail(ErrorKind::state, name + " is under identification (or holds zero torque after "
                                                        "one: fault reset): no tare now");
  AxisShared& sh = bus_.cycle().axis(i);
  const AxisRequest req = sh.request.load();
  const bool enabled = cia402::decode_statusword(sh.statusword.load()) == cia402::State::operation_enabled;
  if (!enabled || (req != AxisRequest::enable && req != AxisRequest::run) || sh.stale.load() || !sh.tpdo_seen.load())
    return CommandResult::fail(ErrorKind::state, name + " is not operation enabled with fresh samples (CiA 402 " +
                                                     cia402::state_name(cia402::decode_statusword(sh.statusword.load())) +
                                                     "): a tare needs an enabled axis at rest");
  const double omega = axes_.snapshot_non_rt(i).out.omega_m_rad_s;
  if (std::abs(omega) > cfg_.identification.locked_max_speed_rad_s)
    return CommandResult::fail(ErrorKind::state, name + " is moving (|omega_m| = " + std::to_string(std::abs(omega)) +
                                                     " rad/s > identification.locked_max_speed_rad_s = " +
                                                     std::to_string(cfg_.identification.locked_max_speed_rad_s) +
                                                     "): a tare needs the axis at rest");
  if (sh.tare_cycles.load() != 0) return CommandResult::fail(ErrorKind::state, name + ": a tare is under way");
  return std::nullopt;
}

void ControlFacade::wait_for_tare(const std::vector<std::size_t>& targets, std::chrono::milliseconds stall_limit) {
  auto last_progress = std::chrono::steady_clock::now();
  std::uint64_t last_sync = bus_.cycle().sync_count();
  for (std::size_t i : targets) {
    AxisShared& sh = bus_.cycle().axis(i);
    while (sh.tare_cycles.load(std::memory_order_acquire) != 0) {
      const auto now = std::chrono::steady_clock::now();
      if (const std::uint64_t k = bus_.cycle().sync_count(); k != last_sync) {
        last_sync = k;
        last_progress = now;
      } else if (now - last_progress > stall_limit) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
}

void ControlFacade::finish_tare(std::size_t i, std::chrono::milliseconds stall_limit, std::string& done,
                                std::string& failed) {
  AxisShared& sh = bus_.cycle().axis(i);
  const std::string name = "axis " + std::to_string(i) + " (" + axes_[i].cfg->name + ")";
  if (sh.tare_cycles.exchange(0, std::memory_order_acq_rel) != 0) {
    failed += (failed.empty() ? "" : "; ") + name + ": the measurement did not finish: the loop sent no SYNC for " +
              std::to_string(stall_limit.count()) + " ms; tare unchanged";
    return;
  }
  const std::uint32_t n = sh.tare_samples.load();
  if (sh.tare_disturbed.load() || n == 0) {
    failed += (failed.empty() ? "" : "; ") + name +
              ": disturbed (a missed sample, the axis moved more than identification.locked_max_travel_rad, or "
              "its state changed) after " + std::to_string(n) + " samples; tare unchanged";
    return;
  }
  const double tare = sh.tare_sum_nm.load() / static_cast<double>(n);
  const std::string path = tare_file_path(cfg_.state_directory, cfg_.instance, axes_[i].cfg->name);
  const std::string err = write_tare_non_rt(path, tare);
  if (!err.empty()) {
    failed += (failed.empty() ? "" : "; ") + name + ": " + err + "; tare unchanged";
    return;
  }
  sh.tare_nm.store(tare, std::memory_order_release);
  spdlog::info("axis {}: sensor tare {} Nm ({} samples) stored in {}", axes_[i].cfg->name, tare, n, path);
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", tare);
  done += (done.empty() ? "" : "; ") + name + " tare " + b + " Nm (" + std::to_string(n) + " samples) in " + path;
}

// The torque exchange: hands out an axis' sealed state file, takes a claim with the client's sealed
// command file, gives a claim back (docs/client-interface.md). Peers have passed the control
// socket's own check; an axis with reference.group also requires membership of that group.
ctl::CommandResult ControlFacade::exchange_non_rt(const ctl::ExchangeCommand& cmd, const ctl::PeerCredentials& peer,
                                            ctl::Descriptors& fds) {
  AxisRuntime* ax = nullptr;
  for (std::size_t i = 0; i < axes_.size(); ++i)
    if (axes_[i].cfg->name == cmd.axis) ax = &axes_[i];
  if (ax == nullptr) return ctl::CommandResult::fail(ctl::ErrorKind::range, "no axis named '" + cmd.axis + "'");
  ExternalReference* x = ax->law->external();
  if (x == nullptr || !ax->exchange.valid() || !ax->cfg->external)
    return ctl::CommandResult::fail(ctl::ErrorKind::state,
                                    "axis " + cmd.axis + " has no external reference (reference.type: external)");
  ctl::CommandResult r = serve_exchange_request_non_rt(cmd, peer, fds, *x, ax->exchange, *ax->cfg->external);
  if (cmd.action == ctl::ExchangeAction::claim && r.ok()) spdlog::info("{}", r.message.substr(r.message.find(' ') + 1));
  if (cmd.action == ctl::ExchangeAction::claim && !r.ok())
    spdlog::warn("axis {}: claim by pid {} refused: {}", cmd.axis, peer.pid, r.message);
  if (cmd.action == ctl::ExchangeAction::release && r.ok()) spdlog::info("axis {}: claim released by pid {}", cmd.axis, peer.pid);
  return r;
}

}  // namespace hdtorque::daemon
