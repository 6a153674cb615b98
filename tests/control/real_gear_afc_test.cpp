// The DOB-AFC on the gear as it is (config/scenarios/real_gear_commissioned.yaml: torque-dependent
// stiffness, hysteresis and lost motion, LuGre motor friction, transmission-error ripple, current
// loop, drifting low-passed sensor; the controller identify proposes for it) at 1 motor rps, the
// speed held by a 1000 kg m² load, gravity 0 / 17.7 / 35.4 Nm, the AFC switched on at revolution
// 5, 25 revolutions: with the gain of 100 /s the adaptation's notch at h ωm (12.6 rad/s for h2) is
// far wider than its frequency and wanders on the motor friction until the guard freezes it
// (afc.h, "Notch quality"); with min_notch_q = 2 it converges. Sensor torque, last quarter of the
// half-revolution windows against IMC alone (ripple_metrics.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::sim;

namespace {

struct Cell {
  double h2_db = 0.0, h4_db = 0.0;
  std::uint32_t guard_events = 0;
};

// The commissioned scenario on the held load (1000 kg m²): gravity reference and load torque,
// speed, the AFC switched on at motor revolution 5.
Scenario held_cell(double gravity_nm, double speed_rps, double duration_s) {
  Scenario s = load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/real_gear_commissioned.yaml");
  s.plant.inertia_kg_m2 = 1000.0;
  Overrides o;
  o.gravity_nm = gravity_nm;
  o.initial_speed_rps = speed_rps;
  o.switch_on_revolution = 5.0;
  s = apply(s, o);
  s.duration_s = duration_s;
  return s;
}

// s with its AFC, and the same scenario with IMC alone, summarised against each other.
struct AgainstImc {
  RunResult afc;
  Summary sum;
};
AgainstImc run_against_imc(const Scenario& s) {
  Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  b.controller.afc.switch_on_revolution = 0.0;
  AgainstImc r{run(s), {}};
  r.sum = summarise(r.afc, run(b), {2, 4});
  return r;
}

Cell run_cell(double gravity_nm, double min_notch_q) {
  Scenario s = held_cell(gravity_nm, 1.0, 25.0);
  s.controller.afc.min_notch_q = min_notch_q;
  // The gain the design step proposed before it knew the cap (the scenario's proposal has its own).
  for (auto& h : s.controller.afc.harmonics) h.gain_dob = 100.0;
  const AgainstImc r = run_against_imc(s);
  const RunResult& afc = r.afc;
  const Summary& sum = r.sum;
  Cell c;
  c.h2_db = sum.harmonics[0].reduction_db;
  c.h4_db = sum.harmonics[1].reduction_db;
  c.guard_events = afc.stats.guard_events;
  std::printf("gravity %4.1f Nm, 1 rps, min_notch_q %.0f: h2 %+.1f dB, h4 %+.1f dB, guard events %u\n", gravity_nm,
              min_notch_q, c.h2_db, c.h4_db, c.guard_events);
  return c;
}

}  // namespace

TEST(RealGearAfc, notch_quality_2_keeps_the_afc_converging_at_1_rps_on_motor_friction_where_gain_100_wanders) {
  for (double g : {0.0, 17.7, 35.4}) {
    const Cell off = run_cell(g, 0.0), on = run_cell(g, 2.0);
    EXPECT_GE(off.guard_events, 1u) << g << " Nm: the premise (the AFC wanders without the cap)";
    EXPECT_EQ(on.guard_events, 0u) << g << " Nm";
    EXPECT_LE(on.h2_db, -30.0) << g << " Nm";
    EXPECT_LE(on.h4_db, -20.0) << g << " Nm";
  }
}

// The acceptance on the gear as it is: the proposal in real_gear_commissioned.yaml (identify
// --resonance-band 1,1.25 on the locked gear: gains 53.1, min_notch_q 3) across gravity 0 / 17.7 /
// 35.4 Nm and 1 - 30 motor rps, speed held, AFC on at revolution 5, at least 25 revolutions per
// run: h2 at least 30 dB and h4 at least 20 dB below IMC alone on the true torque (one fit over the
// last quarter, ripple_metrics.h steady_ripple; the half-revolution windows read the sensor's noise
// as ripple at high speed), and no guard event.
TEST(RealGearAfc, commissioned_design_cancels_h2_by_30_db_and_h4_by_20_db_across_load_and_speed_without_a_guard_event) {
  int cells = 0;
  for (double g : {0.0, 17.7, 35.4})
    for (double v : {1.0, 5.7, 11.4, 20.0, 30.0}) {
      const AgainstImc r = run_against_imc(held_cell(g, v, std::max(6.0, 25.0 / v)));
      const RunResult& afc = r.afc;
      const Summary& sum = r.sum;
      const double h2 = 20.0 * std::log10(sum.steady_true.amplitude_nm[0] / sum.steady_true_baseline.amplitude_nm[0]);
      const double h4 = 20.0 * std::log10(sum.steady_true.amplitude_nm[1] / sum.steady_true_baseline.amplitude_nm[1]);
      std::printf("gravity %4.1f Nm, %4.1f rps: h2 %+.1f dB, h4 %+.1f dB (true torque, steady), rest rms %.2f -> %.2f Nm, "
                  "guard events %u\n",
                  g, v, h2, h4, sum.steady_true_baseline.rest_rms_nm, sum.steady_true.rest_rms_nm, afc.stats.guard_events);
      EXPECT_LE(h2, -30.0) << g << " Nm, " << v << " rps";
      EXPECT_LE(h4, -20.0) << g << " Nm, " << v << " rps";
      EXPECT_EQ(afc.stats.guard_events, 0u) << g << " Nm, " << v << " rps";
      ++cells;
    }
  EXPECT_EQ(cells, 15);
}
