// TorqueController against the simulated actuator (hdt_plant) on short runs: IMC step response,
// DOB estimate, saturation, bad input, guard; and the YAML loader's errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>
#include <sstream>

#include "common/config_node.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/design/control_yaml.h"
#include "daemon/design/design_torque_controller.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::control;

namespace {

plant::PlantConfig ideal_locked_plant() {
  plant::PlantConfig p;
  p.locked = true;
  p.initial_speed_rps = 0.0;
  p.ripple_scale = 0.0;
  p.harmonics.clear();
  p.noise_std_nm = 0.0;
  p.adc_bits = 0;
  return p;
}

// Runs the loop in the CAN order with bus delay L; `disturbance(t)` is added to the applied input.
template <typename Ref, typename Dist>
std::vector<ControllerOutput> run_loop(TorqueController& c, plant::Plant& p, int steps, int L, Ref ref, Dist dist,
                                       std::vector<double>* y_true = nullptr) {
  std::deque<double> q(static_cast<std::size_t>(L), 0.0);
  std::vector<ControllerOutput> out;
  const double T = c.config().period_s;
  for (int k = 0; k < steps; ++k) {
    const double t = k * T;
    const auto s = p.sample();
    if (y_true) y_true->push_back(s.torque_nm);
    out.push_back(c.step({s.sensor_torque_nm, s.theta_m_rad, s.omega_m_rad_s, ref(t)}));
    q.push_back(out.back().u_nm);
    const double u = q.front();
    q.pop_front();
    p.advance(u + dist(t), T);
  }
  return out;
}

std::vector<std::pair<double, double>> qim_step_reference() {
  std::ifstream in(std::string(HDT_TEST_DATA_DIR) + "/qim-step-response.csv");
  std::vector<std::pair<double, double>> r;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 't') continue;
    const auto comma = line.find(',');
    r.emplace_back(std::stod(line.substr(0, comma)), std::stod(line.substr(comma + 1)));
  }
  return r;
}

double step_error(double model_delay) {
  ControllerConfig cfg;
  cfg.afc.mode = AfcMode::off;
  cfg.model_delay_cycles = model_delay;
  TorqueController c(design_torque_controller(cfg));
  plant::Plant p(ideal_locked_plant(), 1);
  std::vector<double> y;
  run_loop(c, p, 150, 1, [](double t) { return t >= 0.01 - 1e-12 ? 1.0 : 0.0; }, [](double) { return 0.0; }, &y);
  // The step is applied at k = 10; y follows Q_im delayed by the bus's one cycle.
  double worst = 0.0;
  for (const auto& [t, ref] : qim_step_reference()) {
    const std::size_t k = static_cast<std::size_t>(std::llround((t + 0.011) / 1e-3));
    worst = std::max(worst, std::abs(y[k] - ref));
  }
  return worst;
}

}  // namespace

TEST(Imc, nominal_step_response_equals_qim_delayed_by_the_bus_cycle) {
  const auto ref = qim_step_reference();
  ASSERT_GE(ref.size(), 8u);
  const double e15 = step_error(1.5);
  EXPECT_LT(e15, 0.005);  // measured 0.0014 (0.14 % of the step)
  std::printf("max |y - Q_im step| with model delay 1.5: %.4f, 1: %.4f, 2: %.4f\n", e15, step_error(1.0), step_error(2.0));
}

TEST(Imc, model_delay_of_one_and_a_half_cycles_matches_zoh_plus_bus_best) {
  const double e1 = step_error(1.0), e15 = step_error(1.5), e2 = step_error(2.0);
  EXPECT_LT(e15 * 5.0, e1);
  EXPECT_LT(e15 * 5.0, e2);
}

TEST(Dob, tracks_an_injected_input_disturbance) {
  ControllerConfig cfg;
  cfg.afc.mode = AfcMode::off;
  TorqueController c(design_torque_controller(cfg));
  plant::Plant p(ideal_locked_plant(), 1);
  // Constant 2 Nm plus a 5 Hz sine of 1 Nm at the plant input; reference steps to show that r
  // does not enter ξ.
  auto d = [](double t) { return 2.0 + std::sin(2.0 * M_PI * 5.0 * t); };
  auto r = [](double t) { return t > 0.3 ? 3.0 : 0.0; };
  const auto out = run_loop(c, p, 600, 1, r, d);
  // The disturbance enters without the bus delay, the model path with it: ξ ≈ Q_do z^-1/2 d.
  SosFilter qdo(c.dob_filter());
  double worst = 0.0;
  for (int k = 0; k < 600; ++k) {
    const double expected = qdo.step(d((k - 0.5) * 1e-3));
    if (k >= 100) worst = std::max(worst, std::abs(out[static_cast<std::size_t>(k)].xi_nm - expected));
  }
  EXPECT_LT(worst, 0.02);  // 0.7 % of the disturbance's 3 Nm peak
  std::printf("max |xi - Q_do d| = %.4f Nm\n", worst);
}

