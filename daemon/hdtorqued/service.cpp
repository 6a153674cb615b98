#include "daemon/hdtorqued/service.h"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <thread>

#include "daemon/exchange/exchange_segment.h"
#include "daemon/ctl/runtime_dir.h"
#include "daemon/hdtorqued/axis_supervisor.h"
#include "daemon/ident/excitation.h"
#include "daemon/ident/record.h"
#include "daemon/rt/clock.h"
#include "daemon/rt/rt_setup.h"
#include "drivers/can/can_error_frame.h"
#include "drivers/can/can_socket.h"
#include "drivers/canopen/boot.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/frame_io.h"
#include "drivers/canopen/nmt.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {
namespace {

constexpr std::int64_t kMs = 1'000'000;

// The RT loop's I/O on the RT socket.
class SocketCycleIo final : public CycleIo {
 public:
  explicit SocketCycleIo(can::CanSocket& s) : s_(s) {}
  std::int64_t now_ns() noexcept override { return rt::monotonic_ns(); }
  void sleep_until_ns(std::int64_t t) noexcept override { rt::sleep_until_ns_from_rt(t); }
  bool send_from_rt(const can::CanFrame& f) noexcept override { return s_.send_from_rt(f).ok(); }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    return s_.receive_from_rt(f, deadline).ok();
  }

 private:
  can::CanSocket& s_;
};

// Blocking FrameIo on the non-RT socket; error frames are counted and logged, never returned.
class NonRtIo final : public canopen::FrameIo {
 public:
  explicit NonRtIo(can::CanSocket& s) : s_(s) {}
  bool send(const can::CanFrame& f) override {
    const auto r = s_.send_from_rt(f);
    if (!r.ok()) last_error_ = s_.describe_non_rt(r);
    return r.ok();
  }
  bool receive(can::CanFrame& out, std::int64_t deadline_ns) override {
    for (;;) {
      const auto r = s_.receive_from_rt(out, deadline_ns);
      if (!r.ok()) {
        if (r.status != can::ReceiveStatus::kTimeout) {
          last_error_ = s_.describe_non_rt(r);
          if (last_error_ != last_logged_) {
            spdlog::warn("{}", last_error_);
            last_logged_ = last_error_;
          }
          // Avoid a busy loop on a persistent error.
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
          if (now_ns() < deadline_ns) continue;
        }
        return false;
      }
      if (out.error) {
        bus_errors.fetch_add(1);
        can::CanErrorFrame ef;
        if (can::decode_error_frame(out, ef) && bus_errors.load() <= 20)
          spdlog::warn("CAN '{}': error frame: {}", s_.interface_name(), can::describe_error_frame(ef));
        continue;
      }
      return true;
    }
  }
  std::int64_t now_ns() override { return rt::monotonic_ns(); }
  std::string last_error() const override { return last_error_; }
  std::atomic<std::uint64_t> bus_errors{0};

 private:
  can::CanSocket& s_;
  std::string last_error_, last_logged_;
};

using Phase = AxisSupervisor::Phase;

double seconds_since(std::int64_t t0) { return static_cast<double>(rt::monotonic_ns() - t0) * 1e-9; }

}  // namespace

struct Service::Impl {
  struct Axis {
    const AxisConfig* cfg = nullptr;
    TorqueLaw* law = nullptr;
    std::unique_ptr<canopen::HeartbeatConsumer> hb;
    std::unique_ptr<canopen::EmcyConsumer> emcy;
    std::unique_ptr<AxisSupervisor::Actions> actions;
    std::unique_ptr<AxisSupervisor> sup;  // the phase machine (start-up, faults, heartbeat loss)
    std::uint16_t fault_code = 0;      // guarded by Impl::faults_mu (read by the control thread)
    std::string fault_text;            // guarded by Impl::faults_mu
    std::atomic<int> nmt_state{static_cast<int>(canopen::NmtState::BootUp)};
    AxisSnapshot snap;                 // last snapshot (control thread)
    std::uint64_t late_seen = 0, bad_seen = 0;  // report_late_samples() (supervisor thread)
    std::int64_t late_logged_ns = 0;
    bool late_episode = false;
    // Identification run of this axis (guarded by Impl::ident_mu): the plan stays here until the RT
    // side has finished with it and the record is written.
    struct IdentJob {
      std::unique_ptr<IdentPlan> plan;
      ident::Excitation exc;
      std::string record_path;
      bool locked = true;
      int periods = 0;
      bool written = false;          // the run ended and the record was written (or failed to be)
      std::size_t samples = 0;       // recorded, once written
      std::string final_state;       // "done" / "aborted"
      std::string stop_reason;
      std::string error;
    };
    std::unique_ptr<IdentJob> ident_job;
    exchange::ExchangeSegment exchange;  // reference.type external: the client segment (unlinked at shutdown)
  };

