#include "daemon/hdtorqued/service.h"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "daemon/ctl/runtime_dir.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/hdtorqued/boot_config.h"
#include "daemon/hdtorqued/tare_store.h"
#include "daemon/hdtorqued/service_impl.h"
#include "daemon/hdtorqued/shutdown.h"
#include "daemon/ident/record.h"
#include "drivers/canopen/boot.h"
#include "drivers/canopen/cob_id.h"

namespace hdtorque::daemon {
namespace {

constexpr std::int64_t kMs = 1'000'000;

using Phase = AxisSupervisor::Phase;

// systemd watchdog (WatchdogSec=): WATCHDOG=1 every 200 ms, only while the RT loop completes
// cycles. A thread of its own: the supervisor blocks for seconds in the SDO start-up sequence
// (bounded by boot_timeout_ms and the SDO timeouts), and a watchdog fed from it killed the service
// during every start-up or re-configuration that took longer than WatchdogSec.
class WatchdogFeeder {
 public:
  explicit WatchdogFeeder(const CycleStats& stats) {
    if (sd_watchdog_enabled(0, nullptr) <= 0) return;
    th_ = std::thread([this, &stats] {
      std::uint64_t seen = stats.cycles.load();
      while (!stop_.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        const std::uint64_t c = stats.cycles.load();
        if (c != seen) sd_notify(0, "WATCHDOG=1");
        seen = c;
      }
    });
  }
  ~WatchdogFeeder() {
    stop_ = true;
    if (th_.joinable()) th_.join();
  }
  WatchdogFeeder(const WatchdogFeeder&) = delete;
  WatchdogFeeder& operator=(const WatchdogFeeder&) = delete;