TEST(Dob, first_step_after_a_reset_takes_the_measured_torque_as_disturbance_without_a_transient) {
  // A drive enabled while the output already carries 3 Nm (a load, or ripple on a turning motor):
  // nothing was applied before, so all of it is disturbance; ξ starts there instead of ringing
  // with the step response of Q_do P^-1 from rest.
  ControllerConfig cfg;
  cfg.afc.mode = AfcMode::off;
  TorqueController c(design_torque_controller(cfg));
  const double dc = 4.83e10 / 4.84e10;  // the nominal plant's DC gain: ξ = y / P(0)
  for (int round = 0; round < 2; ++round) {  // after construction and after reset()
    // Until the controller's own command reaches the model (1.5 cycles), ξ = y / P(0).
    double worst = 0.0;
    for (int k = 0; k < 2; ++k) {
      ControllerInput in;
      in.y_nm = 3.0;
      const ControllerOutput o = c.step(in);
      worst = std::max(worst, std::abs(o.xi_nm - 3.0 / dc));
    }
    std::printf("round %d: max |xi - y / P(0)| over the first 2 steps %.2e Nm\n", round, worst);
    EXPECT_LT(worst, 0.01) << "round " << round;  // from rest its first step alone is many times y
    c.reset();
  }
}

TEST(Controller, saturates_to_the_torque_limit_and_feeds_the_model_the_applied_part) {
  ControllerConfig cfg;
  cfg.afc.mode = AfcMode::off;
  cfg.torque_limit_nm = 5.0;
  TorqueController c(design_torque_controller(cfg));
  plant::PlantConfig pc = ideal_locked_plant();
  plant::Plant p(pc, 1);
  std::vector<double> y;
  const auto out = run_loop(c, p, 700, 1, [](double t) { return t < 0.2 ? 20.0 : 2.0; }, [](double) { return 0.0; }, &y);
  bool saturated = false;
  for (const auto& o : out) {
    EXPECT_LE(std::abs(o.u_nm), 5.0 + 1e-12);
    saturated = saturated || o.saturated;
  }
  EXPECT_TRUE(saturated);
  EXPECT_GT(c.state().saturated_steps, 0u);
  // No wind-up: the model saw the applied command, so once the reference is back in range y
  // settles at it (the saturated transient rings the lightly damped mode open-loop, tau ~ 72 ms).
  double mean = 0.0;
  for (int k = 150; k < 200; ++k) mean += y[static_cast<std::size_t>(k)] / 50.0;
  EXPECT_NEAR(mean, 5.0 * 4.83e10 / 4.84e10, 0.1);  // held at the limit
  EXPECT_NEAR(y[699], 2.0 * 4.83e10 / 4.84e10, 0.01);
  std::printf("y at 0.25/0.35/0.45/0.7 s: %.3f %.3f %.3f %.3f\n", y[250], y[350], y[450], y[699]);
}

TEST(Controller, rejects_non_finite_input_with_zero_torque) {
  TorqueController c(design_torque_controller(ControllerConfig{}));
  for (int k = 0; k < 10; ++k) c.step({1.0, 0.01 * k, 10.0, 1.0});
  const auto o = c.step({std::nan(""), 0.1, 10.0, 1.0});
  EXPECT_FALSE(o.valid);
  EXPECT_EQ(o.u_nm, 0.0);
  EXPECT_EQ(c.step({1.0, 0.1, std::numeric_limits<double>::infinity(), 1.0}).u_nm, 0.0);
  EXPECT_EQ(c.state().invalid_inputs, 2u);
  EXPECT_TRUE(c.step({1.0, 0.11, 10.0, 1.0}).valid);
}

