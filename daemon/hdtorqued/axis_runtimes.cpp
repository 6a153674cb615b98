#include "daemon/hdtorqued/axis_runtimes.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <optional>
#include <thread>

#include "daemon/hdtorqued/boot_config.h"
#include "daemon/rt/clock.h"
#include "drivers/canopen/boot.h"
#include "drivers/canopen/cob_id.h"

namespace hdtorque::daemon {
namespace {
constexpr std::int64_t kMs = 1'000'000;
}  // namespace

double seconds_since(std::int64_t t0) { return static_cast<double>(rt::monotonic_ns() - t0) * 1e-9; }

AxisRuntimes::AxisRuntimes(const DaemonConfig& config, ServiceBus& bus_owner, AfcMapService& afc_maps,
                           std::int64_t t0)
    : cfg_(config), bus_(bus_owner), afc_(afc_maps), t_start_(t0) {}

AxisRuntimes::~AxisRuntimes() = default;

// The supervisor's side effects for axis i: the start-up sequence and the 0x603F read on the
// non-RT socket, the request in AxisShared, the fault records and the log.
struct AxisRuntimes::AxisActions final : AxisSupervisor::Actions {
  AxisActions(AxisRuntimes& impl, std::size_t axis) : m(impl), i(axis) {}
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
  AxisRuntimes& m;
  std::size_t i;
};

bool AxisRuntimes::build_non_rt(std::vector<std::unique_ptr<AxisLaw>>& laws) {
  std::vector<ReferenceSource*> sources;  // read and published by the cycle, beside the law
  for (std::size_t i = 0; i < cfg_.axes.size(); ++i) {
    const AxisConfig& ax = cfg_.axes[i];
    auto law = make_torque_law_non_rt(ax);
    auto a = std::make_unique<AxisRuntime>();
    a->cfg = &ax;
    a->law = law.get();
    a->hb = std::make_unique<canopen::HeartbeatConsumer>(
        ax.node_id, static_cast<std::int64_t>(cfg_.canopen.heartbeat_timeout_ms) * kMs);
    a->emcy = std::make_unique<canopen::EmcyConsumer>(ax.node_id);
    if (ax.sensor_node) {
      a->sensor_hb = std::make_unique<canopen::HeartbeatConsumer>(
          ax.sensor_node->node_id, static_cast<std::int64_t>(ax.sensor_node->heartbeat_consumer_ms) * kMs);
      a->sensor_emcy = std::make_unique<canopen::EmcyConsumer>(ax.sensor_node->node_id);
    }
    a->actions = std::make_unique<AxisActions>(*this, i);
    a->sup = std::make_unique<AxisSupervisor>(AxisSupervisor::config_for(cfg_, i), *a->actions);
    if (ax.external) {  // the client exchange: created before the RT thread, which reads it every cycle
      exchange::SegmentConfig sc;
      sc.instance = cfg_.instance;
      sc.axis = ax.name;
      sc.period_ns = static_cast<std::uint64_t>(cfg_.cycle.period_us) * 1000u;
      sc.lock_memory = cfg_.rt.lock_memory;
      exchange::SegmentResult sr = exchange::create_segment_non_rt(sc);
      if (!sr.ok) {
        spdlog::critical("axis {}: torque exchange segment not created: {}", ax.name, sr.message);
        return false;
      }
      if (!sr.lock_message.empty()) {
        if (cfg_.rt.require_realtime) {
          spdlog::critical("axis {}: {} (rt.require_realtime is true)", ax.name, sr.lock_message);
          return false;
        }
        spdlog::warn("axis {}: {} (continuing unlocked; set rt.require_realtime to refuse)", ax.name,
                     sr.lock_message);
      }
      a->exchange = std::move(sr.segment);
      law->attach_external_non_rt(a->exchange.get(), ax.external->freshness);
      law->external()->set_claim_policy_non_rt(ax.external->lease_cycles, cfg_.rt.lock_memory);
      spdlog::info("axis {}: external reference through {} (hold {} / fallback {} / resume {} cycles, ramp {} "
                   "cycles, safe {})",
                   ax.name, a->exchange.path(), ax.external->freshness.hold_cycles,
                   ax.external->freshness.fallback_cycles, ax.external->freshness.resume_cycles,
                   ax.external->freshness.ramp_cycles,
                   ax.external->freshness.safe == exchange::SafeReference::zero ? "zero" : "configured");
    }
    sources.push_back(law->external());  // nullptr without an external reference
    axes_.push_back(std::move(a));
    laws.push_back(std::move(law));
  }
  bus_.bind_reference_sources_non_rt(std::move(sources));
  return true;
}

void AxisRuntimes::log_law_events_non_rt() {
  // AFC divergence guard: one log line per trip and per re-arm, published by the RT side.
  for (const auto& a : axes_) {
    GuardEvent ge[8];
    const int ng = a->law->poll_guard_events_non_rt(ge, 8);
    for (int g = 0; g < ng; ++g) {
      if (ge[g].rearmed) spdlog::info("{}", describe_guard_event(a->cfg->name, ge[g]));
      else spdlog::warn("{}", describe_guard_event(a->cfg->name, ge[g]));
    }
  }
  // Torque exchange: one log line per source switch, published by the RT side.
  for (const auto& a : axes_) {
    if (ExternalReference* x = a->law->external()) {
      ExternalEvent ev[8];
      const int ne = x->poll_events_non_rt(ev, 8);
      for (int e = 0; e < ne; ++e) {
        if (ev[e].to == exchange::Source::external) spdlog::info("{}", describe_external_event(a->cfg->name, ev[e]));
        else spdlog::warn("{}", describe_external_event(a->cfg->name, ev[e]));
      }
    }
  }
}

bool AxisRuntimes::all_running_non_rt() const {
  bool all_running = true;
  for (const auto& a : axes_) all_running = all_running && a->sup->state().phase == AxisSupervisor::Phase::running;
  return all_running;
}

std::string AxisRuntimes::phases_non_rt() const {
  std::string s;
  for (const auto& a : axes_) {
    if (!s.empty()) s += "; ";
    s += a->cfg->name + ": " + AxisSupervisor::phase_name(a->sup->state().phase);
  }
  return s;
}

AxisSnapshot AxisRuntimes::snapshot_non_rt(std::size_t i) {
  std::lock_guard<std::mutex> lk(snap_mu_);
  AxisSnapshot s;
  if (bus_.cycle().axis(i).snapshot.take(s)) axes_[i]->snap = s;
  return axes_[i]->snap;
}

AxisRuntimes::Fault AxisRuntimes::fault_of_from_any(std::size_t i) {
  std::lock_guard<std::mutex> lk(faults_mu_);
  return {axes_[i]->fault_code, axes_[i]->fault_text};
}

std::deque<ctl::FaultRecord> AxisRuntimes::fault_records_from_any() {
  std::lock_guard<std::mutex> lk(faults_mu_);
  return faults_;
}

void AxisRuntimes::record_fault(int axis, const std::string& source, std::uint16_t code,
                                const std::string& text) {
  ctl::FaultRecord r;
  r.t_s = seconds_since(t_start_);
  r.axis = axis;
  r.source = source;
  r.code = code;
  r.text = text;
  std::lock_guard<std::mutex> lk(faults_mu_);
  faults_.push_back(r);
  if (faults_.size() > 32) faults_.pop_front();
  faults_total_.fetch_add(1);
}

void AxisRuntimes::sensor_fault(std::size_t i, const std::string& source, std::uint16_t code,
                                const std::string& text) {
  AxisRuntime& a = *axes_[i];
  {
    std::lock_guard<std::mutex> lk(faults_mu_);
    a.fault_code = code;
    a.fault_text = text;
  }
  a.sup->on_sensor_fault_non_rt(rt::monotonic_ns(), source, code, text);
}

void AxisRuntimes::dispatch_non_rt(const can::CanFrame& f) {
  const std::int64_t now = rt::monotonic_ns();
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRuntime& a = *axes_[i];
    if (a.sensor_hb) {
      const unsigned sid = a.cfg->sensor_node->node_id;
      auto who = [sid] { return "sensor node " + std::to_string(sid); };  // only for a frame of the node
      if (f.id == canopen::heartbeat_cob_id(a.cfg->sensor_node->node_id)) {
        const auto ev = a.sensor_hb->on_frame(f, now);
        if (ev == canopen::HeartbeatConsumer::Event::rebooted ||
            (ev == canopen::HeartbeatConsumer::Event::boot_up && a.sup->state().phase != AxisSupervisor::Phase::boot))
          sensor_fault(i, "sensor-reboot", 0, who() + ": unexpected boot-up (its TPDO configuration is lost)");
        continue;
      }
      if (f.id == canopen::emcy_cob_id(a.cfg->sensor_node->node_id)) {
        const auto ev = a.sensor_emcy->on_frame(f, now);
        if (ev == canopen::EmcyConsumer::Event::emcy) {
          const auto& m = a.sensor_emcy->last();
          char b[160];
          std::snprintf(b, sizeof b, "%s: EMCY 0x%04X (%s), error register 0x%02X", who().c_str(), m.code,
                        canopen::emcy_code_text(m.code), m.error_register);
          spdlog::error("axis {}: {}", a.cfg->name, b);
          sensor_fault(i, "sensor-emcy", m.code, b);
        } else if (ev == canopen::EmcyConsumer::Event::error_reset) {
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
      if (ev == canopen::EmcyConsumer::Event::emcy) {
        const auto& m = a.emcy->last();
        spdlog::error("axis {} (node {}): EMCY 0x{:04X} ({}), error register 0x{:02X}", a.cfg->name,
                      a.cfg->node_id, m.code, canopen::emcy_code_text(m.code), m.error_register);
        record_fault(static_cast<int>(i), "emcy", m.code, canopen::emcy_code_text(m.code));
      } else if (ev == canopen::EmcyConsumer::Event::error_reset) {
        spdlog::info("axis {} (node {}): EMCY error reset", a.cfg->name, a.cfg->node_id);
      } else if (ev == canopen::EmcyConsumer::Event::storm) {
        spdlog::error("axis {} (node {}): EMCY storm, further messages suppressed", a.cfg->name,
                      a.cfg->node_id);
      }
    }
  }
}

bool AxisRuntimes::boot_sensor_node(std::size_t i) {
  AxisRuntime& a = *axes_[i];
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
  const canopen::BootConfig bc = make_sensor_boot_config(cfg_, *a.cfg, eds ? &*eds : nullptr);
  a.sensor_hb->disarm();
  spdlog::info("axis {} (sensor node {}): start-up: NMT reset communication, device type 404, TPDO1 COB-ID "
               "0x{:03X} = 0x{:04X}:{:02X} ({} bits) on every SYNC, 0x1017, NMT start",
               a.cfg->name, sn.node_id, sn.tpdo_cob(), sn.index, sn.subindex, sn.bits);
  const canopen::BootResult r = canopen::run_boot_non_rt(
      bus_.nrt(), bc,
      [&](const std::string& line) {
        if (line.find("abort") != std::string::npos) spdlog::warn("sensor node {}: {}", sn.node_id, line);
        else spdlog::debug("sensor node {}: {}", sn.node_id, line);
      },
      [this, node = sn.node_id](const can::CanFrame& f) {
        if (f.id == canopen::heartbeat_cob_id(node) && f.len == 1 && f.data[0] == 0) return;
        dispatch_non_rt(f);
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

bool AxisRuntimes::boot_axis(std::size_t i) {
  AxisRuntime& a = *axes_[i];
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
  const AxisBootConfig boot = make_boot_config(cfg_, *a.cfg, eds ? &*eds : nullptr);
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
      bus_.nrt(), bc,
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
        dispatch_non_rt(f);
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
        canopen::sdo_upload_non_rt(bus_.nrt(), a.cfg->node_id, boot.rated_torque_index, boot.rated_torque_subindex,
                                   bc.sdo, [this](const can::CanFrame& f) { dispatch_non_rt(f); });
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
  bus_.cycle().axis(i).rated_output_nm.store(rated_output_nm, std::memory_order_release);
  spdlog::info("axis {} (node {}): configured; device type 0x{:08X}, rated torque {} Nm (motor), gear {} x {}, "
               "{} Nm at the output per 0x6071 step",
               a.cfg->name, a.cfg->node_id, r.device_type, rated_nm, a.cfg->scaling.gear_ratio,
               a.cfg->scaling.gear_efficiency, rated_output_nm / 1000.0);
  // The drive's identity and the AFC warm-start map (afc_map_service.h).
  afc_.after_boot_non_rt(i, bus_.nrt(), [this](const can::CanFrame& f) { dispatch_non_rt(f); });
  a.hb->arm(rt::monotonic_ns());
  return true;
}

bool AxisRuntimes::read_error_code(std::size_t i, std::uint16_t& code_out) {
  AxisRuntime& a = *axes_[i];
  canopen::SdoPolicy pol;
  pol.timeout_ns = static_cast<std::int64_t>(cfg_.canopen.sdo_timeout_ms) * kMs;
  pol.retries = 1;
  const auto r = canopen::sdo_upload_non_rt(bus_.nrt(), a.cfg->node_id, 0x603F, 0, pol,
                                            [this](const can::CanFrame& f) { dispatch_non_rt(f); });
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
    std::lock_guard<std::mutex> lk(faults_mu_);
    a.fault_code = code;
    a.fault_text = text;
  }
  record_fault(static_cast<int>(i), "statusword", code, text);
  code_out = code;
  return r.ok();
}

void AxisRuntimes::enter_pre_operational(std::size_t i) {
  AxisRuntime& a = *axes_[i];
  const can::CanFrame f = canopen::encode_nmt(canopen::NmtCommand::enter_pre_operational, a.cfg->node_id);
  bool sent = bus_.nrt().send(f);
  for (int attempt = 0; attempt < 3 && !sent; ++attempt) {  // a full transmit queue: a few ms
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    sent = bus_.nrt().send(f);
  }
  if (sent)
    spdlog::info("axis {} (node {}): NMT enter pre-operational sent", a.cfg->name, a.cfg->node_id);
  else
    spdlog::error("axis {} (node {}): NMT enter pre-operational not sent: {}", a.cfg->name, a.cfg->node_id,
                  bus_.nrt().last_error());
}

void AxisRuntimes::supervise_axis_non_rt(std::size_t i) {
  axes_[i]->sup->step_non_rt(rt::monotonic_ns(), AxisSupervisor::Inputs::from(shared(i)));
}

void AxisRuntimes::poll_heartbeats_non_rt() {
  const std::int64_t now = rt::monotonic_ns();
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const auto ev = axes_[i]->hb->poll(now);
    if (ev != canopen::HeartbeatConsumer::Event::none) axes_[i]->sup->on_heartbeat_event_non_rt(now, ev);
    if (axes_[i]->sensor_hb && axes_[i]->sensor_hb->poll(now) == canopen::HeartbeatConsumer::Event::timed_out)
      sensor_fault(i, "sensor-heartbeat", 0x8130,
                   "sensor node " + std::to_string(axes_[i]->cfg->sensor_node->node_id) + ": heartbeat lost (none for " +
                       std::to_string(axes_[i]->cfg->sensor_node->heartbeat_consumer_ms) + " ms)");
  }
}

// Late samples (sample counter) and bad counters, from the RT loop's counters: at most one log line
// per axis and second, and one fault record per episode (the first late sample after a quiet
// second), so `hdtorquectl status` shows it.
void AxisRuntimes::report_late_samples_non_rt() {
  const std::int64_t now = rt::monotonic_ns();
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRuntime& a = *axes_[i];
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

}  // namespace hdtorque::daemon
