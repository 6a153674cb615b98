// The control-socket commands of hdtorqued (ctl::ControlHandler, called on the control-socket
// thread): status, stats, afc, reference, gain, record, fault reset, identify.
//
// They stay members of Service rather than a ControlHandler type of their own: every one of them
// reads or queues into the same Service::Impl state the supervisor owns (axes, BusCycle's AxisShared,
// the fault records and identification jobs under their mutexes, the telemetry writer), so a
// separate type would need the whole of Impl all the same and would only add a forwarding layer.
// The file split keeps them apart from the start-up, supervisor and shutdown code.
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
#include "daemon/hdtorqued/service.h"
#include "daemon/hdtorqued/service_impl.h"
#include "daemon/hdtorqued/tare_store.h"
#include "daemon/ident/record.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

namespace {
using Phase = AxisSupervisor::Phase;

ctl::LatencySummary to_ctl(const rt::LatencySummary& s) {
  ctl::LatencySummary o;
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

ctl::StatusReport Service::status_non_rt() {
  Impl& m = *impl_;
  ctl::StatusReport r;
  static const char* states[] = {"starting", "running", "fault", "stopping"};
  r.daemon_state = states[std::clamp(m.daemon_state.load(), 0, 3)];
  r.version = std::string(kVersion) + " (git " + kGitRevision + ")";
  r.interface = m.cfg.bus.interface;
  r.uptime_s = seconds_since(m.t_start);
  std::lock_guard<std::mutex> lk(m.snap_mu);
  for (std::size_t i = 0; i < m.axes.size(); ++i) {
    auto& a = *m.axes[i];
    AxisSnapshot s;
    if (m.cycle->axis(i).snapshot.take(s)) a.snap = s;
    ctl::AxisStatus st;
    st.index = static_cast<int>(i);
    st.node_id = a.cfg->node_id;
    st.name = a.cfg->name;
    st.nmt_state = canopen::nmt_state_name(static_cast<canopen::NmtState>(a.nmt_state.load()));
    st.statusword = m.cycle->axis(i).statusword.load();
    st.cia402_state = cia402::state_name(cia402::decode_statusword(st.statusword));
    st.fault = (st.statusword & cia402::kSwFault) != 0 ||
               a.sup->phase_from_any() == Phase::fault_held || a.sup->phase_from_any() == Phase::wait_reset ||
               a.sup->phase_from_any() == Phase::sensor_fault;
    {
      std::lock_guard<std::mutex> lf(m.faults_mu);
      st.fault_code = a.fault_code;
      st.fault_text = a.fault_text;
    }
    st.afc_kind = control::to_string(a.law->afc_mode_from_any());
    st.afc_state = a.law->afc_mode_from_any() == control::AfcMode::off ? "off" : "adapting";
    int orders[16];
    double c[16], sn[16];
    const int nh = a.law->harmonics(orders, c, sn, 16);
    double gains[16] = {};
    bool frozen[16] = {};
    const int ng = a.law->harmonic_gains(gains, frozen, 16);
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
      st.harmonics.push_back(hs);
    }
    st.reference_kind = control::to_string(static_cast<control::ReferenceType>(a.law->active_reference_type()));
    st.reference_nm = a.snap.out.r_nm;
    st.torque_nm = a.snap.y_nm;
    st.command_nm = a.snap.out.u_nm;
    st.theta_m_rad = a.snap.out.theta_m_rad;
    st.omega_m_rad_s = a.snap.out.omega_m_rad_s;
    st.torque_step_nm = m.cycle->axis(i).rated_output_nm.load() / 1000.0;
    st.tare_nm = m.cycle->axis(i).tare_nm.load();
    if (a.cfg->pdo.torque_actual) st.torque_actual_nm = a.snap.torque_actual_nm;
    st.identification = m.ident_status(i);
    if (const ExternalReference* x = a.law->external()) {
      const ExternalCounters xc = x->counters_from_any();
      st.reference_kind = "external";
      st.exchange.active = true;
      st.exchange.path = a.exchange.path();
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
    {
      const std::int64_t since = a.sup->phase_since_from_any();
      const double phase_start_s = static_cast<double>(since - m.t_start) * 1e-9;
      AxisWaitInputs w;
      w.phase = a.sup->phase_from_any();
      w.phase_s = since == 0 ? r.uptime_s : seconds_since(since);
      w.node_id = a.cfg->node_id;
      w.controlling = m.cycle->axis(i).controlling.load();
      w.stale = m.cycle->axis(i).stale.load();
      w.tpdo_seen = m.cycle->axis(i).tpdo_seen.load();
      w.cia402_state = st.cia402_state;
      w.ident_hold = a.law->ident_hold_from_any();
      std::lock_guard<std::mutex> lf(m.faults_mu);
      for (auto it = m.faults.rbegin(); it != m.faults.rend(); ++it)
        if (it->axis == static_cast<int>(i) && it->source == "boot" && (since == 0 || it->t_s >= phase_start_s - 0.5)) {
          w.last_boot_error = it->text;
          break;
        }
      st.phase = AxisSupervisor::phase_name(w.phase);
      st.controlling = w.controlling;
      st.waiting_for = axis_waiting_for(w);
      st.last_error = axis_last_error(m.faults, static_cast<int>(i), r.uptime_s);
    }
    r.axes.push_back(st);
  }
  r.cycle = stats_non_rt().cycle;
  r.recording = m.writer && m.writer->recording();
  r.record_path = m.writer ? m.writer->path() : "";
  r.record_rows = m.writer ? m.writer->rows() : 0;
  r.faults_total = m.faults_total.load();
  std::lock_guard<std::mutex> lf(m.faults_mu);
  r.recent_faults.assign(m.faults.begin(), m.faults.end());
  return r;
}

ctl::StatsReport Service::stats_non_rt() {
  Impl& m = *impl_;
  ctl::StatsReport r;
  r.cycle.period_us = m.cfg.cycle.period_us;
  r.cycle.cycles = m.stats->cycles.load();
  r.cycle.overruns = m.stats->overruns.load();
  r.cycle.missed_tpdos = m.stats->missed_tpdos.load();
  r.cycle.ring_drops = m.ring->drops();
  r.cycle.bus_errors = m.nrt ? m.nrt->bus_errors.load() : 0;
  r.cycle.tx_dropped = m.stats->tx_dropped.load();
  r.cycle.wakeup = to_ctl(m.stats->wakeup.summary_non_rt());
  r.cycle.turnaround = to_ctl(m.stats->turnaround.summary_non_rt());
  {
    // Coarse views of the 1 µs histograms for `hdtorquectl stats`.
    static constexpr std::uint64_t kEdgesUs[] = {10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000};
    constexpr std::size_t kN = sizeof(kEdgesUs) / sizeof(kEdgesUs[0]);
    const std::pair<const char*, const rt::LatencyHistogram*> hs[] = {
        {"wakeup_lateness", &m.stats->wakeup}, {"turnaround", &m.stats->turnaround}};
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
  r.counters.push_back({"skipped_periods", m.stats->skipped_periods.load()});
  r.counters.push_back({"foreign_frames", m.stats->foreign_frames.load()});
  for (std::size_t i = 0; i < m.axes.size(); ++i) {
    const std::string p = "axis" + std::to_string(i) + ".";
    r.counters.push_back({p + "missed_tpdos", m.cycle->axis(i).missed_tpdos.load()});
    r.counters.push_back({p + "late_tpdos", m.cycle->axis(i).late_tpdos.load()});
    if (m.cfg.axes[i].sample_counter_mapped()) {
      r.counters.push_back({p + "tpdo_lateness_last_cycles", m.cycle->axis(i).last_lateness_cycles.load()});
      r.counters.push_back({p + "tpdo_lateness_max_cycles", m.cycle->axis(i).max_lateness_cycles.load()});
      r.counters.push_back({p + "bad_sample_counters", m.cycle->axis(i).bad_sample_counters.load()});
    }
    r.counters.push_back({p + "controller_resets", m.cycle->axis(i).law_resets.load()});
    r.counters.push_back({p + "reboots", m.axes[i]->sup->reboots_from_any()});
    r.counters.push_back({p + "heartbeat_losses", m.axes[i]->sup->heartbeat_losses_from_any()});
    r.counters.push_back({p + "afc_guard_trips", m.axes[i]->law->guard_trips_from_any()});
    r.counters.push_back({p + "afc_guard_rearms", m.axes[i]->law->guard_rearms_from_any()});
  }
  return r;
}

ctl::CommandResult Service::afc_non_rt(const ctl::AfcCommand& cmd) {
  Impl& m = *impl_;
  if (cmd.action == ctl::AfcAction::save) {  // the warm-start map (afc_map_service.cpp)
    if (!cmd.file.empty() && !cmd.axis && m.axes.size() > 1)
      return ctl::CommandResult::fail(ctl::ErrorKind::malformed, "afc save FILE: name the axis (--axis) with several axes");
    std::string done_all;
    auto r = for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
      std::string done;
      const std::string err = m.save_afc_map(i, cmd.file, false, done);
      if (!err.empty())
        return ctl::CommandResult::fail(ctl::ErrorKind::state, m.axes[i]->cfg->name + ": AFC map not saved: " + err);
      spdlog::info("control: axis {}: AFC map saved: {}", m.axes[i]->cfg->name, done);
      done_all += (done_all.empty() ? "" : "; ") + m.axes[i]->cfg->name + ": " + done;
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
  auto r = for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    return m.cycle->axis(i).commands.try_push(c)
               ? ctl::CommandResult::success()
               : ctl::CommandResult::fail(ctl::ErrorKind::state, "command queue of axis " +
                                                                     std::to_string(i) + " is full");
  });
  if (r.ok()) {
    r.message = "AFC command sent";
    spdlog::info("control: afc {} ({} axes)", cmd.action == ctl::AfcAction::on ? "on"
                                              : cmd.action == ctl::AfcAction::off ? "off" : "reset",
                 cmd.axis ? 1 : m.axes.size());
  }
  return r;
}

ctl::CommandResult Service::reference_non_rt(const ctl::ReferenceCommand& cmd) {
  Impl& m = *impl_;
  // Validate against every targeted axis first.
  auto check = for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    const double lim = m.axes[i]->cfg->scaling.torque_limit_nm;
    const double peak = std::abs(cmd.value_nm) + std::abs(cmd.amplitude_nm) + std::abs(cmd.offset_nm) +
                        std::abs(cmd.from_nm.value_or(0.0));
    if (peak > 2.0 * lim)
      return ctl::CommandResult::fail(ctl::ErrorKind::range,
                                      "reference beyond twice the torque limit of axis " + std::to_string(i));
    return ctl::CommandResult::success();
  });
  if (!check.ok()) return check;
  const double t_now = static_cast<double>(m.cycle->sync_count()) * m.cfg.period_s();
  return for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    TorqueLaw& law = *m.axes[i]->law;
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
    const auto q = law.queue_reference_non_rt(rc, from_current, m.cycle->axis(i).commands);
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

ctl::CommandResult Service::gain_non_rt(const ctl::GainCommand& cmd) {
  Impl& m = *impl_;
  auto check = for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    int orders[16];
    double c[16], s[16];
    const int n = m.axes[i]->law->harmonics(orders, c, s, 16);
    for (int h = 0; h < n; ++h)
      if (orders[h] == cmd.harmonic) return ctl::CommandResult::success();
    return ctl::CommandResult::fail(ctl::ErrorKind::range, "harmonic " + std::to_string(cmd.harmonic) +
                                                               " is not configured on axis " +
                                                               std::to_string(i));
  });
  if (!check.ok()) return check;
  // The AFC loop must stay stable with the new gain (afc_stability.h; active mode and gains).
  auto stable = for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    const std::string why = m.axes[i]->law->check_gain_change_non_rt(cmd.harmonic, cmd.gain, i);
    return why.empty() ? ctl::CommandResult::success() : ctl::CommandResult::fail(ctl::ErrorKind::range, why);
  });
  if (!stable.ok()) return stable;
  LawCommand c;
  c.kind = LawCommand::Kind::gain;
  c.harmonic = cmd.harmonic;
  c.a = cmd.gain;
  return for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    return m.cycle->axis(i).commands.try_push(c)
               ? ctl::CommandResult::success("gain set")
               : ctl::CommandResult::fail(ctl::ErrorKind::state, "command queue full");
  });
}