TEST(AfcGuard, freezes_and_resets_a_diverging_afc_and_counts_it) {
  ControllerConfig cfg;
  cfg.afc.mode = AfcMode::conventional;
  for (auto& h : cfg.afc.harmonics) h.gain_conventional = 300.0;  // far above the stable range
  TorqueController c(design_torque_controller(cfg));
  plant::PlantConfig pc;
  pc.inertia_kg_m2 = 10.0;
  pc.noise_std_nm = 0.0;
  plant::Plant p(pc, 3);
  ReferenceConfig rc;
  rc.type = ReferenceType::gravity;
  ReferenceGenerator ref(rc);
  std::deque<double> q(1, 0.0);
  double max_u = 0.0;
  for (int k = 0; k < 3000; ++k) {
    const auto s = p.sample();
    const auto o = c.step({s.sensor_torque_nm, s.theta_m_rad, s.omega_m_rad_s, ref.step(k * 1e-3, s.theta_m_rad)});
    q.push_back(o.u_nm);
    p.advance(q.front(), 1e-3);
    q.pop_front();
    if (k > 2000) max_u = std::max(max_u, std::abs(o.u_ff_nm));
  }
  EXPECT_GT(c.guard_events(), 0u);
  bool any_frozen = false;
  for (std::size_t i = 0; i < c.harmonic_count(); ++i) {
    if (c.harmonic(i).frozen) {
      any_frozen = true;
      EXPECT_NE(c.harmonic(i).last_reason, GuardReason::none);
      EXPECT_EQ(c.harmonic(i).amplitude_nm(), 0.0);
    }
  }
  EXPECT_TRUE(any_frozen);
  EXPECT_LE(max_u, cfg.afc.max_amplitude_nm * 2.0);
  c.reset_afc();
  for (std::size_t i = 0; i < c.harmonic_count(); ++i) EXPECT_FALSE(c.harmonic(i).frozen);
}

// The creep rule on synthetic input: ε = A_w cos(2θ) with the amplitude A_w set per half-revolution
// window w, the estimate held near zero (tiny gain), so the window residual is A_w. At 50 rad/s
// and 1 ms a guard window (half a revolution) is exactly 64 samples: window w is samples
// 64 w .. 64 w + 63, and it is judged at its last sample.
struct SyntheticRipple {
  explicit SyntheticRipple(const AfcConfig& cfg) : afc(cfg, 1e-3, 1.0, Afc::Tables{}) {}
  void step(double amplitude_nm) {
    const double omega = 50.0;
    const double theta = omega * 1e-3 * static_cast<double>(k++);
    const double eps = amplitude_nm * std::cos(2.0 * theta);
    afc.step(eps, eps, theta, omega);
  }
  void run(long samples, double amplitude_nm) {
    for (long i = 0; i < samples; ++i) step(amplitude_nm);
  }
  Afc afc;
  long k = 0;
};

// Returns the window whose completion froze harmonic 2, or -1.
int creep_trip_window(const AfcConfig& cfg, const std::vector<double>& amplitude_per_window) {
  SyntheticRipple in(cfg);
  for (;;) {
    const auto w = static_cast<std::size_t>(in.k / 64);
    if (w >= amplitude_per_window.size()) return -1;
    in.step(amplitude_per_window[w]);
    const auto& h = in.afc.harmonic(0);
    if (h.frozen) {
      EXPECT_EQ(h.last_reason, GuardReason::residual_creep);
      // 64 samples span 3.2 rad, a little more than the half revolution: the residual of A cos 2θ reads 1.8 % high.
      EXPECT_NEAR(h.trip_limit_nm, 1.5 * std::max(amplitude_per_window[0], 0.5), 0.03);
      EXPECT_GT(h.trip_residual_nm, h.trip_limit_nm);
      return static_cast<int>(w);
    }
  }
}

AfcConfig creep_config() {
  AfcConfig cfg;
  cfg.mode = AfcMode::conventional;
  cfg.harmonics = {{2, 1e-6, 1e-6}};
  return cfg;  // guard defaults: warm-up 2, creep_ratio 1.5, creep_windows 6, floor 0.5, growth 4
}

