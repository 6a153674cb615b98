// hdtorqued: real-time torque control of harmonic-drive actuators over CANopen.
//
//   hdtorqued --config FILE [--instance NAME] [--iface IFACE] [--telemetry FILE.csv] [--verbose]
//   hdtorqued --check-config FILE      exit 0 when valid, 2 and "FILE:LINE: key.path: reason" if not
//
// --instance NAME ([A-Za-z0-9_-]{1,31}; default "default", or the configuration's): one service
// instance per CAN bus. It names the exchange segments /dev/shm/hdtorque.NAME.<axis> and the default
// control socket /run/hdtorque/NAME.sock ("default": /run/hdtorque/hdtorqued.sock), placed by the
// runtime directory rule of daemon/ctl/runtime_dir.h (per-user fallback when run by hand); log
// lines and the systemd STATUS of a named instance start with the name. Bad names: exit 2.
//
// SIGTERM/SIGINT: torque ramped to zero, drives disabled, NMT pre-operational, telemetry flushed,
// exit 0. Exit 1: the service could not start (socket, real-time setup required but refused); a
// restart may help (systemd: Restart=on-failure). Exit 2: invalid command line or configuration; a
// restart cannot help (RestartPreventExitStatus=2). Killed by a signal: restarted by systemd too.
//
// Restarts (systemd's Restart=, or by hand) run the same command line again. Nothing a killed
// process leaves behind blocks the next one: the control socket file is replaced when nobody listens
// on it, there is no lock or pid file, and the drive is reset and configured from scratch. A control
// socket that does accept connections means a daemon is running: exit 1 before touching the bus. The
// telemetry file of the previous run is kept (FILE -> FILE.1 -> ... -> FILE.3) instead of being
// overwritten, so that the recording of a run that ended in a crash survives the restart.
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <system_error>

#include "common/version.h"
#include "daemon/ctl/control_server.h"
#include "daemon/ctl/runtime_dir.h"
#include "daemon/config/daemon_config.h"
#include "daemon/hdtorqued/eds_check.h"
#include "daemon/hdtorqued/service.h"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

// Keeps the previous recordings at `path`: FILE.2 -> FILE.3, FILE.1 -> FILE.2, FILE -> FILE.1 (the
// oldest beyond kKeptRecordings is replaced). Non-RT, before the service starts. Returns what was
// done for the log, or an error text; empty when there was nothing to keep.
constexpr int kKeptRecordings = 3;
std::string keep_previous_recording_non_rt(const std::string& path, bool& failed) {
  namespace fs = std::filesystem;
  failed = false;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec) || fs::file_size(path, ec) == 0 || ec) return {};
  auto numbered = [&](int n) { return path + "." + std::to_string(n); };
  for (int n = kKeptRecordings - 1; n >= 1; --n) {
    if (!fs::exists(numbered(n), ec)) continue;
    fs::rename(numbered(n), numbered(n + 1), ec);
    if (ec) {
      failed = true;
      return "cannot rename " + numbered(n) + " to " + numbered(n + 1) + ": " + ec.message();
    }
  }
  fs::rename(path, numbered(1), ec);
  if (ec) {
    failed = true;
    return "cannot rename " + path + " to " + numbered(1) + ": " + ec.message();
  }
  return "previous recording " + path + " kept as " + numbered(1);
}