ctl::CommandResult Service::record_non_rt(const ctl::RecordCommand& cmd) {
  Impl& m = *impl_;
  if (!cmd.start) {
    m.writer->stop_recording();
    return ctl::CommandResult::success("recording stopped, " + std::to_string(m.writer->rows()) + " rows");
  }
  const std::string err = m.writer->start_recording(cmd.path);
  if (!err.empty()) return ctl::CommandResult::fail(ctl::ErrorKind::failed, err);
  spdlog::info("telemetry: recording to {}", cmd.path);
  return ctl::CommandResult::success("recording to " + cmd.path);
}

ctl::CommandResult Service::fault_reset_non_rt(const ctl::FaultResetCommand& cmd) {
  Impl& m = *impl_;
  return for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    m.axes[i]->sup->request_manual_reset();
    LawCommand release;  // also leaves the zero-torque hold after a stopped identification run
    release.kind = LawCommand::Kind::ident_release;
    (void)m.cycle->axis(i).commands.try_push(release);
    return ctl::CommandResult::success("fault reset requested");
  });
}


ctl::IdentStatus Service::Impl::ident_status(std::size_t i) {
  ctl::IdentStatus d;
  Axis& a = *axes[i];
  d.hold = a.law->ident_hold_from_any();
  std::lock_guard<std::mutex> lk(ident_mu);
  if (!a.ident_job) return d;
  const Axis::IdentJob& j = *a.ident_job;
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
    if (taken && rs != IdentState::running) d.stop_reason = ident_stop_text(run);
  }
  d.samples = s;
  d.settling = s < settle && d.state == "running";
  if (n_per > 0 && s >= settle)
    d.period = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(j.periods), (s - settle) / n_per + 1));
  if (s >= d.total_samples) d.period = j.periods;
  return d;
}


