// hdtorque-bench: timing of the real-time control path (Google Benchmark). Prints ns per call;
// targets are documented in docs/results.md, never asserted.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>

#include "daemon/control/angle_estimator.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/design/design_torque_controller.h"

using namespace hdtorque::control;

namespace {

// Inputs that look like a running axis: 11.4 rps, a 2nd- and 4th-harmonic ripple on y.
struct Feed {
  double theta = 0.0;
  double omega = 2.0 * M_PI * 11.4;
  ControllerInput next() {
    theta += omega * 1e-3;
    const double r = -35.4 * std::sin(theta / 50.0);
    return {r + 1.5 * std::cos(2.0 * theta + 0.4) + 0.3 * std::cos(4.0 * theta - 1.1), theta, omega, r};
  }
};

void run_step(benchmark::State& st, AfcMode mode, bool phase_advance) {
  ControllerConfig cfg;
  cfg.afc.mode = mode;
  cfg.afc.phase_advance = phase_advance;
  TorqueController c(design_torque_controller(cfg));
  Feed f;
  for (int k = 0; k < 2000; ++k) c.step(f.next());  // converge first
  for (auto _ : st) {
    ControllerOutput o = c.step(f.next());
    benchmark::DoNotOptimize(o);
  }
}

}  // namespace

// One full step: IMC + DOB + DOB-AFC on harmonics 2 and 4, phase advance and angle prediction on.
static void ControllerStep_ImcDobAfc_2harmonics_phase_advance(benchmark::State& st) {
  run_step(st, AfcMode::dob, true);
}
BENCHMARK(ControllerStep_ImcDobAfc_2harmonics_phase_advance);

static void ControllerStep_ImcDobAfc_2harmonics_no_phase_advance(benchmark::State& st) {
  run_step(st, AfcMode::dob, false);
}
BENCHMARK(ControllerStep_ImcDobAfc_2harmonics_no_phase_advance);

static void ControllerStep_ImcConventionalAfc_2harmonics(benchmark::State& st) {
  run_step(st, AfcMode::conventional, true);
}
BENCHMARK(ControllerStep_ImcConventionalAfc_2harmonics);

static void ControllerStep_ImcOnly(benchmark::State& st) { run_step(st, AfcMode::off, true); }
BENCHMARK(ControllerStep_ImcOnly);

// The whole per-cycle control work of the daemon: encoder -> angle/speed, reference, controller.
static void ControllerStep_WithEstimatorAndReference(benchmark::State& st) {
  ControllerConfig cfg;
  TorqueController c(design_torque_controller(cfg));
  AngleEstimator est(cfg.estimator, cfg.period_s);
  ReferenceConfig rc;
  rc.type = ReferenceType::gravity;
  ReferenceGenerator ref(rc);
  std::int32_t counts = 0;
  double t = 0.0;
  for (auto _ : st) {
    counts += 68;
    t += 1e-3;
    const AngleEstimate a = est.step(counts);
    const double r = ref.step(t, a.theta_m_rad);
    ControllerOutput o = c.step({r + 1.5 * std::cos(2.0 * a.theta_m_rad), a.theta_m_rad, a.omega_m_rad_s, r});
    benchmark::DoNotOptimize(o);
  }
}
BENCHMARK(ControllerStep_WithEstimatorAndReference);

BENCHMARK_MAIN();