 private:
  std::atomic<bool> stop_{false};
  std::thread th_;
};

}  // namespace

double seconds_since(std::int64_t t0) { return static_cast<double>(rt::monotonic_ns() - t0) * 1e-9; }

// ---- supervisor steps ---------------------------------------------------------------------------

std::string Service::Impl::ident_stop_text(const IdentRun& run) const {
  const IdentStop why = run.stop_from_any();
  char buf[256];
  if (why == IdentStop::motion_speed) {
    std::snprintf(buf, sizeof buf, "motor speed %.3g rad/s above identification.locked_max_speed_rad_s = %.3g rad/s "
                  "(is the output locked?)", run.stop_value_from_any(), cfg.identification.locked_max_speed_rad_s);
    return buf;
  }
  if (why == IdentStop::motion_travel) {
    std::snprintf(buf, sizeof buf, "motor angle travelled %.3g rad above identification.locked_max_travel_rad = %.3g "
                  "rad (is the output locked?)", run.stop_value_from_any(), cfg.identification.locked_max_travel_rad);
    return buf;
  }
  return to_string(why);
}

void Service::Impl::poll_identification(bool at_shutdown) {
  std::lock_guard<std::mutex> lk(ident_mu);
  for (std::size_t i = 0; i < axes.size(); ++i) {
    Axis& a = *axes[i];
    if (!a.ident_job || a.ident_job->written || !a.ident_job->plan) continue;
    Axis::IdentJob& j = *a.ident_job;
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
    rec.period_s = cfg.period_s();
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
    j.stop_reason = ident_stop_text(run);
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

void Service::Impl::record_fault(int axis, const std::string& source, std::uint16_t code,
                                 const std::string& text) {
  ctl::FaultRecord r;
  r.t_s = seconds_since(t_start);
  r.axis = axis;
  r.source = source;
  r.code = code;
  r.text = text;
  std::lock_guard<std::mutex> lk(faults_mu);
  faults.push_back(r);
  if (faults.size() > 32) faults.pop_front();
  faults_total.fetch_add(1);
}

void Service::Impl::sensor_fault(std::size_t i, const std::string& source, std::uint16_t code,
                                 const std::string& text) {
  Axis& a = *axes[i];
  {
    std::lock_guard<std::mutex> lk(faults_mu);
    a.fault_code = code;
    a.fault_text = text;
  }
  a.sup->on_sensor_fault_non_rt(rt::monotonic_ns(), source, code, text);
}

void Service::Impl::dispatch(const can::CanFrame& f) {
  const std::int64_t now = rt::monotonic_ns();
  for (std::size_t i = 0; i < axes.size(); ++i) {
    Axis& a = *axes[i];
    if (a.sensor_hb) {
      const unsigned sid = a.cfg->sensor_node->node_id;
      auto who = [sid] { return "sensor node " + std::to_string(sid); };  // only for a frame of the node
      if (f.id == canopen::heartbeat_cob_id(a.cfg->sensor_node->node_id)) {
        const auto ev = a.sensor_hb->on_frame(f, now);
        if (ev == canopen::HeartbeatConsumer::Event::Rebooted ||
            (ev == canopen::HeartbeatConsumer::Event::BootUp && a.sup->state().phase != AxisSupervisor::Phase::boot))
          sensor_fault(i, "sensor-reboot", 0, who() + ": unexpected boot-up (its TPDO configuration is lost)");
        continue;
      }
      if (f.id == canopen::emcy_cob_id(a.cfg->sensor_node->node_id)) {
        const auto ev = a.sensor_emcy->on_frame(f, now);
        if (ev == canopen::EmcyConsumer::Event::Emcy) {
          const auto& m = a.sensor_emcy->last();
          char b[160];
          std::snprintf(b, sizeof b, "%s: EMCY 0x%04X (%s), error register 0x%02X", who().c_str(), m.code,
                        canopen::emcy_code_text(m.code), m.error_register);
          spdlog::error("axis {}: {}", a.cfg->name, b);
          sensor_fault(i, "sensor-emcy", m.code, b);
        } else if (ev == canopen::EmcyConsumer::Event::ErrorReset) {
          spdlog::info("axis {}: {}: EMCY error reset", a.cfg->name, who());
        }
        continue;
      }
    }
    if (f.id == canopen::heartbeat_cob_id(a.cfg->node_id)) {
      const auto ev = a.hb->on_frame(f, now);
      a.nmt_state = static_cast<int>(a.hb->state());
      a.sup->on_heartbeat_event_non_rt(now, ev);
    } else if (f.id == canopen::emcy_cob_id(a.cfg->node_id)) {
      const auto ev = a.emcy->on_frame(f, now);
      if (ev == canopen::EmcyConsumer::Event::Emcy) {
        const auto& m = a.emcy->last();
        spdlog::error("axis {} (node {}): EMCY 0x{:04X} ({}), error register 0x{:02X}", a.cfg->name,
                      a.cfg->node_id, m.code, canopen::emcy_code_text(m.code), m.error_register);
        record_fault(static_cast<int>(i), "emcy", m.code, canopen::emcy_code_text(m.code));
      } else if (ev == canopen::EmcyConsumer::Event::ErrorReset) {
        spdlog::info("axis {} (node {}): EMCY error reset", a.cfg->name, a.cfg->node_id);
      } else if (ev == canopen::EmcyConsumer::Event::Storm) {
        spdlog::error("axis {} (node {}): EMCY storm, further messages suppressed", a.cfg->name,
                      a.cfg->node_id);
      }
    }
  }
}

bool Service::Impl::boot_sensor_node(std::size_t i) {
  Axis& a = *axes[i];
  const SensorNodeConfig& sn = *a.cfg->sensor_node;
  std::optional<canopen::EdsFile> eds;
  if (!sn.eds_path.empty()) {
    try {
      eds = canopen::parse_eds_file(sn.eds_path);
    } catch (const canopen::EdsError& e) {
      spdlog::error("axis {}: sensor node {}: cannot use the EDS: {}", a.cfg->name, sn.node_id, e.what());
      record_fault(static_cast<int>(i), "boot", 0, std::string("sensor node: cannot use the EDS: ") + e.what());
      return false;
    }
  }
  const canopen::BootConfig bc = make_sensor_boot_config(cfg, *a.cfg, eds ? &*eds : nullptr);
  a.sensor_hb->disarm();
  spdlog::info("axis {} (sensor node {}): start-up: NMT reset communication, device type 404, TPDO1 COB-ID "
               "0x{:03X} = 0x{:04X}:{:02X} ({} bits) on every SYNC, 0x1017, NMT start",
               a.cfg->name, sn.node_id, sn.tpdo_cob(), sn.index, sn.subindex, sn.bits);
  const canopen::BootResult r = canopen::run_boot_non_rt(
      *nrt, bc,
      [&](const std::string& line) {
        if (line.find("abort") != std::string::npos) spdlog::warn("sensor node {}: {}", sn.node_id, line);
        else spdlog::debug("sensor node {}: {}", sn.node_id, line);
      },
      [this, node = sn.node_id](const can::CanFrame& f) {
        if (f.id == canopen::heartbeat_cob_id(node) && f.len == 1 && f.data[0] == 0) return;
        dispatch(f);
      });
  if (!r.ok) {
    const std::string m = "sensor node: " + r.message(sn.node_id);
    spdlog::error("axis {}: {}", a.cfg->name, m);
    record_fault(static_cast<int>(i), "boot", 0, m);
    return false;
  }
  spdlog::info("axis {} (sensor node {}): configured; device type 0x{:08X}", a.cfg->name, sn.node_id, r.device_type);
  a.sensor_hb->arm(rt::monotonic_ns());
  return true;
}

bool Service::Impl::boot_axis(std::size_t i) {
  Axis& a = *axes[i];
  // The sensor node first: the drive is enabled only with its sensor configured.
  if (a.sensor_hb && !boot_sensor_node(i)) return false;
  // With `eds:` the boot leaves out the optional objects the drive's EDS lacks.
  std::optional<canopen::EdsFile> eds;
  if (!a.cfg->eds_path.empty()) {
    try {
      eds = canopen::parse_eds_file(a.cfg->eds_path);
    } catch (const canopen::EdsError& e) {
      spdlog::error("axis {}: cannot use the EDS: {}", a.cfg->name, e.what());
      record_fault(static_cast<int>(i), "boot", 0, std::string("cannot use the EDS: ") + e.what());
      return false;
    }
  }
  const AxisBootConfig boot = make_boot_config(cfg, *a.cfg, eds ? &*eds : nullptr);
  const canopen::BootConfig& bc = boot.sequence;
  // The sequence consumes our own boot-up; the consumer is armed again once it is done, so any
  // later boot-up is a reboot.
  a.hb->disarm();
  spdlog::info("axis {} (node {}): start-up: NMT reset communication, identity, step down, PDO mapping{}, "
               "{}0x1006, 0x1017, {}mode 10, NMT start", a.cfg->name, a.cfg->node_id,
               a.cfg->uses_tpdo2() ? (a.cfg->sample_counter_mapped() ? " (TPDO2: sample counter)" : " (TPDO2)") : "",
               bc.sync_counter_overflow >= 2 ? "0x1019 = " + std::to_string(bc.sync_counter_overflow) + ", " : "",
               bc.master_node_id != 0 ? "0x6007 = " + std::to_string(bc.abort_connection_option) +
                                            ", 0x1016:01 (master " + std::to_string(bc.master_node_id) + ", " +
                                            std::to_string(bc.heartbeat_consumer_ms) + " ms), "
                                      : std::string());
  const canopen::BootResult r = canopen::run_boot_non_rt(
      *nrt, bc,
      [&](const std::string& line) {
        // An optional object the drive lacks, left out: one info line. SDO aborts and timeouts
        // (retried or not) are worth a warning; the rest is detail.
        if (line.find("not written") != std::string::npos)
          spdlog::info("node {}: {}", a.cfg->node_id, line);
        else if (line.find("abort") != std::string::npos)
          spdlog::warn("node {}: {}", a.cfg->node_id, line);
        else
          spdlog::debug("node {}: {}", a.cfg->node_id, line);
      },
      [this, node = a.cfg->node_id](const can::CanFrame& f) {
        // Our own boot-up is consumed by the sequence; everything else is dispatched.
        if (f.id == canopen::heartbeat_cob_id(node) && f.len == 1 && f.data[0] == 0) return;
        dispatch(f);
      });
  if (!r.ok) {
    spdlog::error("axis {}: {}", a.cfg->name, r.message(a.cfg->node_id));
    record_fault(static_cast<int>(i), "boot", 0, r.message(a.cfg->node_id));
    return false;
  }
  // The target torque is in per mille of the drive's rated torque (motor side; torque_scaling).
  double rated_nm = a.cfg->scaling.rated_torque_nm;
  if (boot.upload_rated) {
    const auto rated =
        canopen::sdo_upload_non_rt(*nrt, a.cfg->node_id, boot.rated_torque_index, boot.rated_torque_subindex,
                                   bc.sdo, [this](const can::CanFrame& f) { dispatch(f); });
    if (!rated.ok()) {
      spdlog::error("axis {}: reading {} 0x{:04X}:{:02X}: {}", a.cfg->name, boot.rated_what, boot.rated_torque_index,
                    boot.rated_torque_subindex, rated.message());
      record_fault(static_cast<int>(i), "boot", 0, rated.message());
      return false;
    }
    std::string why;
    rated_nm = rated_torque_from_upload(boot, *a.cfg, rated.value(), why);
    if (!why.empty()) {
      spdlog::error("axis {} (node {}): {}: refusing to send torque commands", a.cfg->name, a.cfg->node_id, why);
      record_fault(static_cast<int>(i), "boot", 0, why);
      return false;
    }
  }
  const double rated_output_nm = a.cfg->scaling.rated_output_nm(rated_nm);
  cycle->axis(i).rated_output_nm.store(rated_output_nm, std::memory_order_release);
  spdlog::info("axis {} (node {}): configured; device type 0x{:08X}, rated torque {} Nm (motor), gear {} x {}, "
               "{} Nm at the output per 0x6071 step",
               a.cfg->name, a.cfg->node_id, r.device_type, rated_nm, a.cfg->scaling.gear_ratio,
               a.cfg->scaling.gear_efficiency, rated_output_nm / 1000.0);
  afc_map_after_boot(i);  // the drive's identity and the AFC warm-start map (afc_map_service.cpp)
  a.hb->arm(rt::monotonic_ns());
  return true;
}

bool Service::Impl::read_error_code(std::size_t i, std::uint16_t& code_out) {
  Axis& a = *axes[i];
  canopen::SdoPolicy pol;
  pol.timeout_ns = static_cast<std::int64_t>(cfg.canopen.sdo_timeout_ms) * kMs;
  pol.retries = 1;
  const auto r = canopen::sdo_upload_non_rt(*nrt, a.cfg->node_id, 0x603F, 0, pol,
                                            [this](const can::CanFrame& f) { dispatch(f); });
  std::uint16_t code = 0;
  std::string text;
  if (r.ok()) {
    code = static_cast<std::uint16_t>(r.value());
    text = canopen::emcy_code_text(code);
    spdlog::error("axis {} (node {}): drive fault, 0x603F = 0x{:04X} ({})", a.cfg->name,
                  a.cfg->node_id, code, text);
  } else {
    text = "error code unreadable: " + r.message();
    spdlog::error("axis {} (node {}): drive fault; {}", a.cfg->name, a.cfg->node_id, text);
  }
  {
    std::lock_guard<std::mutex> lk(faults_mu);
    a.fault_code = code;
    a.fault_text = text;
  }
  record_fault(static_cast<int>(i), "statusword", code, text);
  code_out = code;
  return r.ok();
}

void Service::Impl::enter_pre_operational(std::size_t i) {
  Axis& a = *axes[i];
  const can::CanFrame f = canopen::encode_nmt(canopen::NmtCommand::EnterPreOperational, a.cfg->node_id);
  bool sent = nrt->send(f);
  for (int attempt = 0; attempt < 3 && !sent; ++attempt) {  // a full transmit queue: a few ms
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    sent = nrt->send(f);
  }
  if (sent)
    spdlog::info("axis {} (node {}): NMT enter pre-operational sent", a.cfg->name, a.cfg->node_id);
  else
    spdlog::error("axis {} (node {}): NMT enter pre-operational not sent: {}", a.cfg->name, a.cfg->node_id,
                  nrt->last_error());
}

void Service::Impl::supervise_axis(std::size_t i) {
  axes[i]->sup->step_non_rt(rt::monotonic_ns(), AxisSupervisor::Inputs::from(shared(i)));
}

// The supervisor's side effects for axis i: the start-up sequence and the 0x603F read on the
// non-RT socket, the request in AxisShared, the fault records and the log.
struct Service::Impl::AxisActions final : AxisSupervisor::Actions {
  AxisActions(Impl& impl, std::size_t axis) : m(impl), i(axis) {}
  AxisSupervisor::BootResult boot_non_rt() override {
    const bool ok = m.boot_axis(i);
    return {ok, rt::monotonic_ns()};
  }
  AxisSupervisor::ErrorCodeResult read_error_code_non_rt() override {
    AxisSupervisor::ErrorCodeResult r;
    r.ok = m.read_error_code(i, r.code);
    r.done_ns = rt::monotonic_ns();
    return r;
  }
  void enter_pre_operational_non_rt() override { m.enter_pre_operational(i); }
  void set_request(AxisRequest r) override { m.shared(i).request = r; }
  void record_fault(const std::string& source, std::uint16_t code, const std::string& text) override {
    m.record_fault(static_cast<int>(i), source, code, text);
  }
  void log(AxisSupervisor::LogLevel level, const std::string& line) override {
    switch (level) {
      case AxisSupervisor::LogLevel::info: spdlog::info("{}", line); break;
      case AxisSupervisor::LogLevel::warn: spdlog::warn("{}", line); break;
      case AxisSupervisor::LogLevel::error: spdlog::error("{}", line); break;
    }
  }
  Impl& m;
  std::size_t i;
};

void Service::Impl::poll_heartbeats() {
  const std::int64_t now = rt::monotonic_ns();
  for (std::size_t i = 0; i < axes.size(); ++i) {
    const auto ev = axes[i]->hb->poll(now);
    if (ev != canopen::HeartbeatConsumer::Event::None) axes[i]->sup->on_heartbeat_event_non_rt(now, ev);
    if (axes[i]->sensor_hb && axes[i]->sensor_hb->poll(now) == canopen::HeartbeatConsumer::Event::TimedOut)
      sensor_fault(i, "sensor-heartbeat", 0x8130,
                   "sensor node " + std::to_string(axes[i]->cfg->sensor_node->node_id) + ": heartbeat lost (none for " +
                       std::to_string(axes[i]->cfg->sensor_node->heartbeat_consumer_ms) + " ms)");
  }
}

// Late samples (sample counter) and bad counters, from the RT loop's counters: at most one log line
// per axis and second, and one fault record per episode (the first late sample after a quiet
// second), so `hdtorquectl status` shows it.
void Service::Impl::report_late_samples() {
  const std::int64_t now = rt::monotonic_ns();
  for (std::size_t i = 0; i < axes.size(); ++i) {
    Axis& a = *axes[i];
    if (!a.cfg->sample_counter_mapped() || now - a.late_logged_ns < 1000 * kMs) continue;
    AxisShared& sh = shared(i);
    const std::uint64_t late = sh.late_tpdos.load(), bad = sh.bad_sample_counters.load();
    if (late == a.late_seen && bad == a.bad_seen) {
      a.late_episode = false;
      continue;
    }
    const std::uint64_t dl = late - a.late_seen, db = bad - a.bad_seen;
    a.late_seen = late;
    a.bad_seen = bad;
    a.late_logged_ns = now;
    const std::string text = std::to_string(dl) + " late TPDO sample(s) (newest sampled " +
                             std::to_string(sh.last_lateness_cycles.load()) +
                             " SYNC(s) before the current one, max " +
                             std::to_string(sh.max_lateness_cycles.load()) + "), " + std::to_string(db) +
                             " without a valid sample counter: treated as missed";
    spdlog::warn("axis {} (node {}): {}", a.cfg->name, a.cfg->node_id, text);
    if (!a.late_episode) record_fault(static_cast<int>(i), "tpdo-late", 0, text);
    a.late_episode = true;
  }
}

void Service::Impl::notify(const std::string& s) { sd_notify(0, s.c_str()); }

std::string Service::Impl::status_line() {
  std::string s = cfg.instance == ctl::kDefaultInstance ? std::string() : cfg.instance + ": ";
  const std::size_t head = s.size();
  for (const auto& a : axes) {
    if (s.size() > head) s += "; ";
    s += a->cfg->name + ": " + AxisSupervisor::phase_name(a->sup->state().phase);
  }
  const auto w = stats->wakeup.summary_non_rt();
  char b[160];
  std::snprintf(b, sizeof b, " | cycles %llu, wake-up max %.0f us, missed TPDOs %llu",
                static_cast<unsigned long long>(stats->cycles.load()), w.max_us,
                static_cast<unsigned long long>(stats->missed_tpdos.load()));
  return s + b;
}

void Service::Impl::log_stats() {
  const auto w = stats->wakeup.summary_non_rt();
  const auto t = stats->turnaround.summary_non_rt();
  spdlog::info("cycle: {} cycles, overruns {}, skipped periods {}, missed TPDOs {}, tx dropped {}, "
               "ring drops {}, bus errors {}", stats->cycles.load(), stats->overruns.load(),
               stats->skipped_periods.load(), stats->missed_tpdos.load(), stats->tx_dropped.load(),
               ring->drops(), nrt ? nrt->bus_errors.load() : 0);
  spdlog::info("wake-up lateness: {}", w.to_string());
  spdlog::info("SYNC->RPDO turnaround: {}", t.to_string());
}

// ---- start-up phases ----------------------------------------------------------------------------

bool Service::Impl::open_sockets() {
  // RT sees only the TPDOs; non-RT sees SDO answers, heartbeats, EMCY, error frames.
  can::CanSocketOptions rto;
  for (const auto& ax : cfg.axes)  // TPDO1, TPDO2 (counter and/or sensor), the sensor node's TPDO
    for (const std::uint32_t cob : make_cst_pdo_layout(ax).received_cob_ids())
      rto.filters.push_back(can::CanFilter::exact(cob));
  auto r1 = can::CanSocket::open(cfg.bus.interface, rto);
  if (!r1) {
    spdlog::critical("RT socket: {}", r1.error.message);
    return false;
  }
  rt_sock = std::move(r1.socket);
  can::CanSocketOptions nro;
  for (const auto& ax : cfg.axes) {
    nro.filters.push_back(can::CanFilter::exact(canopen::sdo_tx_cob_id(ax.node_id)));
    nro.filters.push_back(can::CanFilter::exact(canopen::heartbeat_cob_id(ax.node_id)));
    nro.filters.push_back(can::CanFilter::exact(canopen::emcy_cob_id(ax.node_id)));
    if (ax.sensor_node) {
      const std::uint8_t sid = ax.sensor_node->node_id;
      nro.filters.push_back(can::CanFilter::exact(canopen::sdo_tx_cob_id(sid)));
      nro.filters.push_back(can::CanFilter::exact(canopen::heartbeat_cob_id(sid)));
      nro.filters.push_back(can::CanFilter::exact(canopen::emcy_cob_id(sid)));
    }
  }
  nro.error_mask = can::CanSocketOptions::kAllErrorClasses;
  auto r2 = can::CanSocket::open(cfg.bus.interface, nro);
  if (!r2) {
    spdlog::critical("non-RT socket: {}", r2.error.message);
    return false;
  }
  nrt_sock = std::move(r2.socket);
  nrt = std::make_unique<NonRtIo>(nrt_sock);
  rt_io = std::make_unique<SocketCycleIo>(rt_sock);
  return true;
}

bool Service::Impl::build_axes() {
  std::vector<std::unique_ptr<AxisLaw>> laws;
  for (std::size_t i = 0; i < cfg.axes.size(); ++i) {
    const AxisConfig& ax = cfg.axes[i];
    auto law = make_torque_law_non_rt(ax);
    auto a = std::make_unique<Axis>();
    a->cfg = &ax;
    a->law = law.get();
    a->hb = std::make_unique<canopen::HeartbeatConsumer>(
        ax.node_id, static_cast<std::int64_t>(cfg.canopen.heartbeat_timeout_ms) * kMs);
    a->emcy = std::make_unique<canopen::EmcyConsumer>(ax.node_id);
    if (ax.sensor_node) {
      a->sensor_hb = std::make_unique<canopen::HeartbeatConsumer>(
          ax.sensor_node->node_id, static_cast<std::int64_t>(ax.sensor_node->heartbeat_consumer_ms) * kMs);
      a->sensor_emcy = std::make_unique<canopen::EmcyConsumer>(ax.sensor_node->node_id);
    }
    a->actions = std::make_unique<AxisActions>(*this, i);
    a->sup = std::make_unique<AxisSupervisor>(AxisSupervisor::config_for(cfg, i), *a->actions);
    if (ax.external) {  // the client exchange: created before the RT thread, which reads it every cycle
      exchange::SegmentConfig sc;
      sc.instance = cfg.instance;
      sc.axis = ax.name;
      sc.period_ns = static_cast<std::uint64_t>(cfg.cycle.period_us) * 1000u;
      sc.lock_memory = cfg.rt.lock_memory;
      exchange::SegmentResult sr = exchange::create_segment_non_rt(sc);
      if (!sr.ok) {
        spdlog::critical("axis {}: torque exchange segment not created: {}", ax.name, sr.message);
        return false;
      }
      if (!sr.lock_message.empty()) {
        if (cfg.rt.require_realtime) {
          spdlog::critical("axis {}: {} (rt.require_realtime is true)", ax.name, sr.lock_message);
          return false;
        }
        spdlog::warn("axis {}: {} (continuing unlocked; set rt.require_realtime to refuse)", ax.name,
                     sr.lock_message);
      }
      a->exchange = std::move(sr.segment);
      law->attach_external_non_rt(a->exchange.get(), ax.external->freshness);
      law->external()->set_claim_policy_non_rt(ax.external->lease_cycles, cfg.rt.lock_memory);
      spdlog::info("axis {}: external reference through {} (hold {} / fallback {} / resume {} cycles, ramp {} "
                   "cycles, safe {})",
                   ax.name, a->exchange.path(), ax.external->freshness.hold_cycles,
                   ax.external->freshness.fallback_cycles, ax.external->freshness.resume_cycles,
                   ax.external->freshness.ramp_cycles,
                   ax.external->freshness.safe == exchange::SafeReference::zero ? "zero" : "configured");
    }
    axes.push_back(std::move(a));
    laws.push_back(std::move(law));
  }
  cycle = std::make_unique<BusCycle>(cfg, std::move(laws), *rt_io, *ring, *stats);
  // The sensor tares stored by `hdtorquectl tare` (tare_store.h); a file that is not valid stops the
  // start: the sensor would read wrong by an unknown offset.
  for (std::size_t i = 0; i < cfg.axes.size(); ++i) {
    const std::string path = tare_file_path(cfg.state_directory, cfg.instance, cfg.axes[i].name);
    const TareFile t = read_tare_non_rt(path);
    if (!t.error.empty()) {
      spdlog::critical("axis {}: sensor tare: {} (fix or remove the file, then tare again)", cfg.axes[i].name, t.error);
      return false;
    }
    if (t.found) {
      cycle->axis(i).tare_nm.store(t.tare_nm);
      spdlog::info("axis {}: sensor tare {} Nm from {}", cfg.axes[i].name, t.tare_nm, path);
    }
  }
  prepare_afc_maps();
  return true;
}

void Service::Impl::start_telemetry() {
  writer = std::make_unique<TelemetryWriter>(
      *ring, std::any_of(cfg.axes.begin(), cfg.axes.end(), [](const AxisConfig& a) { return a.pdo.torque_actual; }));
  if (!cfg.telemetry.file.empty()) {
    const std::string err = writer->start_recording(cfg.telemetry.file);
    if (!err.empty()) spdlog::error("{}", err);
    else spdlog::info("telemetry: recording to {} (every {} cycle(s))", cfg.telemetry.file,
                      cfg.telemetry.decimation);
  }
  writer->start_thread();
}

void Service::Impl::start_control_socket(ctl::ControlHandler& handler) {
  if (!cfg.control_socket.enabled || !cfg.control_socket.server) return;
  ctl::ControlServerConfig scfg = *cfg.control_socket.server;
  // The runtime directory rule (ctl/runtime_dir.h): /run/hdtorque, else a private per-user one.
  const ctl::SocketPlace place = ctl::prepare_socket_place_non_rt(
      cfg.control_socket.socket_path(cfg.instance), ctl::RuntimeEnv::current());
  for (const auto& s : place.skipped) spdlog::info("control socket: not in {}", s);
  if (!place.ok) {
    spdlog::error("control socket of instance '{}': {} (continuing without the control socket)",
                  cfg.instance, place.message);
    return;
  }
  if (!place.message.empty()) spdlog::info("control socket: {}", place.message);
  scfg.socket_path = place.path;
  server = std::make_unique<ctl::ControlServer>(scfg, handler);
  const std::string err = server->start_non_rt();
  if (!err.empty()) {
    spdlog::error("{} (instance '{}'; continuing without the control socket)", err, cfg.instance);
    server.reset();
  } else {
    spdlog::info("control socket {} (instance '{}'{})", server->config().socket_path, cfg.instance,
                 place.where == "xdg" || place.where == "tmp"
                     ? std::string(", per-user fallback: hdtorquectl --instance ") + cfg.instance + " finds it"
                     : std::string());
  }
}

bool Service::Impl::start_rt_thread() {
  rt_thread = rt::RtThread(static_cast<std::size_t>(cfg.rt.stack_kib) * 1024, [this] {
    rt::RtSetupConfig rc;
    rc.priority = cfg.rt.priority;
    rc.cpu = cfg.rt.cpu;
    rc.lock_memory = cfg.rt.lock_memory;
    rc.prefault_stack_bytes = static_cast<std::size_t>(cfg.rt.prefault_stack_kib) * 1024;
    rc.thread_name = "hdt-rt-" + cfg.bus.interface;
    rc.require_realtime = cfg.rt.require_realtime;
    const auto res = rt::apply_rt_setup_non_rt(rc);
    rt_setup_failures = res.failures();
    for (const auto& s : res.steps)
      if (s.ok) spdlog::info("RT setup: {}: {}", s.name, s.message);
    if (!res.all_ok() && cfg.rt.require_realtime) {
      rt_setup_state = -1;
      return;
    }
    rt_setup_state = 1;
    cycle->run_from_rt(rt_stop);
  });
  while (rt_setup_state.load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (rt_setup_state.load() < 0) {
    spdlog::critical("real-time setup failed and rt.require_realtime is true:\n{}", rt_setup_failures);
    rt_thread.join();
    writer->stop_thread();
    return false;
  }
  if (!rt_setup_failures.empty())
    spdlog::warn("real-time setup incomplete, running without it (set rt.require_realtime to refuse):\n{}",
                 rt_setup_failures);
  spdlog::info("cycle: {} us on {} ({} axes, bus load {:.1f} %{})", cfg.cycle.period_us,
               cfg.bus.interface, cfg.axes.size(), bus_load_percent(cfg),
               cfg.cycle.lockstep ? ", lockstep" : "");
  return true;
}

void Service::Impl::supervise_until(const std::atomic<bool>& stop) {
  std::int64_t last_status = 0, last_stats = rt::monotonic_ns();
  while (!stop.load()) {
    for (std::size_t i = 0; i < axes.size() && !stop.load(); ++i) supervise_axis(i);
    can::CanFrame f;
    const std::int64_t until = rt::monotonic_ns() + 10 * kMs;
    while (nrt->receive(f, until)) dispatch(f);
    // AFC divergence guard: one log line per trip and per re-arm, published by the RT side.
    for (const auto& a : axes) {
      GuardEvent ge[8];
      const int ng = a->law->poll_guard_events_non_rt(ge, 8);
      for (int g = 0; g < ng; ++g) {
        if (ge[g].rearmed) spdlog::info("{}", describe_guard_event(a->cfg->name, ge[g]));
        else spdlog::warn("{}", describe_guard_event(a->cfg->name, ge[g]));
      }
    }
    // Torque exchange: one log line per source switch, published by the RT side.
    for (const auto& a : axes) {
      if (ExternalReference* x = a->law->external()) {
        ExternalEvent ev[8];
        const int ne = x->poll_events_non_rt(ev, 8);
        for (int e = 0; e < ne; ++e) {
          if (ev[e].to == exchange::Source::external) spdlog::info("{}", describe_external_event(a->cfg->name, ev[e]));
          else spdlog::warn("{}", describe_external_event(a->cfg->name, ev[e]));
        }
      }
    }
    poll_heartbeats();
    report_late_samples();
    poll_identification();
    poll_afc_map_events();

    bool all_running = true;
    for (const auto& a : axes) all_running = all_running && a->sup->state().phase == Phase::running;
    daemon_state = all_running ? 1 : (ready_sent ? 2 : 0);
    if (all_running && !ready_sent) {
      ready_sent = true;
      spdlog::info("all axes operation enabled and under control");
      notify("READY=1\nSTATUS=" + status_line());
    }
    const std::int64_t now = rt::monotonic_ns();
    if (now - last_status > 1000 * kMs) {
      last_status = now;
      notify("STATUS=" + status_line());
    }
    if (now - last_stats > 10000 * kMs) {
      last_stats = now;
      log_stats();
    }
  }
}

void Service::Impl::shut_down() {
  daemon_state = 3;
  notify("STOPPING=1\nSTATUS=" + (cfg.instance == ctl::kDefaultInstance ? std::string() : cfg.instance + ": ") +
         "stopping: torque ramp to zero");
  // The stop sequence's clock, log and RT-loop stop on this service (shutdown.h).
  struct Io final : ShutdownIo {
    explicit Io(Impl& impl) : m(impl) {}
    std::int64_t now_ns() override { return rt::monotonic_ns(); }
    void sleep_ms(int ms) override { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }
    std::uint64_t cycles() override { return m.stats->cycles.load(); }
    void stop_rt_loop() override {
      m.rt_stop = true;
      m.rt_thread.join();
    }
    void log(Level level, const std::string& line) override {
      switch (level) {
        case Level::info: spdlog::info("{}", line); break;
        case Level::warn: spdlog::warn("{}", line); break;
        case Level::error: spdlog::error("{}", line); break;
      }
    }
    Impl& m;
  } io(*this);
  std::vector<AxisShared*> shared_axes;
  for (std::size_t i = 0; i < axes.size(); ++i) shared_axes.push_back(&cycle->axis(i));
  (void)shutdown_axes_non_rt(cfg, shared_axes, *nrt, io);  // logged there; the exit code stays 0
  poll_identification(true);  // the RT loop has stopped: a run cut short keeps its partial record
  poll_afc_map_events();
  save_afc_maps_at_stop();    // the RT loop has stopped: the AFC maps from their tables
  if (server) server->stop_non_rt();
  writer->stop_thread();
  spdlog::info("telemetry: {} rows written{}, ring drops {}", writer->rows(),
               writer->path().empty() ? "" : " to " + writer->path(), ring->drops());
  log_stats();
}

// ---- Service ------------------------------------------------------------------------------------

Service::Service(DaemonConfig cfg) : impl_(std::make_unique<Impl>()) { impl_->cfg = std::move(cfg); }
Service::~Service() {
  if (impl_->rt_thread.joinable()) {
    impl_->rt_stop = true;
    impl_->rt_thread.join();
  }
}

int Service::run(const std::atomic<bool>& stop) {
  Impl& m = *impl_;
  if (!m.open_sockets()) return 1;
  if (!m.build_axes()) return 1;
  m.start_telemetry();
  m.start_control_socket(*this);
  if (!m.start_rt_thread()) return 1;

  const WatchdogFeeder watchdog(*m.stats);
  m.supervise_until(stop);
  m.shut_down();  // ramp to zero, disable, pre-operational, flush
  return 0;
}

}  // namespace hdtorque::daemon