ctl::CommandResult Service::identify_non_rt(const ctl::IdentifyCommand& cmd) {
  using ctl::CommandResult;
  using ctl::ErrorKind;
  Impl& m = *impl_;
  if (cmd.axis && (*cmd.axis < 0 || static_cast<std::size_t>(*cmd.axis) >= m.axes.size()))
    return CommandResult::fail(ErrorKind::range, "axis " + std::to_string(*cmd.axis) + " does not exist (" +
                                                     std::to_string(m.axes.size()) + " configured)");
  auto active = [&](std::size_t i) {  // (ident_mu held)
    const auto& j = m.axes[i]->ident_job;
    return j && !j->written;
  };
  if (!cmd.start) {
    std::lock_guard<std::mutex> lk(m.ident_mu);
    std::size_t sent = 0;
    for (std::size_t i = 0; i < m.axes.size(); ++i) {
      if (cmd.axis && static_cast<std::size_t>(*cmd.axis) != i) continue;
      if (!active(i)) continue;
      LawCommand c;
      c.kind = LawCommand::Kind::ident_abort;
      if (!m.cycle->axis(i).commands.try_push(c))
        return CommandResult::fail(ErrorKind::state, "command queue of axis " + std::to_string(i) + " is full; retry");
      spdlog::warn("control: identification abort requested on axis {}", m.axes[i]->cfg->name);
      ++sent;
    }
    if (sent == 0)
      return CommandResult::fail(ErrorKind::state, cmd.axis ? "no identification runs on axis " + std::to_string(*cmd.axis)
                                                            : std::string("no identification runs"));
    return CommandResult::success("identification abort requested (torque ramps to the bias, then to zero)");
  }

  const std::size_t i = static_cast<std::size_t>(cmd.axis.value_or(0));
  Impl::Axis& a = *m.axes[i];
  AxisShared& sh = m.cycle->axis(i);
  const std::string name = "axis " + std::to_string(i) + " (" + a.cfg->name + ")";
  // The axis must be running when the run is handed over; checked before the work and again after it.
  auto not_running = [&]() -> std::optional<CommandResult> {
    if (m.daemon_state.load() == 3) return CommandResult::fail(ErrorKind::state, "the service is stopping");
    const bool enabled = cia402::decode_statusword(sh.statusword.load()) == cia402::State::OperationEnabled;
    if (a.sup->phase_from_any() != Phase::running || !enabled || sh.request.load() != AxisRequest::run ||
        !sh.controlling.load())
      return CommandResult::fail(ErrorKind::state,
                                 name + " is not operation enabled and running (phase " +
                                     AxisSupervisor::phase_name(a.sup->phase_from_any()) + ", CiA 402 " +
                                     cia402::state_name(cia402::decode_statusword(sh.statusword.load())) +
                                     "): identification needs a running axis");
    return std::nullopt;
  };
  {
    std::lock_guard<std::mutex> lk(m.ident_mu);
    for (std::size_t k = 0; k < m.axes.size(); ++k)
      if (active(k))
        return CommandResult::fail(ErrorKind::state, "an identification already runs on axis " + std::to_string(k) +
                                                         " (identify abort stops it)");
  }
  // One start at a time: the excitation is built below without ident_mu, which the supervisor takes
  // every loop (poll_identification) and `status` takes too.
  bool expected = false;
  if (!m.ident_building.compare_exchange_strong(expected, true))
    return CommandResult::fail(ErrorKind::state, "another identification start is being prepared; retry");
  struct Building {
    std::atomic<bool>& flag;
    ~Building() { flag.store(false); }
  } building{m.ident_building};
  if (auto r = not_running()) return *r;
  const double limit = a.cfg->scaling.torque_limit_nm;
  if (std::abs(cmd.bias_nm) + cmd.amplitude_nm > limit)
    return CommandResult::fail(ErrorKind::range, "|bias| + amplitude = " + std::to_string(std::abs(cmd.bias_nm) + cmd.amplitude_nm) +
                                                     " Nm exceeds the torque limit " + std::to_string(limit) + " Nm of " + name);
  // The sample cap, before anything is allocated.
  {
    constexpr int kSettle = 1;
    const std::uint64_t total = static_cast<std::uint64_t>(kSettle + std::max(cmd.periods, 0)) *
                                static_cast<std::uint64_t>(std::max(cmd.samples, 0));
    const std::uint64_t cap = m.cfg.identification.max_samples;
    if (total > cap) {
      // 25 bytes per sample (excitation, u, y: 8 each; saturated: 1), plus the table twice.
      const double mb = (static_cast<double>(total) * 25.0 + static_cast<double>(cmd.samples) * 16.0) / 1e6;
      char msg[512];
      std::snprintf(msg, sizeof msg,
                    "identification of (%d settle + %d periods) x %d samples = %llu samples refused: above "
                    "identification.max_samples = %llu; it would hold %.0f MB of memory (25 bytes per sample, locked "
                    "with the service's memory) and take %.0f s; lower --samples or --periods, or raise "
                    "identification.max_samples",
                    kSettle, cmd.periods, cmd.samples, static_cast<unsigned long long>(total),
                    static_cast<unsigned long long>(cap), mb, static_cast<double>(total) * m.cfg.period_s());
      return CommandResult::fail(ErrorKind::range, msg);
    }
  }
  const double max_out = m.cfg.identification.max_output_for(limit);

  auto job = std::make_unique<Impl::Axis::IdentJob>();
  ident::ExcitationConfig ec;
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
    job->exc = ident::make_excitation(ec, m.cfg.period_s());  // O(N log N), no lock held
  } catch (const ident::IdentError& e) {
    return CommandResult::fail(ErrorKind::range, std::string("excitation refused: ") + e.what());
  }
  // The record is written beside its path and renamed at the end (the previous file kept until then):
  // the temporary file is created now, so an unwritable directory is refused before any torque.
  try {
    job->tmp_record_path = ident::reserve_record_file(cmd.record_path);
  } catch (const ident::IdentError& e) {
    return CommandResult::fail(ErrorKind::failed, e.what());
  }
  auto plan = std::make_unique<IdentPlan>();
  plan->mode = cmd.locked ? IdentMode::locked : IdentMode::free;
  plan->table = job->exc.table;
  plan->settle_samples = static_cast<std::size_t>(ec.settle_periods) * job->exc.table.size();
  plan->total_samples = job->exc.total_samples();
  plan->bias_nm = cmd.bias_nm;
  plan->limit_nm = limit;
  plan->max_output_nm = max_out;
  plan->max_saturation_share = m.cfg.identification.max_saturation_share;
  plan->ramp_cycles = static_cast<std::uint32_t>(static_cast<std::uint64_t>(m.cfg.identification.ramp_ms) * 1000 /
                                                 m.cfg.cycle.period_us);
  plan->max_missed = m.cfg.identification.max_missed_tpdos;
  plan->max_speed_rad_s = m.cfg.identification.locked_max_speed_rad_s;
  plan->max_travel_rad = m.cfg.identification.locked_max_travel_rad;
  plan->allocate_record_non_rt();  // every sample of the run, before the hand-over

  std::lock_guard<std::mutex> lk(m.ident_mu);
  auto refuse = [&](CommandResult r) {
    ident::discard_record_file(job->tmp_record_path);
    return r;
  };
  if (auto r = not_running()) return refuse(*r);
  plan->id = ++m.ident_ids;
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
                                                 m.cfg.identification.locked_max_speed_rad_s,
                                                 m.cfg.identification.locked_max_travel_rad)
                                   : std::string());
  a.ident_job = std::move(job);
  return CommandResult::success(msg);
}

}  // namespace hdtorque::daemon

