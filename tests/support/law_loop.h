// One axis's TorqueLaw in the real BusCycle (daemon/cycle/cycle.h), driven cycle by cycle on the
// virtual clock of an injected CycleIo (a simulated drive written by the test): no bus, no real time.
// Used by tests/daemon (ident_run_test.cpp, torque_path_test.cpp); header-only, the test links
// hdt_daemon_core.
//
//   LawLoop<Io> owns the config, the drive `io` (built from the trailing constructor arguments), the
//   telemetry ring, the cycle statistics and the BusCycle; axis 0 is requested to run.
//   run_cycles(n, on_sample, after_cycle): n cycles, one per period: the io's clock is advanced to
//   the next deadline, the cycle runs, every telemetry sample goes to on_sample, then after_cycle().
#pragma once

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "daemon/law/torque_law.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "tests/support/cia402_statusword.h"

namespace hdtorque::test {

template <class Io>
struct LawLoop {
  // first_deadline_ns: the deadline of the first cycle (later ones follow at cfg.cycle.period_us).
  template <class... IoArgs>
  LawLoop(daemon::DaemonConfig config, std::unique_ptr<daemon::TorqueLaw> torque_law,
          std::int64_t first_deadline_ns, IoArgs&&... io_args)
      : cfg(std::move(config)), io(std::forward<IoArgs>(io_args)...), next(first_deadline_ns) {
    law = torque_law.get();
    std::vector<std::unique_ptr<daemon::AxisLaw>> laws;
    laws.push_back(std::move(torque_law));
    ring = std::make_unique<daemon::TelemetryRing>();
    stats = std::make_unique<daemon::CycleStats>();
    std::vector<daemon::ReferenceSource*> sources{law->external()};  // as the service binds it
    cycle = std::make_unique<daemon::BusCycle>(daemon::make_bus_cycle_config_non_rt(cfg), std::move(laws), io, *ring, *stats,
                                               std::move(sources));
    cycle->axis(0).request = daemon::AxisRequest::run;
  }

  template <class OnSample, class AfterCycle>
  void run_cycles(int n, OnSample&& on_sample, AfterCycle&& after_cycle) {
    const std::int64_t period_ns = static_cast<std::int64_t>(cfg.cycle.period_us) * 1000;
    for (int i = 0; i < n; ++i) {
      io.sleep_until_ns(next);
      cycle->cycle_from_rt(next, io.now_ns());
      next += period_ns;
      daemon::TelemetrySample s;
      while (ring->try_pop(s)) on_sample(s);
      after_cycle();
    }
  }

  daemon::DaemonConfig cfg;
  Io io;
  daemon::TorqueLaw* law = nullptr;
  std::unique_ptr<daemon::TelemetryRing> ring;
  std::unique_ptr<daemon::CycleStats> stats;
  std::unique_ptr<daemon::BusCycle> cycle;
  std::int64_t next;
};

}  // namespace hdtorque::test