  DaemonConfig cfg;
  std::int64_t t_start = rt::monotonic_ns();
  can::CanSocket rt_sock, nrt_sock;
  std::unique_ptr<NonRtIo> nrt;
  std::unique_ptr<SocketCycleIo> rt_io;
  std::unique_ptr<TelemetryRing> ring = std::make_unique<TelemetryRing>();
  std::unique_ptr<CycleStats> stats = std::make_unique<CycleStats>();
  std::unique_ptr<BusCycle> cycle;
  std::unique_ptr<TelemetryWriter> writer;
  std::unique_ptr<ctl::ControlServer> server;
  std::vector<std::unique_ptr<Axis>> axes;
  rt::RtThread rt_thread;  // rt.stack_kib of stack, signals blocked (rt_setup.h)
  std::atomic<bool> rt_stop{false};
  std::atomic<int> rt_setup_state{0};  // 0 pending, 1 ok/degraded, -1 refused
  std::string rt_setup_failures;
  std::atomic<int> daemon_state{0};    // 0 starting, 1 running, 2 fault, 3 stopping
  std::mutex faults_mu;
  std::deque<ctl::FaultRecord> faults;
  std::atomic<std::uint64_t> faults_total{0};
  std::mutex snap_mu;
  bool ready_sent = false;
  std::mutex ident_mu;
  std::uint64_t ident_ids = 0;

