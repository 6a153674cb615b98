#include "daemon/hdtorqued/service.h"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "daemon/ctl/runtime_dir.h"
#include "daemon/hdtorqued/service_impl.h"
#include "daemon/hdtorqued/shutdown.h"
#include "daemon/config/tare_store.h"

namespace hdtorque::daemon {
namespace {

constexpr std::int64_t kMs = 1'000'000;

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

// ---- supervisor steps ---------------------------------------------------------------------------

void Service::Impl::notify(const std::string& s) { sd_notify(0, s.c_str()); }

std::string Service::Impl::status_line() {
  const std::string s = (cfg.instance == ctl::kDefaultInstance ? std::string() : cfg.instance + ": ") +
                        axes.phases_non_rt();
  const CycleStats* stats = &bus.stats();
  const auto w = stats->wakeup.summary_non_rt();
  char b[160];
  std::snprintf(b, sizeof b, " | cycles %llu, wake-up max %.0f us, missed TPDOs %llu",
                static_cast<unsigned long long>(stats->cycles.load()), w.max_us,
                static_cast<unsigned long long>(stats->missed_tpdos.load()));
  return s + b;
}

// ---- start-up phases ----------------------------------------------------------------------------

bool Service::Impl::build_axes() {
  std::vector<std::unique_ptr<AxisLaw>> laws;
  if (!axes.build_non_rt(laws)) return false;
  bus.build_cycle_non_rt(std::move(laws));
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
      bus.cycle().axis(i).tare_nm.store(t.tare_nm);
      spdlog::info("axis {}: sensor tare {} Nm from {}", cfg.axes[i].name, t.tare_nm, path);
    }
  }
  afc.prepare_non_rt(axes.all());
  return true;
}

void Service::Impl::start_telemetry() {
  writer = std::make_unique<TelemetryWriter>(
      bus.ring(), std::any_of(cfg.axes.begin(), cfg.axes.end(), [](const AxisConfig& a) { return a.pdo.torque_actual; }));
  if (!cfg.telemetry.file.empty()) {
    const std::string err = writer->start_recording(cfg.telemetry.file);
    if (!err.empty()) spdlog::error("{}", err);
    else spdlog::info("telemetry: recording to {} (every {} cycle(s))", cfg.telemetry.file,
                      cfg.telemetry.decimation);
  }
  writer->start_thread();
}

void Service::Impl::start_control_socket() {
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
  server = std::make_unique<ctl::ControlServer>(scfg, *control);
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
  if (bus.start_rt_thread_non_rt()) return true;
  writer->stop_thread();
  return false;
}

void Service::Impl::supervise_until(const std::atomic<bool>& stop) {
  std::int64_t last_status = 0, last_stats = rt::monotonic_ns();
  while (!stop.load()) {
    for (std::size_t i = 0; i < axes.size() && !stop.load(); ++i) axes.supervise_axis_non_rt(i);
    can::CanFrame f;
    const std::int64_t until = rt::monotonic_ns() + 10 * kMs;
    while (bus.nrt().receive(f, until)) axes.dispatch_non_rt(f);
    axes.log_law_events_non_rt();  // AFC divergence guard, torque exchange source switches
    axes.poll_heartbeats_non_rt();
    axes.report_late_samples_non_rt();
    ident.poll_non_rt();
    afc.poll_events_non_rt();

    const bool all_running = axes.all_running_non_rt();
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
      bus.log_stats_non_rt();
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
    std::uint64_t cycles() override { return m.bus.stats().cycles.load(); }
    void stop_rt_loop() override { m.bus.stop_rt_loop_non_rt(); }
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
  for (std::size_t i = 0; i < axes.size(); ++i) shared_axes.push_back(&bus.cycle().axis(i));
  (void)shutdown_axes_non_rt(cfg, shared_axes, bus.nrt(), io);  // logged there; the exit code stays 0
  ident.poll_non_rt(true);  // the RT loop has stopped: a run cut short keeps its partial record
  afc.poll_events_non_rt();
  afc.save_at_stop_non_rt();  // the RT loop has stopped: the AFC maps from their tables
  if (server) server->stop_non_rt();
  writer->stop_thread();
  spdlog::info("telemetry: {} rows written{}, ring drops {}", writer->rows(),
               writer->path().empty() ? "" : " to " + writer->path(), bus.ring().drops());
  bus.log_stats_non_rt();
}

// ---- Service ------------------------------------------------------------------------------------

Service::Service(DaemonConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}
// The RT loop first: it reads the owners' state (laws, exchange segments) until it has stopped.
Service::~Service() { impl_->bus.stop_rt_loop_non_rt(); }

int Service::run(const std::atomic<bool>& stop) {
  Impl& m = *impl_;
  if (!m.bus.open_sockets_non_rt()) return 1;
  if (!m.build_axes()) return 1;
  m.start_telemetry();
  m.control = std::make_unique<ControlFacade>(m.cfg, m.t_start, m.daemon_state, m.bus, m.axes, m.afc, m.ident,
                                              *m.writer);
  m.start_control_socket();
  if (!m.start_rt_thread()) return 1;

  const WatchdogFeeder watchdog(m.bus.stats());
  m.supervise_until(stop);
  m.shut_down();  // ramp to zero, disable, pre-operational, flush
  return 0;
}

}  // namespace hdtorque::daemon