TEST(AfcGuard, creep_rule_freezes_a_residual_whose_mean_over_six_windows_exceeds_1p5_times_its_warmup_level) {
  // Warm-up level 0.8 Nm; from window 4 on 2.0 Nm: 2.5 x, below the growth limit 4 x 0.8. The mean
  // of the last six windows passes 1.2 Nm once three of them are 2.0 (windows 4-6), but the rule
  // judges only once six windows after the two of warm-up are complete: window 7.
  std::vector<double> a(40, 2.0);
  for (std::size_t w = 0; w < 4; ++w) a[w] = 0.8;
  EXPECT_EQ(creep_trip_window(creep_config(), a), 7);
  for (std::size_t w = 0; w < 10; ++w) a[w] = 0.8;  // from window 10: windows 10-12 above, mean 1.4
  EXPECT_EQ(creep_trip_window(creep_config(), a), 12);
}

TEST(AfcGuard, creep_rule_ignores_a_residual_below_its_limit_a_short_burst_and_residuals_under_the_floor) {
  std::vector<double> steady(60, 0.8);
  for (std::size_t w = 2; w < steady.size(); ++w) steady[w] = 1.15;  // 1.44 x the warm-up level
  EXPECT_EQ(creep_trip_window(creep_config(), steady), -1);
  std::vector<double> burst(60, 0.8);
  for (std::size_t w = 10; w < 12; ++w) burst[w] = 1.9;  // mean of six: 1.17 < 1.2
  EXPECT_EQ(creep_trip_window(creep_config(), burst), -1);
  std::vector<double> small(60, 0.1);  // limit 1.5 x max(0.1, floor 0.5) = 0.75
  for (std::size_t w = 2; w < small.size(); ++w) small[w] = 0.7;
  EXPECT_EQ(creep_trip_window(creep_config(), small), -1);
}

TEST(AfcGuard, creep_windows_zero_turns_the_creep_rule_off) {
  std::vector<double> a(40, 2.0);
  a[0] = a[1] = 0.8;
  AfcConfig off = creep_config();
  off.guard.creep_windows = 0;
  EXPECT_EQ(creep_trip_window(off, a), -1);
  const AfcConfig on = creep_config();
  EXPECT_EQ(creep_trip_window(on, a), on.guard.warmup_windows + on.guard.creep_windows - 1);
}

TEST(AfcGuard, automatic_rearm_unfreezes_after_rearm_after_s_up_to_max_auto_rearms_never_a_manual_freeze) {
  AfcConfig cfg = creep_config();
  cfg.guard.rearm_after_s = 0.2;
  cfg.guard.max_auto_rearms = 1;
  SyntheticRipple in(cfg);
  Afc& afc = in.afc;

  in.run(2 * 64, 0.8);  // warm-up level 0.8 Nm
  in.run(6 * 64, 2.0);  // creep: trips at the last sample of the sixth window
  ASSERT_TRUE(afc.harmonic(0).frozen);
  EXPECT_EQ(afc.harmonic(0).last_reason, GuardReason::residual_creep);
  in.run(199, 2.0);
  EXPECT_TRUE(afc.harmonic(0).frozen) << "re-armed before rearm_after_s";
  in.run(1, 2.0);
  EXPECT_FALSE(afc.harmonic(0).frozen);
  EXPECT_EQ(afc.harmonic(0).rearms, 1u);
  EXPECT_EQ(afc.harmonic(0).auto_rearms_total, 1u);
  // Re-armed, the reference is the ripple as it is now (2.0 Nm); creep to 3.5 Nm trips it again
  // and max_auto_rearms = 1 latches it.
  in.run(4 * 64, 2.0);
  in.run(8 * 64, 3.5);
  ASSERT_TRUE(afc.harmonic(0).frozen);
  EXPECT_EQ(afc.harmonic(0).guard_events, 2u);
  in.run(2000, 3.5);
  EXPECT_TRUE(afc.harmonic(0).frozen) << "latched after max_auto_rearms";
  // reset() re-arms and restores the budget; a manual freeze is never re-armed automatically.
  afc.reset();
  EXPECT_FALSE(afc.harmonic(0).frozen);
  EXPECT_EQ(afc.harmonic(0).auto_rearms, 0u);
  afc.set_frozen(0, true);
  in.run(2000, 0.8);
  EXPECT_TRUE(afc.harmonic(0).frozen);
  EXPECT_EQ(afc.harmonic(0).auto_rearms_total, 1u);
}

