// Closed-loop claims on the nominal simulated actuator (hdt_sim: CAN cycle order, 1-cycle bus
// delay, sensor noise and 10-bit ADC), in the scenarios shipped in config/scenarios/.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::sim;

namespace {

Scenario scenario(const std::string& name, const Overrides& o = {}) {
  return apply(load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/" + name), o);
}

struct Outcome {
  Summary sum;
  RunResult run;
};

Outcome compare(const Scenario& s) {
  Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  RunResult afc = run(s);
  const RunResult base = run(b);
  std::vector<int> orders;
  for (const auto& h : s.controller.afc.harmonics) orders.push_back(h.order);
  Summary sum = summarise(afc, base, orders);
  return {sum, std::move(afc)};
}

Overrides mode(control::AfcMode m) {
  Overrides o;
  o.mode = m;
  return o;
}

void print(const char* what, const Summary& s) {
  for (std::size_t i = 0; i < s.harmonics.size(); ++i)
    std::printf("%s h%d: %.4f -> %.4f Nm, %.1f dB, converged %.1f rev (true torque %.1f dB, %.1f rev)\n", what,
                s.harmonics[i].harmonic, s.harmonics[i].baseline_nm, s.harmonics[i].with_afc_nm, s.harmonics[i].reduction_db,
                s.harmonics[i].convergence_rev, s.harmonics_true[i].reduction_db, s.harmonics_true[i].convergence_rev);
}

void expect_dob_claims(const Scenario& s, const char* label, double max_rev = 3.0) {
  const Outcome d = compare(s);
  print(label, d.sum);
  ASSERT_EQ(d.sum.harmonics.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LE(d.sum.harmonics[i].reduction_db, -20.0) << label << " h" << d.sum.harmonics[i].harmonic;
    // Convergence on the true torque: on the sensor the 4th harmonic's -20 dB line (0.045 Nm)
    // sits at the per-window noise floor of the 10-bit ADC.
    EXPECT_LE(d.sum.harmonics_true[i].convergence_rev, max_rev) << label << " h" << d.sum.harmonics[i].harmonic;
  }
  EXPECT_EQ(d.sum.stats.guard_events, 0u);
}

}  // namespace

TEST(DobAfc, is_20dB_below_imc_at_harmonics_2_and_4_within_3_revolutions_at_1ms_with_can_delay) {
  const Scenario s = scenario("quasi_constant.yaml", mode(control::AfcMode::dob));
  ASSERT_EQ(s.period_s, 1e-3);
  ASSERT_EQ(s.loop_delay_cycles, 1);
  ASSERT_EQ(s.controller.afc.harmonics[0].gain_dob, 100.0);
  expect_dob_claims(s, "dob 1 ms");
}

TEST(DobAfc, is_20dB_below_imc_within_4_revolutions_at_0p1024ms) {
  Overrides o = mode(control::AfcMode::dob);
  o.period_s = 0.1024e-3;
  expect_dob_claims(scenario("quasi_constant.yaml", o), "dob 0.1024 ms", 4.0);
}

namespace {
void expect_conventional_at_least_twice_as_slow(Overrides o) {
  o.mode = control::AfcMode::dob;
  const Outcome d = compare(scenario("quasi_constant.yaml", o));
  o.mode = control::AfcMode::conventional;
  const Outcome c = compare(scenario("quasi_constant.yaml", o));
  print("dob", d.sum);
  print("conventional g=3.5", c.sum);
  const double dob_rev = d.sum.harmonics_true[0].convergence_rev;
  const double conv_rev = c.sum.harmonics_true[0].convergence_rev;
  ASSERT_TRUE(std::isfinite(dob_rev));
  // Never converging is slower still.
  if (std::isfinite(conv_rev)) {
    EXPECT_GE(conv_rev, 2.0 * dob_rev);
  }
}
}  // namespace

TEST(ConventionalAfc, at_gain_3p5_converges_at_least_twice_as_slowly_as_dob_afc_at_1ms) {
  expect_conventional_at_least_twice_as_slow({});
}

TEST(ConventionalAfc, at_gain_3p5_converges_at_least_twice_as_slowly_as_dob_afc_at_0p1024ms) {
  Overrides o;
  o.period_s = 0.1024e-3;
  expect_conventional_at_least_twice_as_slow(o);
}

TEST(VariableSpeed, eq14_with_harmonics_2_and_4_is_stable_and_cancels_with_phase_advance) {
  const Scenario s = scenario("variable_speed.yaml", mode(control::AfcMode::dob));
  ASSERT_TRUE(s.controller.afc.phase_advance);
  const Outcome d = compare(s);
  print("eq14 dob", d.sum);
  EXPECT_TRUE(d.sum.stats.finite);
  EXPECT_EQ(d.sum.stats.guard_events, 0u);
  EXPECT_EQ(d.sum.stats.saturated_steps, 0u);
  for (const auto& h : d.sum.harmonics) EXPECT_LE(h.reduction_db, -20.0) << "h" << h.harmonic;
  // The speed really varied: from 2 rps to more than 10 rps and back.
  double vmax = 0.0;
  for (double w : d.run.trace.omega_m_rad_s) vmax = std::max(vmax, std::abs(w) / (2.0 * M_PI));
  EXPECT_GT(vmax, 10.0);
}

namespace {
// Largest change of the AFC's 2nd-harmonic amplitude caused by adding an aperiodic ±1.2 Nm
// reference step sequence after convergence (same seed, same scenario otherwise).
double step_sensitivity(control::AfcMode m) {
  Overrides o = mode(m);
  o.duration_s = 2.0;
  Scenario plain = scenario("quasi_constant.yaml", o);
  // A heavy load, so that the steps do not change the speed (the ripple grows with speed and a
  // good AFC follows that): what is left is the steps' effect on the adaptation itself.
  plain.plant.inertia_kg_m2 = 1000.0;
  // An ideal sensor: with the 10-bit ADC, two runs that differ at all soon see different rounding,
  // and Q_do P^-1 amplifies it (x25 above 150 Hz) into a jitter of the estimates of its own.
  plain.plant.noise_std_nm = 0.0;
  plain.plant.adc_bits = 0;
  Scenario stepped = plain;
  stepped.reference.steps = {{1.0, 1.2}, {1.13, -1.2}, {1.31, 1.2}, {1.38, 0.0}, {1.6, -1.2}, {1.77, 0.0}};
  const RunResult a = run(plain), b = run(stepped);
  double worst = 0.0;
  for (std::size_t k = 0; k < a.trace.t_s.size(); ++k)
    worst = std::max(worst, std::abs(a.trace.afc_amplitude_nm[0][k] - b.trace.afc_amplitude_nm[0][k]));
  return worst;
}
}  // namespace

TEST(AfcReferenceSteps, aperiodic_1p2Nm_steps_move_dob_afc_amplitudes_far_less_than_conventional) {
  const double dob = step_sensitivity(control::AfcMode::dob);
  const double conv = step_sensitivity(control::AfcMode::conventional);
  std::printf("max change of |X_2| due to the steps: dob %.4f Nm, conventional %.4f Nm\n", dob, conv);
  EXPECT_GT(conv, 0.0);
  EXPECT_LT(dob, 0.25 * conv);
}

TEST(Sim, is_deterministic_for_a_seed_and_differs_across_seeds) {
  Overrides o;
  o.duration_s = 0.3;
  const RunResult a = run(scenario("quasi_constant.yaml", o)), b = run(scenario("quasi_constant.yaml", o));
  EXPECT_EQ(a.trace.y_nm, b.trace.y_nm);
  EXPECT_EQ(a.trace.u_nm, b.trace.u_nm);
  o.seed = 7;
  const RunResult c = run(scenario("quasi_constant.yaml", o));
  EXPECT_NE(a.trace.y_nm, c.trace.y_nm);
}

// ---- beyond the paper ---------------------------------------------------------------------------

TEST(DobAfc, with_the_input_disturbance_imc_reaches_minus_20dB_at_h2_within_1_revolution) {
  Overrides o = mode(control::AfcMode::dob);
  o.imc_design = control::ImcDesign::input_disturbance;
  o.wc_rad_s = 300.0;
  const Outcome d = compare(scenario("quasi_constant.yaml", o));
  print("dob + input-disturbance IMC", d.sum);
  EXPECT_LE(d.sum.harmonics[0].convergence_rev, 1.0);
  EXPECT_LE(d.sum.harmonics_true[0].convergence_rev, 1.0);
  EXPECT_LE(d.sum.harmonics[0].reduction_db, -30.0);
  EXPECT_LE(d.sum.harmonics[1].reduction_db, -20.0);
  EXPECT_EQ(d.sum.stats.guard_events, 0u);
}

namespace {
Outcome at_speed(double rps, bool phase_advance) {
  Overrides o = mode(control::AfcMode::dob);
  o.phase_advance = phase_advance;
  o.predict_angle = phase_advance;
  o.guard = false;  // what the loop itself does
  o.duration_s = std::max(1.5, 12.0 / rps);
  Scenario s = scenario("quasi_constant.yaml", o);
  s.plant.initial_speed_rps = rps;
  s.plant.inertia_kg_m2 = 1000.0;  // hold the speed
  return compare(s);
}
}  // namespace

TEST(DobAfc, phase_advance_keeps_it_stable_from_0p5_to_40_rps) {
  for (double rps : {0.5, 5.0, 20.0, 40.0}) {
    const Outcome d = at_speed(rps, true);
    std::printf("%.1f rps: ", rps);
    print("", d.sum);
    EXPECT_TRUE(d.sum.stats.finite);
    EXPECT_LT(d.sum.stats.max_abs_u_nm, 45.0) << rps;  // gravity 35.4 + ripple; no growth
    for (const auto& h : d.sum.harmonics) EXPECT_LE(h.reduction_db, -3.0) << rps << " rps h" << h.harmonic;
    EXPECT_LE(d.sum.harmonics[0].reduction_db, -20.0) << rps;
  }
}

TEST(DobAfc, without_phase_advance_the_4th_harmonic_diverges_at_20_rps) {
  const Outcome d = at_speed(20.0, false);
  print("20 rps, no phase advance", d.sum);
  EXPECT_GT(d.sum.harmonics[1].reduction_db, 6.0);  // worse than no AFC at all
}

// The conventional AFC exactly as eqs. 6–7 write it (no phase advance, no angle prediction), on
// the 2nd harmonic only as in the original experiment, against the DOB-AFC on the same harmonic:
// revolutions until the sensor ripple stays below −6 dB and −20 dB of IMC alone's. Measured at
// 1 ms with the CAN delay: DOB-AFC 0.5 / 1.5 rev, that conventional AFC at g = 3.5 2 / 6 rev.
TEST(ConventionalAfcAsWritten, needs_at_least_twice_the_revolutions_of_dob_afc_to_minus_6_and_minus_20_dB) {
  Overrides o;
  o.harmonics = std::vector<int>{2};
  o.mode = control::AfcMode::dob;
  const Outcome d = compare(scenario("quasi_constant.yaml", o));
  o.mode = control::AfcMode::conventional;
  o.phase_advance = false;
  o.predict_angle = false;
  const Outcome c = compare(scenario("quasi_constant.yaml", o));
  ASSERT_FALSE(c.sum.convergence_6db_rev.empty());
  ASSERT_FALSE(d.sum.convergence_6db_rev.empty());
  std::printf("[measured] h2 revolutions to -6 / -20 dB: dob-afc %.1f / %.1f, conventional as written %.1f / %.1f\n",
              d.sum.convergence_6db_rev[0], d.sum.harmonics[0].convergence_rev, c.sum.convergence_6db_rev[0],
              c.sum.harmonics[0].convergence_rev);
  ASSERT_TRUE(std::isfinite(d.sum.convergence_6db_rev[0]));
  ASSERT_TRUE(std::isfinite(d.sum.harmonics[0].convergence_rev));
  EXPECT_LE(d.sum.harmonics[0].reduction_db, -30.0);
  EXPECT_EQ(d.sum.stats.guard_events, 0u);
  // -6 dB is reached later or never (NaN compares false: check it explicitly).
  const double c6 = c.sum.convergence_6db_rev[0], c20 = c.sum.harmonics[0].convergence_rev;
  if (std::isfinite(c6)) {
    EXPECT_GE(c6, 2.0 * std::max(d.sum.convergence_6db_rev[0], 0.5));
  }
  if (std::isfinite(c20)) {
    EXPECT_GE(c20, 2.0 * d.sum.harmonics[0].convergence_rev);
  }
  // The -6 dB figure is a separate, earlier crossing than the -20 dB one.
  EXPECT_LE(d.sum.convergence_6db_rev[0], d.sum.harmonics[0].convergence_rev);
}