void usage(std::FILE* to) {
  std::fputs(
      "usage: hdtorqued --config FILE [--instance NAME] [--iface IFACE] [--telemetry FILE.csv] [--verbose]\n"
      "       hdtorqued --check-config FILE\n"
      "       hdtorqued --version | --help\n"
      "\n"
      "Real-time torque control of harmonic-drive actuators: one SCHED_FIFO loop drives the CiA 402\n"
      "drives of one CAN bus in cyclic synchronous torque mode. Steer it at run time with hdtorquectl.\n"
      "\n"
      "Options:\n"
      "  --config FILE        run the service with this configuration (docs/configuration.md)\n"
      "  --check-config FILE  check a configuration and exit: 0 valid, 2 with FILE:LINE: key.path: reason\n"
      "  --instance NAME      service instance, one per CAN bus (default: the configuration's, else\n"
      "                       \"default\"); names the control socket and the exchange segments\n"
      "  --iface IFACE        CAN interface instead of the configuration's bus.interface\n"
      "  --telemetry FILE     record telemetry CSV to FILE from the start (else: hdtorquectl record start)\n"
      "  -v, --verbose        debug log lines\n"
      "  --version            print the version and the git revision of the build, exit 0\n"
      "  -h, --help           this text\n"
      "\n"
      "Exit status: 0 stopped by SIGTERM/SIGINT (torque ramped to zero); 1 could not start (a restart may\n"
      "help); 2 invalid command line or configuration.\n"
      "\n"
      "EXAMPLES\n"
      "  /usr/sbin/hdtorqued --check-config /etc/hdtorque/hdtorqued.yaml\n"
      "  sudo systemctl enable --now hdtorqued            # the installed service (runs as user hdtorque)\n"
      "  build/bin/hd-vdrive --config config/hdtorqued-demo-vdrive.yaml &   # a virtual drive on vcan0\n"
      "  build/bin/hdtorqued --config config/hdtorqued-demo.yaml           # the service against it\n",
      to);
}
struct Options {
  std::string config, check, iface, telemetry, instance;
  bool instance_given = false;
  bool verbose = false;
};

