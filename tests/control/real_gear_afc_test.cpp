// The DOB-AFC on the gear as it is (config/scenarios/real_gear_commissioned.yaml: torque-dependent
// stiffness, hysteresis and lost motion, LuGre motor friction, transmission-error ripple, current
// loop, drifting low-passed sensor; the controller identify proposes for it) at 1 motor rps, the
// speed held by a 1000 kg m² load, gravity 0 / 17.7 / 35.4 Nm, the AFC switched on at revolution
// 5, 25 revolutions: with the gain of 100 /s the adaptation's notch at h ωm (12.6 rad/s for h2) is
// far wider than its frequency and wanders on the motor friction until the guard freezes it
// (afc.h, "Notch quality"); with min_notch_q = 2 it converges. Sensor torque, last quarter of the
// half-revolution windows against IMC alone (ripple_metrics.h).
#include <gtest/gtest.h>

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

Cell run_cell(double gravity_nm, double min_notch_q) {
  Scenario s = load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/real_gear_commissioned.yaml");
  s.plant.inertia_kg_m2 = 1000.0;
  Overrides o;
  o.gravity_nm = gravity_nm;
  o.initial_speed_rps = 1.0;
  o.switch_on_revolution = 5.0;
  s = apply(s, o);
  s.duration_s = 25.0;
  s.controller.afc.min_notch_q = min_notch_q;
  Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  b.controller.afc.switch_on_revolution = 0.0;
  const RunResult afc = run(s), imc = run(b);
  const Summary sum = summarise(afc, imc, {2, 4});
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
