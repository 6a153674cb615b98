// The AFC through a speed sweep across the plant's first resonance (config/scenarios/speed_sweep.yaml:
// motor 2 -> 30 -> 2 rps in 2 x 3 s, harmonic 2 at 32.56 Hz at 16.3 rps on the way up and down),
// with the controller section the design step proposes for the nominal plant (config/arm).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::sim;

TEST(SpeedSweep, h2_stays_20dB_below_imc_alone_in_every_half_revolution_through_both_resonance_crossings) {
  const Scenario s = load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/speed_sweep.yaml");
  ASSERT_EQ(s.controller.afc.mode, control::AfcMode::dob);
  Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  const RunResult afc = run(s), imc = run(b);
  ASSERT_TRUE(afc.stats.finite);
  // The sweep happened: 2 rps at both ends, 30 rps in the middle, so h2 crossed 32.56 Hz twice.
  double vmax = 0.0;
  for (double w : afc.trace.omega_m_rad_s) vmax = std::max(vmax, std::abs(w) / (2.0 * M_PI));
  EXPECT_GT(vmax, 29.0);
  EXPECT_LT(std::abs(afc.trace.omega_m_rad_s.front()) / (2.0 * M_PI), 3.0);
  EXPECT_LT(std::abs(afc.trace.omega_m_rad_s.back()) / (2.0 * M_PI), 3.0);
  EXPECT_EQ(afc.stats.guard_events_per_harmonic.at(0), 0u);  // h2 is never frozen

  const auto wa = windows(afc.trace, 2), wi = windows(imc.trace, 2);
  const std::size_t n = std::min(wa.size(), wi.size());
  ASSERT_GT(n, 150u);
  double worst_db = -1e9, worst_crossing_db = -1e9;
  std::size_t crossing = 0;
  const double f_res = 204.6 / (2.0 * M_PI);
  for (std::size_t i = 0; i < n; ++i) {
    if (wa[i].rev_start < 1.0) continue;  // the first revolution: the AFC starts from zero
    const double db = 20.0 * std::log10(std::max(wa[i].amplitude_nm, 1e-9) / wi[i].amplitude_nm);
    worst_db = std::max(worst_db, db);
    const double dt = wa[i].t_start_s;
    // harmonic 2's frequency at the window: 2 f_m, f_m from the travelled revolutions per second
    const double f2 = 2.0 * (wa[i].rev_end - wa[i].rev_start) /
                      std::max(1e-9, (i + 1 < wa.size() ? wa[i + 1].t_start_s : dt + 1e-3) - dt);
    if (std::abs(f2 - f_res) <= 0.25 * f_res) {
      ++crossing;
      worst_crossing_db = std::max(worst_crossing_db, db);
    }
  }
  std::printf("speed sweep: h2 worst window %.1f dB of IMC alone, at the crossings (%zu windows) %.1f dB\n", worst_db,
              crossing, worst_crossing_db);
  EXPECT_GT(crossing, 20u);  // both crossings were seen
  EXPECT_LE(worst_db, -20.0);
  EXPECT_LE(worst_crossing_db, -25.0);
}