namespace hdtorque::daemon {

// tare: every targeted axis must be at rest — operation enabled with fresh TPDOs, the request
// enable or run, not under identification (nor its zero-torque hold), |omega_m| at most
// identification.locked_max_speed_rad_s. The loop then holds torque 0, skips
// BusCycle::kTareSettleCycles samples and averages `cycles` of them (a missed sample, travel beyond
// identification.locked_max_travel_rad or another request ends it as disturbed: nothing changes).
// The mean sensor torque (before any tare) is the new tare: stored atomically, then applied.
ctl::CommandResult Service::tare_non_rt(const ctl::TareCommand& cmd) {
  using ctl::CommandResult;
  using ctl::ErrorKind;
  Impl& m = *impl_;
  std::vector<std::size_t> targets;
  auto pick = for_axes(m.axes.size(), cmd.axis, [&](std::size_t i) {
    targets.push_back(i);
    return CommandResult::success();
  });
  if (!pick.ok()) return pick;
  if (m.daemon_state.load() == 3) return CommandResult::fail(ErrorKind::state, "the service is stopping");
  {
    std::lock_guard<std::mutex> lk(m.ident_mu);
    for (std::size_t i : targets) {
      const std::string name = "axis " + std::to_string(i) + " (" + m.axes[i]->cfg->name + ")";
      const auto& j = m.axes[i]->ident_job;
      if ((j && !j->written) || m.axes[i]->law->ident_hold_from_any())
        return CommandResult::fail(ErrorKind::state, name + " is under identification (or holds zero torque after "
                                                            "one: fault reset): no tare now");
      AxisShared& sh = m.cycle->axis(i);
      const AxisRequest req = sh.request.load();
      const bool enabled = cia402::decode_statusword(sh.statusword.load()) == cia402::State::OperationEnabled;
      if (!enabled || (req != AxisRequest::enable && req != AxisRequest::run) || sh.stale.load() || !sh.tpdo_seen.load())
        return CommandResult::fail(ErrorKind::state, name + " is not operation enabled with fresh samples (CiA 402 " +
                                                         cia402::state_name(cia402::decode_statusword(sh.statusword.load())) +
                                                         "): a tare needs an enabled axis at rest");
      double omega = 0.0;
      {
        std::lock_guard<std::mutex> ls(m.snap_mu);
        AxisSnapshot snap;
        if (sh.snapshot.take(snap)) m.axes[i]->snap = snap;
        omega = m.axes[i]->snap.out.omega_m_rad_s;
      }
      if (std::abs(omega) > m.cfg.identification.locked_max_speed_rad_s)
        return CommandResult::fail(ErrorKind::state, name + " is moving (|omega_m| = " + std::to_string(std::abs(omega)) +
                                                         " rad/s > identification.locked_max_speed_rad_s = " +
                                                         std::to_string(m.cfg.identification.locked_max_speed_rad_s) +
                                                         "): a tare needs the axis at rest");
      if (sh.tare_cycles.load() != 0) return CommandResult::fail(ErrorKind::state, name + ": a tare is under way");
    }
  }
  for (std::size_t i : targets) {
    AxisShared& sh = m.cycle->axis(i);
    sh.tare_sum_nm.store(0.0);
    sh.tare_samples.store(0);
    sh.tare_disturbed.store(false);
    sh.tare_cycles.store(static_cast<std::uint32_t>(cmd.cycles), std::memory_order_release);
  }
  spdlog::info("control: tare of {} axis(es), {} samples at zero torque", targets.size(), cmd.cycles);
  // Waits while the loop makes progress: given up when no SYNC went out for a second (in lockstep
  // plus the TPDO timeout, since wall-clock time per cycle is not bounded there).
  const auto stall_limit = std::chrono::milliseconds(
      1000 + (m.cfg.cycle.lockstep ? static_cast<std::int64_t>(m.cfg.cycle.lockstep_tpdo_timeout_ms) : 0));
  auto last_progress = std::chrono::steady_clock::now();
  std::uint64_t last_sync = m.cycle->sync_count();
  for (std::size_t i : targets) {
    AxisShared& sh = m.cycle->axis(i);
    while (sh.tare_cycles.load(std::memory_order_acquire) != 0) {
      const auto now = std::chrono::steady_clock::now();
      if (const std::uint64_t k = m.cycle->sync_count(); k != last_sync) {
        last_sync = k;
        last_progress = now;
      } else if (now - last_progress > stall_limit) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  std::string done;
  std::string failed;
  for (std::size_t i : targets) {
    AxisShared& sh = m.cycle->axis(i);
    const std::string name = "axis " + std::to_string(i) + " (" + m.axes[i]->cfg->name + ")";
    if (sh.tare_cycles.exchange(0, std::memory_order_acq_rel) != 0) {
      failed += (failed.empty() ? "" : "; ") + name + ": the measurement did not finish: the loop sent no SYNC for " +
                std::to_string(stall_limit.count()) + " ms; tare unchanged";
      continue;
    }
    const std::uint32_t n = sh.tare_samples.load();
    if (sh.tare_disturbed.load() || n == 0) {
      failed += (failed.empty() ? "" : "; ") + name +
                ": disturbed (a missed sample, the axis moved more than identification.locked_max_travel_rad, or "
                "its state changed) after " + std::to_string(n) + " samples; tare unchanged";
      continue;
    }
    const double tare = sh.tare_sum_nm.load() / static_cast<double>(n);
    const std::string path = tare_file_path(m.cfg.state_directory, m.cfg.instance, m.axes[i]->cfg->name);
    const std::string err = write_tare_non_rt(path, tare);
    if (!err.empty()) {
      failed += (failed.empty() ? "" : "; ") + name + ": " + err + "; tare unchanged";
      continue;
    }
    sh.tare_nm.store(tare, std::memory_order_release);
    spdlog::info("axis {}: sensor tare {} Nm ({} samples) stored in {}", m.axes[i]->cfg->name, tare, n, path);
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", tare);
    done += (done.empty() ? "" : "; ") + name + " tare " + b + " Nm (" + std::to_string(n) + " samples) in " + path;
  }
  if (!failed.empty())
    return CommandResult::fail(ErrorKind::failed, failed + (done.empty() ? "" : " (done: " + done + ")"));
  return CommandResult::success(done);
}

// The torque exchange: hands out an axis' sealed state file, takes a claim with the client's sealed
// command file, gives a claim back (docs/client-interface.md). Peers have passed the control
// socket's own check; an axis with reference.group also requires membership of that group.
ctl::CommandResult Service::exchange_non_rt(const ctl::ExchangeCommand& cmd, const ctl::PeerCredentials& peer,
                                            ctl::Descriptors& fds) {
  Impl& m = *impl_;
  Impl::Axis* ax = nullptr;
  for (auto& a : m.axes)
    if (a->cfg->name == cmd.axis) ax = a.get();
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
