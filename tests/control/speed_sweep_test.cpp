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

// The same sweep for harmonic 4 (the guard's creep rule judges it against the noise of its windows,
// afc_guard.h: at 29 rps a half-revolution window has 17 samples). On the true torque, per
// half revolution against IMC alone, after the first revolution: never frozen, never above IMC
// alone, and, once converged from zero (from the 3rd revolution), at least 20 dB below it up to
// 14 rps, its own crossing at 8.1 rps included. From 14 rps up (h2's crossing at 16.3 rps and
// above) single windows reach -15 dB and the high-speed windows -1 to -18 dB: IMC alone's h4 is
// small there (the plant attenuates it) and the 10-bit sensor's quantisation floor is reached.
TEST(SpeedSweep, h4_is_never_frozen_stays_below_imc_alone_everywhere_and_20dB_below_up_to_14_rps) {
  const Scenario s = load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/speed_sweep.yaml");
  Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  const RunResult afc = run(s), imc = run(b);
  ASSERT_TRUE(afc.stats.finite);
  ASSERT_GE(afc.stats.guard_events_per_harmonic.size(), 2u);
  EXPECT_EQ(afc.stats.guard_events_per_harmonic.at(1), 0u);  // h4 is never frozen (a false creep trip before)
  EXPECT_EQ(afc.stats.guard_events, 0u);
  const auto wa = windows(afc.trace, 4, true), wi = windows(imc.trace, 4, true);
  const std::size_t n = std::min(wa.size(), wi.size());
  ASSERT_GT(n, 150u);
  double worst_db = -1e9, worst_low_db = -1e9, worst_high_db = -1e9;  // all; < 14 rps from rev 3; the rest
  std::size_t low = 0;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (wa[i].rev_start < 1.0) continue;
    const double db = 20.0 * std::log10(std::max(wa[i].amplitude_nm, 1e-9) / wi[i].amplitude_nm);
    const double rps = (wa[i].rev_end - wa[i].rev_start) / std::max(1e-9, wa[i + 1].t_start_s - wa[i].t_start_s);
    worst_db = std::max(worst_db, db);
    if (rps < 14.0 && wa[i].rev_start >= 3.0) {
      ++low;
      worst_low_db = std::max(worst_low_db, db);
    } else {
      worst_high_db = std::max(worst_high_db, db);
    }
  }
  std::printf("speed sweep: h4 worst window %.1f dB of IMC alone; below 14 rps from rev 3 (%zu windows) %.1f dB, "
              "elsewhere %.1f dB\n",
              worst_db, low, worst_low_db, worst_high_db);
  EXPECT_GT(low, 25u);  // both ways
  EXPECT_LT(worst_db, 0.0);
  EXPECT_LE(worst_low_db, -20.0);
}