TEST(AfcPhaseAdvance, dob_rotation_cancels_the_phase_of_qdo) {
  ControllerConfig cfg;
  TorqueController c(design_torque_controller(cfg));
  for (double f : {10.0, 45.6, 100.0, 300.0}) {
    const double w = 2.0 * M_PI * f;
    const double expected = -std::arg(freq_response(c.dob_filter(), w, 1e-3));
    EXPECT_NEAR(c.afc().phase_advance_rad(w), expected, 2e-3) << f;
    EXPECT_NEAR(c.afc().phase_advance_rad(-w), -expected, 2e-3) << f;
  }
}

TEST(Controller, a_rejected_input_is_a_hold_step_with_zero_applied_and_the_blocks_advance) {
  // Two controllers with the same history; one gets a NaN sample, the other a hold step with the
  // zero the caller then sends. Afterwards they must agree exactly: the rejected sample advanced the
  // delay line, the model and the DOB by one cycle (it did not leave them a cycle behind the plant).
  ControllerConfig cfg;
  TorqueController a(design_torque_controller(cfg)), b(design_torque_controller(cfg)), skipped(design_torque_controller(cfg));
  const auto input = [](int k) { return ControllerInput{2.0 + 0.3 * std::sin(0.07 * k), 0.07 * k, 70.0, 2.0}; };
  for (int k = 0; k < 300; ++k) {
    a.step(input(k));
    b.step(input(k));
    skipped.step(input(k));
  }
  EXPECT_FALSE(a.step({std::nan(""), 21.0, 70.0, 2.0}).valid);
  b.hold_from_rt(0.0);
  EXPECT_EQ(a.state().held_steps, 1u);
  EXPECT_EQ(a.state().invalid_inputs, 1u);
  double skipped_diff = 0.0;
  for (int k = 301; k < 340; ++k) {
    const auto oa = a.step(input(k)), ob = b.step(input(k)), os = skipped.step(input(k));
    EXPECT_DOUBLE_EQ(oa.u_nm, ob.u_nm) << k;
    EXPECT_DOUBLE_EQ(oa.y_model_nm, ob.y_model_nm) << k;
    skipped_diff = std::max(skipped_diff, std::abs(oa.y_model_nm - os.y_model_nm));
  }
  // Leaving the blocks where they were (the cycle skipped) is a different controller afterwards.
  EXPECT_GT(skipped_diff, 0.1);
}

TEST(AngleEstimator, a_sample_after_missed_cycles_divides_by_the_elapsed_cycles_no_speed_spike) {
  AngleEstimatorConfig ec;
  AngleEstimator e(ec, 1e-3);
  std::int32_t c = 0;
  AngleEstimate a{};
  for (int k = 0; k < 300; ++k, c += 68) a = e.step(c);
  const double w = 68.0 * 2.0 * M_PI / 6000.0 / 1e-3;
  ASSERT_NEAR(a.omega_m_rad_s, w, 1e-6 * w);
  c += 2 * 68;  // two samples missed: the next count is three cycles on
  a = e.step(c, 3);
  EXPECT_NEAR(a.omega_m_rad_s, w, 1e-6 * w);
  EXPECT_NEAR(e.state().omega_raw_rad_s, w, 1e-6 * w);
}

TEST(AngleEstimator, unwraps_int32_counts_and_filters_speed) {
  AngleEstimatorConfig ec;
  AngleEstimator e(ec, 1e-3);
  std::int32_t c = std::numeric_limits<std::int32_t>::max() - 500;
  AngleEstimate a{};
  for (int k = 0; k < 200; ++k) {
    a = e.step(c);
    c = static_cast<std::int32_t>(static_cast<std::uint32_t>(c) + 68u);  // wraps after ~8 cycles
  }
  const double expected_speed = 68.0 * 2.0 * M_PI / 6000.0 / 1e-3;
  EXPECT_NEAR(a.omega_m_rad_s, expected_speed, 1e-6 * expected_speed);
  EXPECT_NEAR(a.theta_m_rad - (std::numeric_limits<std::int32_t>::max() - 500) * 2.0 * M_PI / 6000.0,
              199.0 * 68.0 * 2.0 * M_PI / 6000.0, 1e-6);
}