// The command line into `o`; -1 to go on, else the exit code (usage, --version, a bad argument).
int parse_args(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&](std::string& out) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "hdtorqued: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      out = argv[++i];
    };
    if (a == "--config") next(o.config);
    else if (a == "--check-config") next(o.check);
    else if (a == "--iface") next(o.iface);
    else if (a == "--instance") {
      next(o.instance);
      o.instance_given = true;
      if (!hdtorque::ctl::valid_instance_name(o.instance)) {
        std::fprintf(stderr, "hdtorqued: --instance '%s': an instance name is 1..31 characters of "
                     "A-Z a-z 0-9 _ -\n", o.instance.c_str());
        return 2;
      }
    }
    else if (a == "--telemetry") next(o.telemetry);
    else if (a == "--verbose" || a == "-v") o.verbose = true;
    else if (a == "-h" || a == "--help") { usage(stdout); return 0; }
    else if (a == "--version") { std::printf("%s\n", hdtorque::version_line("hdtorqued").c_str()); return 0; }
    else {
      std::fprintf(stderr, "hdtorqued: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  return -1;
}

// --check-config FILE: the exit code.
int check_config(const std::string& check) {
  try {
    const auto c = hdtorque::daemon::load_daemon_config(check);
    // Axes with `eds:`: checked against their drive's EDS/DCF (eds_check.h).
    const auto eds_problems = hdtorque::daemon::check_axes_against_eds_non_rt(c);
    for (const auto& p : eds_problems) std::fprintf(stderr, "%s\n", p.c_str());
    if (!eds_problems.empty()) return 2;
    std::printf("%s: valid (%zu axes on %s, %u us cycle, bus load %.1f %% of %.0f %% allowed)\n",
                check.c_str(), c.axes.size(), c.bus.interface.c_str(), c.cycle.period_us,
                hdtorque::daemon::bus_load_percent(c), c.bus.max_load_percent);
    return 0;
  } catch (const hdtorque::ConfigError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s:0: : %s\n", check.c_str(), e.what());
    return 2;
  }
}

// --config FILE into `cfg` (checked against the EDS files too); -1 to go on, else 2.
int load_config(const std::string& config, hdtorque::daemon::DaemonConfig& cfg) {
  try {
    cfg = hdtorque::daemon::load_daemon_config(config);
  } catch (const hdtorque::ConfigError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  const auto eds_problems = hdtorque::daemon::check_axes_against_eds_non_rt(cfg);
  for (const auto& p : eds_problems) std::fprintf(stderr, "%s\n", p.c_str());
  if (!eds_problems.empty()) return 2;
  return -1;
}

// Under systemd (journald) no timestamps or colours: the journal adds its own. A named instance
// prefixes its lines with the name (several instances log side by side).
void set_up_logging(const hdtorque::daemon::DaemonConfig& cfg, bool verbose) {
  const std::string tag = cfg.instance == hdtorque::ctl::kDefaultInstance ? std::string() : cfg.instance + ": ";
  if (std::getenv("JOURNAL_STREAM") != nullptr) spdlog::set_pattern("<%l> " + tag + "%v");
  else spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%^%l%$] " + tag + "%v");
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
}

// Installed before any thread starts. The RT thread blocks every asynchronous signal from its
// start (rt::RtThread, rt.stack_kib of stack), so these handlers and SIGPIPE's default never run
// on it: a signal to the process is taken by a non-RT thread, and the cycle is never interrupted.
void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

// A second daemon with the same configuration must not become a second master on the bus: a
// control socket that accepts connections means one is running. Checked before anything is
// touched (bus, telemetry file). A socket file nobody accepts on is what a killed daemon leaves
// behind; the control server replaces it. -1 to go on, else the exit code.
int refuse_second_master(const hdtorque::daemon::DaemonConfig& cfg) {
  if (!cfg.control_socket.enabled || !cfg.control_socket.server) return -1;
  try {
    const std::string path = cfg.control_socket.socket_path(cfg.instance);
    if (cfg.instance != hdtorque::ctl::kDefaultInstance &&
        path == hdtorque::ctl::default_socket_path(hdtorque::ctl::kDefaultInstance))
      spdlog::warn("instance '{}' uses the default instance's socket {} (control_socket.path): "
                   "remove that key to get {}", cfg.instance, path,
                   hdtorque::ctl::default_socket_path(cfg.instance));
    // Every place the runtime directory rule could put it (a daemon of this instance started by
    // systemd and one started by hand use different directories).
    for (const std::string& p : hdtorque::ctl::socket_candidates(path, hdtorque::ctl::RuntimeEnv::current())) {
      if (hdtorque::ctl::control_socket_in_use_non_rt(p)) {
        spdlog::critical("another hdtorqued is running: its control socket {} accepts connections; "
                         "not starting a second master of instance '{}' on {}", p, cfg.instance,
                         cfg.bus.interface);
        return 1;
      }
    }
  } catch (const hdtorque::ConfigError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  return -1;
}
}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse_args(argc, argv, o); rc >= 0) return rc;
  if (!o.check.empty()) return check_config(o.check);
  if (o.config.empty()) {
    usage(stderr);
    return 2;
  }

  hdtorque::daemon::DaemonConfig cfg;
  if (const int rc = load_config(o.config, cfg); rc >= 0) return rc;
  if (o.instance_given) cfg.instance = o.instance;

  set_up_logging(cfg, o.verbose);
  if (!o.iface.empty()) cfg.bus.interface = o.iface;
  if (!o.telemetry.empty()) cfg.telemetry.file = o.telemetry;

  install_signal_handlers();

  spdlog::info("hdtorqued {} (git {}): instance '{}', {} axes on {}", hdtorque::kVersion, hdtorque::kGitRevision, cfg.instance, cfg.axes.size(), cfg.bus.interface);
  if (const int rc = refuse_second_master(cfg); rc >= 0) return rc;
  if (!cfg.telemetry.file.empty()) {
    bool failed = false;
    const std::string kept = keep_previous_recording_non_rt(cfg.telemetry.file, failed);
    if (failed) spdlog::warn("telemetry: {} (it will be overwritten)", kept);
    else if (!kept.empty()) spdlog::info("telemetry: {}", kept);
  }
  try {
    hdtorque::daemon::Service svc(std::move(cfg));
    return svc.run(g_stop);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}