  // Control thread: the identification part of `status`.
  ctl::IdentStatus ident_status(std::size_t i) {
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
      if (taken && rs != IdentState::running) d.stop_reason = to_string(run.stop_from_any());
    }
    d.samples = s;
    d.settling = s < settle && d.state == "running";
    if (n_per > 0 && s >= settle)
      d.period = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(j.periods), (s - settle) / n_per + 1));
    if (s >= d.total_samples) d.period = j.periods;
    return d;
  }

  // Supervisor loop: a run whose plan the RT side has released gets its record written.
  void poll_identification() {
    std::lock_guard<std::mutex> lk(ident_mu);
    for (std::size_t i = 0; i < axes.size(); ++i) {
      Axis& a = *axes[i];
      if (!a.ident_job || a.ident_job->written || !a.ident_job->plan) continue;
      Axis::IdentJob& j = *a.ident_job;
      const IdentRun& run = a.law->identification();
      if (run.finished_id_from_any() != j.plan->id) continue;
      const IdentState st = run.state_from_any();
      const std::size_t n = std::min(run.samples_from_any(), j.plan->total_samples);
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
      j.stop_reason = to_string(run.stop_from_any());
      rec.stop_reason = st == IdentState::done ? "" : j.stop_reason;
      try {
        ident::write_record_csv(j.record_path, rec);
      } catch (const std::exception& e) {
        j.error = e.what();
      }
      j.plan.reset();
      j.samples = n;
      j.written = true;
      if (st == IdentState::done && j.error.empty())
        spdlog::info("axis {}: identification done, {} samples, record {}", a.cfg->name, n, j.record_path);
      else
        spdlog::warn("axis {}: identification {} ({}) after {} samples; record {}{}; the axis holds zero "
                     "torque until 'fault reset'", a.cfg->name, j.final_state, j.stop_reason, n, j.record_path,
                     j.error.empty() ? "" : " NOT written: " + j.error);
    }
  }

  void record_fault(int axis, const std::string& source, std::uint16_t code, const std::string& text) {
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

  AxisShared& shared(std::size_t i) { return cycle->axis(i); }

  // Frames that are not part of a running SDO/boot exchange.
  void dispatch(const can::CanFrame& f) {
    const std::int64_t now = rt::monotonic_ns();
    for (std::size_t i = 0; i < axes.size(); ++i) {
      Axis& a = *axes[i];
      if (f.id == 0x700u + a.cfg->node_id) {
        const auto ev = a.hb->on_frame(f, now);
        a.nmt_state = static_cast<int>(a.hb->state());
        a.sup->on_heartbeat_event_non_rt(now, ev);
      } else if (f.id == 0x080u + a.cfg->node_id) {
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

  bool boot_axis(std::size_t i) {
    Axis& a = *axes[i];
    canopen::BootConfig bc = canopen::BootConfig::default_cst(a.cfg->node_id);
    bc.expected_device_type = a.cfg->identity.device_type;
    bc.identity.vendor_id = a.cfg->identity.vendor_id;
    bc.identity.product_code = a.cfg->identity.product_code;
    bc.identity.revision = a.cfg->identity.revision;
    for (auto& p : bc.pdos) {
      if (p.direction == canopen::PdoDirection::Tpdo) {
        p.cob_id = a.cfg->tpdo_cob();
        p.mapping = canopen::PdoMapping{};
        p.mapping.add(0x6041, 0, 16);
        p.mapping.add(a.cfg->pdo.torque_sensor_index, a.cfg->pdo.torque_sensor_subindex, 16);
        p.mapping.add(0x6064, 0, 32);
      } else {
        p.cob_id = a.cfg->rpdo_cob();
      }
    }
    if (a.cfg->sample_counter_mapped()) {
      // TPDO2 = the counter of the SYNC on which TPDO1's values were sampled, every SYNC.
      canopen::PdoConfig t2;
      t2.direction = canopen::PdoDirection::Tpdo;
      t2.number = 2;
      t2.cob_id = a.cfg->sample_counter_cob();
      t2.transmission_type = canopen::kTransmissionSync1;
      t2.mapping.add(a.cfg->pdo.sample_counter_index, a.cfg->pdo.sample_counter_subindex, 8);
      bc.pdos.push_back(t2);
    }
    bc.sync_counter_overflow = cfg.cycle.sync_counter_overflow;
    bc.cycle_period_us = cfg.cycle.period_us;
    bc.heartbeat_producer_ms = static_cast<std::uint16_t>(cfg.canopen.heartbeat_period_ms);
    bc.bootup_timeout_ns = static_cast<std::int64_t>(cfg.canopen.boot_timeout_ms) * kMs;
    bc.sdo.timeout_ns = static_cast<std::int64_t>(cfg.canopen.sdo_timeout_ms) * kMs;
    // The sequence consumes our own boot-up; the consumer is armed again once it is done, so any
    // later boot-up is a reboot.
    a.hb->disarm();
    spdlog::info("axis {} (node {}): start-up: NMT reset communication, identity, PDO mapping{}, "
                 "{}0x1006, 0x1017, mode 10, NMT start", a.cfg->name, a.cfg->node_id,
                 a.cfg->sample_counter_mapped() ? " (TPDO2: sample counter)" : "",
                 bc.sync_counter_overflow >= 2 ? "0x1019 = " + std::to_string(bc.sync_counter_overflow) + ", " : "");
    const canopen::BootResult r = canopen::run_boot_non_rt(
        *nrt, bc,
        [&](const std::string& line) {
          // SDO aborts and timeouts (retried or not) are worth a warning; the rest is detail.
          if (line.find("abort") != std::string::npos)
            spdlog::warn("node {}: {}", a.cfg->node_id, line);
          else
            spdlog::debug("node {}: {}", a.cfg->node_id, line);
        },
        [this, node = a.cfg->node_id](const can::CanFrame& f) {
          // Our own boot-up is consumed by the sequence; everything else is dispatched.
          if (f.id == 0x700u + node && f.len == 1 && f.data[0] == 0) return;
          dispatch(f);
        });
    if (!r.ok) {
      spdlog::error("axis {}: {}", a.cfg->name, r.message(a.cfg->node_id));
      record_fault(static_cast<int>(i), "boot", 0, r.message(a.cfg->node_id));
      return false;
    }
    // The target torque is in per mille of the drive's rated torque: it must be the one configured.
    const auto rated = canopen::sdo_upload_non_rt(*nrt, a.cfg->node_id, 0x6076, 0, bc.sdo,
                                                  [this](const can::CanFrame& f) { dispatch(f); });
    if (!rated.ok()) {
      spdlog::error("axis {}: reading rated torque 0x6076:00: {}", a.cfg->name, rated.message());
      record_fault(static_cast<int>(i), "boot", 0, rated.message());
      return false;
    }
    const double drive_rated_nm = static_cast<double>(rated.value()) * 1e-3;
    if (std::abs(drive_rated_nm - a.cfg->scaling.rated_torque_nm) > 1e-3 * a.cfg->scaling.rated_torque_nm) {
      spdlog::error("axis {} (node {}): drive's rated torque 0x6076 = {} Nm differs from "
                    "limits.rated_torque_nm = {} Nm: refusing to send torque commands",
                    a.cfg->name, a.cfg->node_id, drive_rated_nm, a.cfg->scaling.rated_torque_nm);
      record_fault(static_cast<int>(i), "boot", 0, "rated torque mismatch");
      return false;
    }
    spdlog::info("axis {} (node {}): configured; device type 0x{:08X}, rated torque {} Nm",
                 a.cfg->name, a.cfg->node_id, a.cfg->identity.device_type, drive_rated_nm);
    a.hb->arm(rt::monotonic_ns());
    return true;
  }

  void read_error_code(std::size_t i) {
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
  }

  void supervise_axis(std::size_t i) {
    axes[i]->sup->step_non_rt(rt::monotonic_ns(), AxisSupervisor::Inputs::from(shared(i)));
  }

  // The supervisor's side effects for axis i: the start-up sequence and the 0x603F read on the
  // non-RT socket, the request in AxisShared, the fault records and the log.
  struct AxisActions final : AxisSupervisor::Actions {
    AxisActions(Impl& impl, std::size_t axis) : m(impl), i(axis) {}
    AxisSupervisor::BootResult boot_non_rt() override {
      const bool ok = m.boot_axis(i);
      return {ok, rt::monotonic_ns()};
    }
    std::int64_t read_error_code_non_rt() override {
      m.read_error_code(i);
      return rt::monotonic_ns();
    }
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

  void poll_heartbeats() {
    const std::int64_t now = rt::monotonic_ns();
    for (std::size_t i = 0; i < axes.size(); ++i) {
      const auto ev = axes[i]->hb->poll(now);
      if (ev != canopen::HeartbeatConsumer::Event::None) axes[i]->sup->on_heartbeat_event_non_rt(now, ev);
    }
  }

  // Late samples (sample counter) and bad counters, from the RT loop's counters: at most one log line
  // per axis and second, and one fault record per episode (the first late sample after a quiet
  // second), so `hdtorquectl status` shows it.
  void report_late_samples() {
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

  void notify(const std::string& s) { sd_notify(0, s.c_str()); }

  std::string status_line() {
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

  void log_stats() {
    const auto w = stats->wakeup.summary_non_rt();
    const auto t = stats->turnaround.summary_non_rt();
    spdlog::info("cycle: {} cycles, overruns {}, skipped periods {}, missed TPDOs {}, tx dropped {}, "
                 "ring drops {}, bus errors {}", stats->cycles.load(), stats->overruns.load(),
                 stats->skipped_periods.load(), stats->missed_tpdos.load(), stats->tx_dropped.load(),
                 ring->drops(), nrt ? nrt->bus_errors.load() : 0);
    spdlog::info("wake-up lateness: {}", w.to_string());
    spdlog::info("SYNC->RPDO turnaround: {}", t.to_string());
  }
};

Service::Service(DaemonConfig cfg) : impl_(std::make_unique<Impl>()) { impl_->cfg = std::move(cfg); }
Service::~Service() {
  if (impl_->rt_thread.joinable()) {
    impl_->rt_stop = true;
    impl_->rt_thread.join();
  }
}

int Service::run(const std::atomic<bool>& stop) {
  Impl& m = *impl_;
  const DaemonConfig& cfg = m.cfg;

  // Sockets: RT sees only the TPDOs; non-RT sees SDO answers, heartbeats, EMCY, error frames.
  can::CanSocketOptions rto;
  for (const auto& ax : cfg.axes) {
    rto.filters.push_back(can::CanFilter::exact(ax.tpdo_cob()));
    if (ax.sample_counter_mapped()) rto.filters.push_back(can::CanFilter::exact(ax.sample_counter_cob()));
  }
  auto r1 = can::CanSocket::open(cfg.bus.interface, rto);
  if (!r1) {
    spdlog::critical("RT socket: {}", r1.error.message);
    return 1;
  }
  m.rt_sock = std::move(r1.socket);
  can::CanSocketOptions nro;
  for (const auto& ax : cfg.axes) {
    nro.filters.push_back(can::CanFilter::exact(0x580u + ax.node_id));
    nro.filters.push_back(can::CanFilter::exact(0x700u + ax.node_id));
    nro.filters.push_back(can::CanFilter::exact(0x080u + ax.node_id));
  }
  nro.error_mask = can::CanSocketOptions::kAllErrorClasses;
  auto r2 = can::CanSocket::open(cfg.bus.interface, nro);
  if (!r2) {
    spdlog::critical("non-RT socket: {}", r2.error.message);
    return 1;
  }
  m.nrt_sock = std::move(r2.socket);
  m.nrt = std::make_unique<NonRtIo>(m.nrt_sock);
  m.rt_io = std::make_unique<SocketCycleIo>(m.rt_sock);

  // Laws, cycle, axes.
  std::vector<std::unique_ptr<AxisLaw>> laws;
  for (std::size_t i = 0; i < cfg.axes.size(); ++i) {
    const AxisConfig& ax = cfg.axes[i];
    auto law = make_torque_law_non_rt(ax);
    auto a = std::make_unique<Impl::Axis>();
    a->cfg = &ax;
    a->law = law.get();
    a->hb = std::make_unique<canopen::HeartbeatConsumer>(
        ax.node_id, static_cast<std::int64_t>(cfg.canopen.heartbeat_timeout_ms) * kMs);
    a->emcy = std::make_unique<canopen::EmcyConsumer>(ax.node_id);
    a->actions = std::make_unique<Impl::AxisActions>(m, i);
    a->sup = std::make_unique<AxisSupervisor>(AxisSupervisor::config_for(cfg, i), *a->actions);
    if (ax.external) {  // the client exchange: created before the RT thread, which reads it every cycle
      exchange::SegmentConfig sc;
      sc.instance = cfg.instance;
      sc.axis = ax.name;
      sc.group = ax.external->group;
      sc.mode = ax.external->mode;
      sc.period_ns = static_cast<std::uint64_t>(cfg.cycle.period_us) * 1000u;
      sc.lock_memory = cfg.rt.lock_memory;
      exchange::SegmentResult sr = exchange::create_segment_non_rt(sc);
      if (!sr.ok) {
        spdlog::critical("axis {}: torque exchange segment not created: {}", ax.name, sr.message);
        return 1;
      }
      if (!sr.lock_message.empty()) {
        if (cfg.rt.require_realtime) {
          spdlog::critical("axis {}: {} (rt.require_realtime is true)", ax.name, sr.lock_message);
          return 1;
        }
        spdlog::warn("axis {}: {} (continuing unlocked; set rt.require_realtime to refuse)", ax.name,
                     sr.lock_message);
      }
      a->exchange = std::move(sr.segment);
      law->attach_external_non_rt(a->exchange.get(), ax.external->freshness);
      spdlog::info("axis {}: external reference through {} (hold {} / fallback {} / resume {} cycles, ramp {} "
                   "cycles, safe {})",
                   ax.name, a->exchange.path(), ax.external->freshness.hold_cycles,
                   ax.external->freshness.fallback_cycles, ax.external->freshness.resume_cycles,
                   ax.external->freshness.ramp_cycles,
                   ax.external->freshness.safe == exchange::SafeReference::zero ? "zero" : "configured");
    }
    m.axes.push_back(std::move(a));
    laws.push_back(std::move(law));
  }
  m.cycle = std::make_unique<BusCycle>(cfg, std::move(laws), *m.rt_io, *m.ring, *m.stats);
  m.writer = std::make_unique<TelemetryWriter>(*m.ring);
  if (!cfg.telemetry.file.empty()) {
    const std::string err = m.writer->start_recording(cfg.telemetry.file);
    if (!err.empty()) spdlog::error("{}", err);
    else spdlog::info("telemetry: recording to {} (every {} cycle(s))", cfg.telemetry.file,
                      cfg.telemetry.decimation);
  }
  m.writer->start_thread();

  if (cfg.control_socket.enabled && cfg.control_socket.server) {
    ctl::ControlServerConfig scfg = *cfg.control_socket.server;
    // The runtime directory rule (ctl/runtime_dir.h): /run/hdtorque, else a private per-user one.
    const ctl::SocketPlace place = ctl::prepare_socket_place_non_rt(
        cfg.control_socket.socket_path(cfg.instance), ctl::RuntimeEnv::current());
    for (const auto& s : place.skipped) spdlog::info("control socket: not in {}", s);
    if (!place.ok) {
      spdlog::error("control socket of instance '{}': {} (continuing without the control socket)",
                    cfg.instance, place.message);
    } else {
      if (!place.message.empty()) spdlog::info("control socket: {}", place.message);
      scfg.socket_path = place.path;
      m.server = std::make_unique<ctl::ControlServer>(scfg, *this);
      const std::string err = m.server->start_non_rt();
      if (!err.empty()) {
        spdlog::error("{} (instance '{}'; continuing without the control socket)", err, cfg.instance);
        m.server.reset();
      } else {
        spdlog::info("control socket {} (instance '{}'{})", m.server->config().socket_path, cfg.instance,
                     place.where == "xdg" || place.where == "tmp"
                         ? std::string(", per-user fallback: hdtorquectl --instance ") + cfg.instance + " finds it"
                         : std::string());
      }
    }
  }

  // The RT thread.
  m.rt_thread = rt::RtThread(static_cast<std::size_t>(cfg.rt.stack_kib) * 1024, [&m, &cfg] {
    rt::RtSetupConfig rc;
    rc.priority = cfg.rt.priority;
    rc.cpu = cfg.rt.cpu;
    rc.lock_memory = cfg.rt.lock_memory;
    rc.prefault_stack_bytes = static_cast<std::size_t>(cfg.rt.prefault_stack_kib) * 1024;
    rc.thread_name = "hdt-rt-" + cfg.bus.interface;
    rc.require_realtime = cfg.rt.require_realtime;
    const auto res = rt::apply_rt_setup_non_rt(rc);
    m.rt_setup_failures = res.failures();
    for (const auto& s : res.steps)
      if (s.ok) spdlog::info("RT setup: {}: {}", s.name, s.message);
    if (!res.all_ok() && cfg.rt.require_realtime) {
      m.rt_setup_state = -1;
      return;
    }
    m.rt_setup_state = 1;
    m.cycle->run_from_rt(m.rt_stop);
  });
  while (m.rt_setup_state.load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (m.rt_setup_state.load() < 0) {
    spdlog::critical("real-time setup failed and rt.require_realtime is true:\n{}", m.rt_setup_failures);
    m.rt_thread.join();
    m.writer->stop_thread();
    return 1;
  }
  if (!m.rt_setup_failures.empty())
    spdlog::warn("real-time setup incomplete, running without it (set rt.require_realtime to refuse):\n{}",
                 m.rt_setup_failures);
  spdlog::info("cycle: {} us on {} ({} axes, bus load {:.1f} %{})", cfg.cycle.period_us,
               cfg.bus.interface, cfg.axes.size(), bus_load_percent(cfg),
               cfg.cycle.lockstep ? ", lockstep" : "");

  // systemd watchdog (WatchdogSec=): WATCHDOG=1 every 200 ms, only while the RT loop completes
  // cycles. A thread of its own: the supervisor below blocks for seconds in the SDO start-up sequence
  // (bounded by boot_timeout_ms and the SDO timeouts), and a watchdog fed from it killed the service
  // during every start-up or re-configuration that took longer than WatchdogSec.
  struct WatchdogFeeder {
    std::atomic<bool> stop{false};
    std::thread th;
    ~WatchdogFeeder() {
      stop = true;
      if (th.joinable()) th.join();
    }
  } watchdog;
  if (sd_watchdog_enabled(0, nullptr) > 0) {
    watchdog.th = std::thread([&m, &watchdog] {
      std::uint64_t seen = m.stats->cycles.load();
      while (!watchdog.stop.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        const std::uint64_t c = m.stats->cycles.load();
        if (c != seen) m.notify("WATCHDOG=1");
        seen = c;
      }
    });
  }

  // Supervisor loop.
  std::int64_t last_status = 0, last_stats = rt::monotonic_ns();
  while (!stop.load()) {
    for (std::size_t i = 0; i < m.axes.size() && !stop.load(); ++i) m.supervise_axis(i);
    can::CanFrame f;
    const std::int64_t until = rt::monotonic_ns() + 10 * kMs;
    while (m.nrt->receive(f, until)) m.dispatch(f);
    // AFC divergence guard: one log line per trip and per re-arm, published by the RT side.
    for (const auto& a : m.axes) {
      GuardEvent ge[8];
      const int ng = a->law->poll_guard_events_non_rt(ge, 8);
      for (int g = 0; g < ng; ++g) {
        if (ge[g].rearmed) spdlog::info("{}", describe_guard_event(a->cfg->name, ge[g]));
        else spdlog::warn("{}", describe_guard_event(a->cfg->name, ge[g]));
      }
    }
    // Torque exchange: one log line per source switch, published by the RT side.
    for (const auto& a : m.axes) {
      if (ExternalReference* x = a->law->external()) {
        ExternalEvent ev[8];
        const int ne = x->poll_events_non_rt(ev, 8);
        for (int e = 0; e < ne; ++e) {
          if (ev[e].to == exchange::Source::external) spdlog::info("{}", describe_external_event(a->cfg->name, ev[e]));
          else spdlog::warn("{}", describe_external_event(a->cfg->name, ev[e]));
        }
      }
    }
    m.poll_heartbeats();
    m.report_late_samples();
    m.poll_identification();

    bool all_running = true;
    for (const auto& a : m.axes) all_running = all_running && a->sup->state().phase == Phase::running;
    m.daemon_state = all_running ? 1 : (m.ready_sent ? 2 : 0);
    if (all_running && !m.ready_sent) {
      m.ready_sent = true;
      spdlog::info("all axes operation enabled and under control");
      m.notify("READY=1\nSTATUS=" + m.status_line());
    }
    const std::int64_t now = rt::monotonic_ns();
    if (now - last_status > 1000 * kMs) {
      last_status = now;
      m.notify("STATUS=" + m.status_line());
    }
    if (now - last_stats > 10000 * kMs) {
      last_stats = now;
      m.log_stats();
    }
  }

  // Shutdown: ramp to zero, disable, pre-operational, flush.
  m.daemon_state = 3;
  m.notify("STOPPING=1\nSTATUS=" + (cfg.instance == ctl::kDefaultInstance ? std::string() : cfg.instance + ": ") +
           "stopping: torque ramp to zero");
  spdlog::info("shutdown: ramping torque to zero over {} ms", cfg.shutdown.ramp_ms);
  for (std::size_t i = 0; i < m.axes.size(); ++i)
    if (m.cycle->axis(i).request.load() != AxisRequest::off) m.cycle->axis(i).request = AxisRequest::ramp_down;
  auto wait_all = [&](auto pred, std::int64_t timeout_ns) {
    const std::int64_t t_end = rt::monotonic_ns() + timeout_ns;
    while (rt::monotonic_ns() < t_end) {
      bool ok = true;
      for (std::size_t i = 0; i < m.axes.size(); ++i)
        if (m.cycle->axis(i).request.load() != AxisRequest::off && !pred(i)) ok = false;
      if (ok) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
  };
  const std::int64_t ramp_wait = (static_cast<std::int64_t>(cfg.shutdown.ramp_ms) + 500) * kMs *
                                 (cfg.cycle.lockstep ? 20 : 1);
  if (!wait_all([&](std::size_t i) { return m.cycle->axis(i).ramp_done.load(); }, ramp_wait))
    spdlog::warn("shutdown: torque ramp did not finish in time");
  for (std::size_t i = 0; i < m.axes.size(); ++i)
    if (m.cycle->axis(i).request.load() != AxisRequest::off) m.cycle->axis(i).request = AxisRequest::disable;
  if (!wait_all(
          [&](std::size_t i) {
            const auto s = cia402::decode_statusword(m.cycle->axis(i).statusword.load());
            return s == cia402::State::ReadyToSwitchOn || s == cia402::State::SwitchOnDisabled ||
                   s == cia402::State::Fault;
          },
          (cfg.cycle.lockstep ? 5000 : 500) * kMs))
    spdlog::warn("shutdown: drive(s) did not report 'ready to switch on' in time");
  for (std::size_t i = 0; i < m.axes.size(); ++i) m.cycle->axis(i).request = AxisRequest::off;
  // Let one more cycle pass so that the last RPDO (controlword 0x06, zero torque) is out.
  const std::uint64_t c0 = m.stats->cycles.load();
  for (int k = 0; k < 200 && m.stats->cycles.load() < c0 + 2; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  m.rt_stop = true;
  m.rt_thread.join();
  for (const auto& a : m.axes) {
    if (!a->exchange.valid()) continue;
    std::string msg;
    if (!a->exchange.unlink_non_rt(&msg)) spdlog::warn("axis {}: {}", a->cfg->name, msg);
  }
  // NMT enter pre-operational to every node: a full transmit queue (ENOBUFS) is retried for a few
  // ms; a frame that still cannot be sent is named in the log instead of being claimed as sent.
  std::size_t nmt_unsent = 0;
  for (const auto& a : m.axes) {
    const can::CanFrame f = canopen::encode_nmt(canopen::NmtCommand::EnterPreOperational, a->cfg->node_id);
    bool sent = m.nrt->send(f);
    for (int attempt = 0; attempt < 10 && !sent; ++attempt) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      sent = m.nrt->send(f);
    }
    if (!sent) {
      ++nmt_unsent;
      spdlog::error("shutdown: NMT enter pre-operational to node {} not sent: {}", a->cfg->node_id,
                    m.nrt->last_error());
    }
  }
  if (nmt_unsent == 0)
    spdlog::info("shutdown: drives disabled, NMT pre-operational");
  else
    spdlog::error("shutdown: drives disabled; NMT pre-operational not sent to {} of {} node(s)", nmt_unsent,
                  m.axes.size());
  if (m.server) m.server->stop_non_rt();
  m.writer->stop_thread();
  spdlog::info("telemetry: {} rows written{}, ring drops {}", m.writer->rows(),
               m.writer->path().empty() ? "" : " to " + m.writer->path(), m.ring->drops());
  m.log_stats();
  return 0;
}

// ---- control socket handler ---------------------------------------------------------------------

namespace {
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
  r.version = "0.1.0";
  r.interface = m.cfg.bus.interface;
  r.uptime_s = seconds_since(m.t_start);
  std::lock_guard<std::mutex> lk(m.snap_mu);
  for (std::size_t i = 0; i < m.axes.size(); ++i) {
    auto& a = *m.axes[i];
    AxisSnapshot s;
    if (m.cycle->axis(i).snapshot.take_from_rt(s)) a.snap = s;
    ctl::AxisStatus st;
    st.index = static_cast<int>(i);
    st.node_id = a.cfg->node_id;
    st.name = a.cfg->name;
    st.nmt_state = canopen::nmt_state_name(static_cast<canopen::NmtState>(a.nmt_state.load()));
    st.statusword = m.cycle->axis(i).statusword.load();
    st.cia402_state = cia402::state_name(cia402::decode_statusword(st.statusword));
    st.fault = (st.statusword & cia402::kSwFault) != 0 ||
               a.sup->phase_from_any() == Phase::fault_held;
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
      for (std::size_t k = 0; k < exchange::kRejectCount; ++k)
        st.exchange.rejected.emplace_back(exchange::reject_name(static_cast<exchange::Reject>(k)), xc.rejected[k]);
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

}  // namespace hdtorque::daemon

namespace hdtorque::daemon {

ctl::CommandResult Service::identify_non_rt(const ctl::IdentifyCommand& cmd) {
  using ctl::CommandResult;
  using ctl::ErrorKind;
  Impl& m = *impl_;
  if (cmd.axis && (*cmd.axis < 0 || static_cast<std::size_t>(*cmd.axis) >= m.axes.size()))
    return CommandResult::fail(ErrorKind::range, "axis " + std::to_string(*cmd.axis) + " does not exist (" +
                                                     std::to_string(m.axes.size()) + " configured)");
  std::lock_guard<std::mutex> lk(m.ident_mu);
  auto active = [&](std::size_t i) {
    const auto& j = m.axes[i]->ident_job;
    return j && !j->written;
  };
  if (!cmd.start) {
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
  for (std::size_t k = 0; k < m.axes.size(); ++k)
    if (active(k))
      return CommandResult::fail(ErrorKind::state, "an identification already runs on axis " + std::to_string(k) +
                                                       " (identify abort stops it)");
  const bool enabled = cia402::decode_statusword(sh.statusword.load()) == cia402::State::OperationEnabled;
  if (a.sup->phase_from_any() != Phase::running || !enabled || sh.request.load() != AxisRequest::run ||
      !sh.controlling.load())
    return CommandResult::fail(ErrorKind::state,
                               name + " is not operation enabled and running (phase " +
                                   AxisSupervisor::phase_name(a.sup->phase_from_any()) + ", CiA 402 " +
                                   cia402::state_name(cia402::decode_statusword(sh.statusword.load())) +
                                   "): identification needs a running axis");
  const double limit = a.cfg->scaling.torque_limit_nm;
  if (std::abs(cmd.bias_nm) + cmd.amplitude_nm > limit)
    return CommandResult::fail(ErrorKind::range, "|bias| + amplitude = " + std::to_string(std::abs(cmd.bias_nm) + cmd.amplitude_nm) +
                                                     " Nm exceeds the torque limit " + std::to_string(limit) + " Nm of " + name);
  const double max_out = m.cfg.identification.max_output_for(limit);

  auto job = std::make_unique<Impl::Axis::IdentJob>();
  ident::ExcitationConfig ec;
  ec.kind = ident::ExcitationKind::multisine;
  ec.amplitude_nm = cmd.amplitude_nm;
  ec.bias_nm = cmd.bias_nm;
  ec.f_lo_hz = cmd.f_lo_hz;
  ec.f_hi_hz = cmd.f_hi_hz;
  ec.samples_per_period = cmd.samples;
  ec.periods = cmd.periods;
  ec.settle_periods = 1;
  ec.seed = static_cast<std::uint32_t>(cmd.seed);
  try {
    job->exc = ident::make_excitation(ec, m.cfg.period_s());
  } catch (const ident::IdentError& e) {
    return CommandResult::fail(ErrorKind::range, std::string("excitation refused: ") + e.what());
  }
  if (std::FILE* f = std::fopen(cmd.record_path.c_str(), "w")) {
    std::fclose(f);
  } else {
    return CommandResult::fail(ErrorKind::failed, "record " + cmd.record_path + ": cannot be written: " + std::strerror(errno));
  }
  auto plan = std::make_unique<IdentPlan>();
  plan->id = ++m.ident_ids;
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
  plan->allocate_record_non_rt();  // every sample of the run, before the hand-over
  LawCommand c;
  if (!a.law->prepare_identification_non_rt(plan.get(), c))
    return CommandResult::fail(ErrorKind::state, "a previous identification start of " + name + " is not yet taken; retry");
  if (!sh.commands.try_push(c)) {
    a.law->cancel_identification_non_rt(plan.get());
    return CommandResult::fail(ErrorKind::state, "command queue of " + name + " is full; retry");
  }
  job->plan = std::move(plan);
  job->record_path = cmd.record_path;
  job->locked = cmd.locked;
  job->periods = cmd.periods;
  char msg[256];
  std::snprintf(msg, sizeof msg, "identification started on axis %zu: %s, %.1f s (1 settle + %d periods of %d samples), "
                "%zu lines %.3g..%.3g Hz, record %s", i, cmd.locked ? "locked (open loop)" : "free (IMC)",
                job->exc.duration_s(), cmd.periods, cmd.samples, job->exc.lines.size(), cmd.f_lo_hz, cmd.f_hi_hz,
                cmd.record_path.c_str());
  spdlog::info("control: {}; amplitude {} Nm peak, bias {} Nm, |y| limit {} Nm", msg, cmd.amplitude_nm, cmd.bias_nm, max_out);
  a.ident_job = std::move(job);
  return CommandResult::success(msg);
}

}  // namespace hdtorque::daemon