TEST(Reference, eq14_and_gravity_profiles_and_steps) {
  ReferenceConfig g;
  g.type = ReferenceType::gravity;
  ReferenceGenerator rg(g);
  EXPECT_NEAR(rg.step(0.0, 50.0 * M_PI / 2.0), -35.4, 1e-12);
  ReferenceConfig e = g;
  e.type = ReferenceType::eq14;
  ReferenceGenerator re(e);
  EXPECT_NEAR(re.step(0.0, 0.0), -1.2, 1e-12);
  EXPECT_NEAR(re.step(0.0, 10.0 * M_PI + 0.01), -35.4 * std::sin((10.0 * M_PI + 0.01) / 50.0) + 1.2, 1e-12);
  ReferenceConfig s;
  s.steps = {{0.1, 1.2}, {0.25, -1.2}, {0.3, 0.0}};
  ReferenceGenerator rs(s);
  EXPECT_EQ(rs.step(0.05, 0), 0.0);
  EXPECT_EQ(rs.step(0.1, 0), 1.2);
  EXPECT_EQ(rs.step(0.26, 0), -1.2);
  EXPECT_EQ(rs.step(0.4, 0), 0.0);
}

// ---- YAML loader: errors name file, line and key ----------------------------------------------

namespace {
std::string load_error(const std::string& yaml, double period = 1e-3) {
  try {
    ConfigNode root = ConfigNode::load_string(yaml, "ctl.yaml");
    ConfigNode c = root.child("controller");
    (void)load_controller_config(c, period);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ControlYaml, loads_defaults_and_values) {
  ConfigNode root = ConfigNode::load_string(
      "controller:\n  imc: {wc_rad_s: 150}\n  afc:\n    mode: conventional\n    harmonics:\n      - {order: 2, gain_conventional: 2.0}\n",
      "ctl.yaml");
  ConfigNode c = root.child("controller");
  const ControllerConfig cfg = load_controller_config(c, 1e-3);
  EXPECT_EQ(cfg.imc.wc_rad_s, 150.0);
  EXPECT_EQ(cfg.afc.mode, AfcMode::conventional);
  ASSERT_EQ(cfg.afc.harmonics.size(), 1u);
  EXPECT_EQ(cfg.afc.harmonics[0].gain_conventional, 2.0);
  EXPECT_EQ(cfg.model_delay_cycles, 1.5);
}

TEST(ControlYaml, guard_keys_load_and_an_absent_key_keeps_the_default_of_afc_h) {
  ConfigNode root = ConfigNode::load_string(
      "controller:\n  afc:\n    guard: {creep_ratio: 2.5, creep_windows: 10, creep_reference_s: 0.2, "
      "confirm_windows: 3}\n",
      "ctl.yaml");
  ConfigNode c = root.child("controller");
  const ControllerConfig cfg = load_controller_config(c, 1e-3);
  EXPECT_EQ(cfg.afc.guard.creep_ratio, 2.5);
  EXPECT_EQ(cfg.afc.guard.creep_windows, 10);
  EXPECT_EQ(cfg.afc.guard.creep_reference_s, 0.2);
  EXPECT_EQ(cfg.afc.guard.confirm_windows, 3);
  const AfcGuardConfig d{};
  EXPECT_EQ(cfg.afc.guard.wander_ratio, d.wander_ratio);
  EXPECT_EQ(cfg.afc.guard.growth_ratio, d.growth_ratio);
  EXPECT_EQ(cfg.afc.guard.floor_nm, d.floor_nm);
  EXPECT_EQ(cfg.afc.guard.warmup_windows, d.warmup_windows);
  EXPECT_EQ(cfg.afc.guard.hold_s, d.hold_s);
  EXPECT_NE(load_error("controller:\n  afc:\n    guard: {creep_windows: 33}\n").find("ctl.yaml:3: controller.afc.guard.creep_windows"),
            std::string::npos)
      << load_error("controller:\n  afc:\n    guard: {creep_windows: 33}\n");
  EXPECT_NE(load_error("controller:\n  afc:\n    guard: {creep_ratio: 1.0}\n").find("creep_ratio"), std::string::npos);
}

TEST(ControlYaml, unknown_key_wrong_type_and_bad_designs_are_file_line_key_errors) {
  EXPECT_EQ(load_error("controller:\n  imc:\n    wc_rads: 200\n"),
            load_error("controller:\n  imc:\n    wc_rads: 200\n"));  // deterministic
  std::string e = load_error("controller:\n  imc:\n    wc_rads: 200\n");
  EXPECT_NE(e.find("ctl.yaml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("wc_rad_s"), std::string::npos) << e;  // did you mean
  e = load_error("controller:\n  dob: {cutoff_hz: fast}\n");
  EXPECT_NE(e.find("ctl.yaml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("controller.dob.cutoff_hz"), std::string::npos) << e;
  e = load_error("controller:\n  dob:\n    cutoff_hz: 600\n");
  EXPECT_NE(e.find("ctl.yaml:3: controller.dob.cutoff_hz"), std::string::npos) << e;
  EXPECT_NE(e.find("Nyquist"), std::string::npos) << e;
  e = load_error("controller:\n  plant_model:\n    num: [1]\n    den: [1, -2, 1]\n");
  EXPECT_NE(e.find("ctl.yaml:4: controller.plant_model.den"), std::string::npos) << e;
  e = load_error("controller:\n  plant_model:\n    num: [1, 0, 0]\n    den: [1, 1]\n");
  EXPECT_NE(e.find("ctl.yaml:3: controller.plant_model.num"), std::string::npos) << e;
  EXPECT_NE(e.find("improper"), std::string::npos) << e;
  e = load_error("controller:\n  imc: {order: 2}\n");
  EXPECT_NE(e.find("controller.imc.order"), std::string::npos) << e;
  // A period the filters cannot run at: the plant's resonance above Nyquist.
  e = load_error("controller: {}\n", 0.005);
  EXPECT_NE(e.find("Nyquist"), std::string::npos) << e;
  e = load_error("controller:\n  afc:\n    harmonics:\n      - {order: 2, gain_dob: -1}\n");
  EXPECT_NE(e.find("ctl.yaml:4:"), std::string::npos) << e;
}

// ---- the AFC switched off and on ---------------------------------------------------------------

namespace {

struct ToggleResult {
  std::uint32_t trips = 0;
  double max_uff_late = 0.0;       // largest |u_ff| over the last 1000 cycles
  double first_uff_after_on = 0.0; // largest |u_ff| of a first cycle after off -> on
  double estimate_at_on = 0.0;     // largest |X_h| just after an off -> on switch (before the step)
};

// The conventional AFC at gain 300 (far above its stable range) on the quasi-constant plant, the
// mode switched off and on every `every` cycles (0: never).
ToggleResult run_diverging_toggled(int every, int cycles) {
  ControllerConfig cfg;
  cfg.afc.mode = AfcMode::conventional;
  for (auto& h : cfg.afc.harmonics) h.gain_conventional = 300.0;
  TorqueController c(design_torque_controller(cfg));
  plant::PlantConfig pc;
  pc.inertia_kg_m2 = 10.0;
  pc.noise_std_nm = 0.0;
  plant::Plant p(pc, 3);
  ReferenceConfig rc;
  rc.type = ReferenceType::gravity;
  ReferenceGenerator ref(rc);
  std::deque<double> q(1, 0.0);
  ToggleResult r;
  bool was_on = true;
  for (int k = 0; k < cycles; ++k) {
    const bool on = every <= 0 || (k / every) % 2 == 0;
    if (on != was_on) c.set_afc_mode(on ? AfcMode::conventional : AfcMode::off);
    if (on && !was_on)
      for (std::size_t i = 0; i < c.harmonic_count(); ++i)
        r.estimate_at_on = std::max(r.estimate_at_on, c.harmonic(i).amplitude_nm());
    const auto s = p.sample();
    const auto o = c.step({s.sensor_torque_nm, s.theta_m_rad, s.omega_m_rad_s, ref.step(k * 1e-3, s.theta_m_rad)});
    if (on && !was_on) r.first_uff_after_on = std::max(r.first_uff_after_on, std::abs(o.u_ff_nm));
    if (k >= cycles - 1000) r.max_uff_late = std::max(r.max_uff_late, std::abs(o.u_ff_nm));
    was_on = on;
    q.push_back(o.u_nm);
    p.advance(q.front(), 1e-3);
    q.pop_front();
  }
  r.trips = c.guard_events();
  return r;
}

}  // namespace

// Switched every 41 cycles (a guard window at 11.4 rps is 44): before, each edge restarted the
// guard (window, warm-up, time at the bound) while the estimates survived `off`, so the diverging
// AFC was never frozen and kept riding its 10 Nm bound. Now the evidence survives the edges and
// every `on` starts from zero estimates.
TEST(AfcGuard, a_diverging_afc_switched_off_and_on_every_41_cycles_is_frozen_and_each_on_starts_from_zero) {
  const ToggleResult steady = run_diverging_toggled(0, 6000);
  const ToggleResult tog = run_diverging_toggled(41, 6000);
  std::printf("[measured] conventional g = 300: trips steady %u, toggled every 41 cycles %u; largest |u_ff| "
              "in the last second %.3f Nm; largest |X| at an on %.3f Nm, first |u_ff| after on %.3f Nm (one "
              "adaptation step from zero, g T |eps|)\n",
              steady.trips, tog.trips, tog.max_uff_late, tog.estimate_at_on, tog.first_uff_after_on);
  EXPECT_GE(steady.trips, 1u);
  EXPECT_GE(tog.trips, 1u) << "never frozen while toggled";
  EXPECT_EQ(tog.estimate_at_on, 0.0) << "`on` resumed the estimates of before `off`";
}

TEST(AfcGuard, off_and_on_neither_unfreeze_a_tripped_harmonic_nor_restart_its_warmup_and_on_twice_changes_nothing) {
  AfcConfig cfg;
  cfg.mode = AfcMode::conventional;
  cfg.harmonics = {{2, 1e-6, 1e-6}};
  Afc afc(cfg, 1e-3, 1.0, Afc::Tables{});
  const double omega = 50.0;  // a guard window of harmonic 2 is 64 samples
  long k = 0;
  auto run = [&](long n, double amplitude) {
    for (long i = 0; i < n; ++i, ++k) {
      const double theta = omega * 1e-3 * static_cast<double>(k);
      const double eps = amplitude * std::cos(2.0 * theta);
      afc.step(eps, eps, theta, omega);
    }
  };
  run(64 * 4, 1.0);
  const std::uint32_t windows = afc.harmonic(0).guard.windows;
  ASSERT_GE(windows, 3u);
  afc.set_mode(AfcMode::off);
  afc.set_mode(AfcMode::conventional);
  afc.set_mode(AfcMode::conventional);  // `afc on` while on
  EXPECT_EQ(afc.harmonic(0).guard.windows, windows) << "the warm-up restarted";
  // A trip (estimate held at the amplitude bound for hold_s), then off and on: still frozen, counted once.
  cfg.guard.hold_s = 0.005;
  Afc tripped(cfg, 1e-3, 1.0, Afc::Tables{});
  for (int i = 0; i < 20; ++i) tripped.step(1e12, 1e12, omega * 1e-3 * i, omega);
  const std::uint32_t trips = tripped.harmonic(0).guard_events;
  ASSERT_EQ(trips, 1u);
  ASSERT_TRUE(tripped.harmonic(0).frozen);
  tripped.set_mode(AfcMode::off);
  tripped.set_mode(AfcMode::conventional);
  for (int i = 0; i < 200; ++i) tripped.step(1.0, 1.0, omega * 1e-3 * (20 + i), omega);
  EXPECT_TRUE(tripped.harmonic(0).frozen) << "an off/on edge re-armed a tripped harmonic";
  EXPECT_EQ(tripped.harmonic(0).guard_events, trips);
  tripped.reset();
  EXPECT_FALSE(tripped.harmonic(0).frozen);
}

// The AFC adapts only where the stability check looked: not above afc.check.speed_max_rps.
TEST(Afc, does_not_adapt_above_the_fastest_speed_of_the_stability_check_and_does_below_it) {
  AfcConfig cfg;
  cfg.mode = AfcMode::dob;
  cfg.harmonics = {{2, 100.0, 3.5}};
  cfg.guard.enabled = false;
  ASSERT_EQ(cfg.check.speed_max_rps, 40.0);
  for (const double rps : {30.0, 50.0}) {
    Afc afc(cfg, 1e-3, 1.0, Afc::Tables{});
    const double omega = 2.0 * M_PI * rps;
    for (int k = 0; k < 200; ++k) {
      const double theta = omega * 1e-3 * k;
      const double eps = std::cos(2.0 * theta);
      afc.step(eps, eps, theta, omega);
    }
    if (rps < cfg.check.speed_max_rps) EXPECT_GT(afc.harmonic(0).amplitude_nm(), 0.1) << rps << " rps";
    else EXPECT_EQ(afc.harmonic(0).amplitude_nm(), 0.0) << rps << " rps: adapted beyond the checked range";
  }
}
