// hdtorqued: real-time torque control of harmonic-drive actuators over CANopen.
//
//   hdtorqued --config FILE [--iface IFACE] [--telemetry FILE.csv] [--verbose]
//   hdtorqued --check-config FILE      exit 0 when valid, 2 and "FILE:LINE: key.path: reason" if not
//
// SIGTERM/SIGINT: torque ramped to zero, drives disabled, NMT pre-operational, telemetry flushed,
// exit 0. Exit 1: the service could not start (socket, real-time setup required but refused).
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "daemon/hdtorqued/daemon_config.h"
#include "daemon/hdtorqued/service.h"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

void usage(std::FILE* to) {
  std::fputs(
      "usage: hdtorqued --config FILE [--iface IFACE] [--telemetry FILE.csv] [--verbose]\n"
      "       hdtorqued --check-config FILE\n", to);
}
}  // namespace

int main(int argc, char** argv) {
  std::string config, check, iface, telemetry;
  bool verbose = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&](std::string& out) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "hdtorqued: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      out = argv[++i];
    };
    if (a == "--config") next(config);
    else if (a == "--check-config") next(check);
    else if (a == "--iface") next(iface);
    else if (a == "--telemetry") next(telemetry);
    else if (a == "--verbose" || a == "-v") verbose = true;
    else if (a == "-h" || a == "--help") { usage(stdout); return 0; }
    else {
      std::fprintf(stderr, "hdtorqued: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }

  if (!check.empty()) {
    try {
      const auto c = hdtorque::daemon::load_daemon_config(check);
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
  if (config.empty()) {
    usage(stderr);
    return 2;
  }

  // Under systemd (journald) no timestamps or colours: the journal adds its own.
  if (std::getenv("JOURNAL_STREAM") != nullptr) spdlog::set_pattern("<%l> %v");
  else spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%^%l%$] %v");
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);

  hdtorque::daemon::DaemonConfig cfg;
  try {
    cfg = hdtorque::daemon::load_daemon_config(config);
  } catch (const hdtorque::ConfigError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  if (!iface.empty()) cfg.bus.interface = iface;
  if (!telemetry.empty()) cfg.telemetry.file = telemetry;

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  spdlog::info("hdtorqued 0.1.0: {} axes on {}", cfg.axes.size(), cfg.bus.interface);
  try {
    hdtorque::daemon::Service svc(std::move(cfg));
    return svc.run(g_stop);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}
