// The AFC loop stability check (afc_stability.h): its loop model against the time-domain
// controller on an exactly integrated ZOH plant, and its verdicts against the closed-loop simulator.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <string>

#include "daemon/design/afc_stability.h"
#include "daemon/design/design.h"
#include "daemon/sim/sim.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::control;
using Cplx = std::complex<double>;

namespace {

// Drives TorqueController (AFC off, r = 0) on the plant with d[k] = sin(w k T) added to the command
// computed at cycle k, in the CAN cycle order (sample, step, advance the command of the previous
// cycle). Since u_ff enters the plant through u = u_fb − u_ff only, ε = G d. Returns the phasor ratio
// ε/d at w for ε = ξ (dob) or y (conventional), fitted over whole periods after the transient.
Cplx measured_g(const ControllerConfig& cfg, double wn_scale, double w, AfcMode mode) {
  plant::PlantConfig pc;
  pc.locked = true;
  pc.gravity_torque_nm = 0.0;
  pc.ripple_scale = 0.0;
  pc.noise_std_nm = 0.0;
  pc.adc_bits = 0;
  pc.resonance_scale = {wn_scale, 1.0};
  plant::Plant p(pc, 1);
  ControllerConfig c = cfg;
  c.afc.mode = AfcMode::off;
  TorqueController ctl(design_torque_controller(c));
  const double T = cfg.period_s;
  const int n_settle = 3000, n_fit = 2000;  // 2 s fit: whole periods for w = 2π·(integer / 2) Hz
  double u_prev = 0.0;
  Cplx acc_e = 0.0, acc_d = 0.0;
  for (int k = 0; k < n_settle + n_fit; ++k) {
    const plant::PlantOutputs out = p.sample();
    const ControllerOutput o = ctl.step({out.sensor_torque_nm, 0.0, 0.0, 0.0});
    const double d = std::sin(w * k * T);
    if (k >= n_settle) {
      const Cplx rot = std::polar(1.0, -w * k * T);
      acc_e += (mode == AfcMode::dob ? o.xi_nm : out.sensor_torque_nm) * rot;
      acc_d += d * rot;
    }
    p.advance(u_prev, T);
    u_prev = o.u_nm + d;
  }
  return acc_e / acc_d;
}

sim::Scenario quasi_constant(const sim::Overrides& o) {
  return sim::apply(sim::load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/quasi_constant.yaml"), o);
}

// Ripple reduction (dB, sensor) and convergence (revolutions, true torque) per harmonic vs IMC alone.
sim::Summary simulate(sim::Scenario s) {
  sim::Scenario b = s;
  b.controller.afc.mode = AfcMode::off;
  const sim::RunResult a = sim::run(s), base = sim::run(b);
  return sim::summarise(a, base, {2, 4});
}

ControllerConfig with_gain(AfcMode m, double g) {
  ControllerConfig c;
  for (auto& h : c.afc.harmonics) (m == AfcMode::dob ? h.gain_dob : h.gain_conventional) = g;
  return c;
}

}  // namespace

TEST(AfcLoopModel, g_equals_the_measured_response_of_the_controller_on_a_zoh_plant_nominal_and_mismatched) {
  const ControllerConfig cfg;
  for (double scale : {1.0, 0.7}) {
    const ContinuousTf truth = perturb_mode(cfg.plant_model, 0, scale, 1.0);
    for (AfcMode mode : {AfcMode::dob, AfcMode::conventional}) {
      const AfcLoopModel m(cfg, mode, &truth);
      for (double f_hz : {5.0, 22.5, 40.0, 80.0, 160.0}) {
        const double w = 2.0 * M_PI * f_hz;
        const Cplx model = m.g_at(w), meas = measured_g(cfg, scale, w, mode);
        const double mag_err = std::abs(meas) / std::abs(model) - 1.0;
        const double ph_err = std::arg(meas / model) * 180.0 / M_PI;
        std::printf("[measured] %s plant x%.1f %6.1f Hz: |G| model %.4f measured %.4f (%+.2f %%), phase error %+.2f deg\n",
                    to_string(mode), scale, f_hz, std::abs(model), std::abs(meas), 100.0 * mag_err, ph_err);
        EXPECT_LT(std::abs(mag_err), 0.02) << to_string(mode) << " x" << scale << " " << f_hz << " Hz";
        EXPECT_LT(std::abs(ph_err), 1.0) << to_string(mode) << " x" << scale << " " << f_hz << " Hz";
      }
    }
  }
}

TEST(AfcStability, accepts_dob_gain_100_and_refuses_200_as_the_simulator_converges_and_diverges) {
  const AfcStabilityReport ok = check_afc_stability(with_gain(AfcMode::dob, 100), AfcMode::dob);
  const AfcStabilityReport bad = check_afc_stability(with_gain(AfcMode::dob, 200), AfcMode::dob);
  std::printf("[measured] g = 100: %s\n%s[measured] g = 200: %s\n", ok.describe().c_str(), margin_summary(ok).c_str(),
              bad.describe().c_str());
  EXPECT_TRUE(ok.ok) << ok.describe();
  EXPECT_FALSE(bad.ok);
  EXPECT_TRUE(bad.worst_unstable) << bad.describe();

  for (double g : {100.0, 200.0}) {
    sim::Overrides o;
    o.mode = AfcMode::dob;
    o.afc_gain = g;
    o.guard = false;
    o.duration_s = 3.0;
    const sim::Summary s = simulate(quasi_constant(o));
    std::printf("[measured] sim dob g = %.0f: h2 %.1f dB, h4 %.1f dB\n", g, s.harmonics[0].reduction_db,
                s.harmonics[1].reduction_db);
    if (g == 100.0) {
      EXPECT_LT(s.harmonics[0].reduction_db, -30.0);
    } else {
      EXPECT_GT(s.harmonics[0].reduction_db, -10.0);
    }
  }
}

TEST(AfcStability, accepts_conventional_3p5_and_refuses_6p5_whose_transient_oscillates_in_the_simulator) {
  const AfcStabilityReport ok = check_afc_stability(with_gain(AfcMode::conventional, 3.5), AfcMode::conventional);
  const AfcStabilityReport bad = check_afc_stability(with_gain(AfcMode::conventional, 6.5), AfcMode::conventional);
  std::printf("[measured] g = 3.5: %s\n%s[measured] g = 6.5: %s\n", ok.describe().c_str(), margin_summary(ok).c_str(),
              bad.describe().c_str());
  EXPECT_TRUE(ok.ok) << ok.describe();
  EXPECT_FALSE(bad.ok);
  // At the scenario's own speed (11.4 rps) 6.5 is refused too: by its sensitivity peak, not its phase margin.
  ControllerConfig c = with_gain(AfcMode::conventional, 6.5);
  c.afc.check.speed_min_rps = c.afc.check.speed_max_rps = 11.4;
  c.afc.check.speeds = 1;
  const AfcStabilityReport at = check_afc_stability(c, AfcMode::conventional);
  std::printf("[measured] g = 6.5 at 11.4 rps: %s\n", at.describe().c_str());
  EXPECT_FALSE(at.ok);

  double rev[2] = {0, 0};
  int i = 0;
  for (double g : {3.5, 6.5}) {
    sim::Overrides o;
    o.mode = AfcMode::conventional;
    o.afc_gain = g;
    o.guard = false;
    o.duration_s = 3.0;
    const sim::Summary s = simulate(quasi_constant(o));
    rev[i++] = s.harmonics[0].convergence_rev;
    std::printf("[measured] sim conventional g = %.1f: h2 %.1f dB after %.1f rev\n", g, s.harmonics[0].reduction_db,
                s.harmonics[0].convergence_rev);
  }
  EXPECT_LE(rev[0], 8.0);
  EXPECT_GE(rev[1], 2.0 * rev[0]);  // the oscillating transient: a faster gain converges far later
}

TEST(AfcStability, refuses_dob_afc_without_phase_advance_from_about_20_rps_where_the_simulator_diverges) {
  ControllerConfig c;
  c.afc.phase_advance = false;
  c.afc.predict_angle = false;
  const AfcStabilityReport r = check_afc_stability(c, AfcMode::dob);
  std::printf("[measured] no phase advance: %s\n%s", r.describe().c_str(), margin_summary(r).c_str());
  EXPECT_FALSE(r.ok);
  double first_unstable = 1e9, last_ok = 0.0;
  for (const auto& row : r.rows) {
    if (!row.stable) first_unstable = std::min(first_unstable, row.speed_rps);
    if (row.ok) last_ok = std::max(last_ok, row.speed_rps);
  }
  std::printf("[measured] no phase advance: first unstable speed %.1f rps\n", first_unstable);
  EXPECT_GT(first_unstable, 14.0);
  EXPECT_LT(first_unstable, 24.0);
  for (const auto& row : r.rows)
    if (row.speed_rps < 10.0) {
      EXPECT_TRUE(row.ok) << row.speed_rps << " rps h" << row.order;
    }

  for (double rps : {10.0, 30.0}) {
    sim::Overrides o;
    o.mode = AfcMode::dob;
    o.phase_advance = false;
    o.predict_angle = false;
    o.guard = false;
    o.duration_s = 3.0;
    sim::Scenario s = quasi_constant(o);
    s.plant.initial_speed_rps = rps;
    const sim::Summary sum = simulate(s);
    std::printf("[measured] sim no phase advance at %.0f rps: h2 %.1f dB, h4 %.1f dB\n", rps,
                sum.harmonics[0].reduction_db, sum.harmonics[1].reduction_db);
    const double worst = std::max(sum.harmonics[0].reduction_db, sum.harmonics[1].reduction_db);
    if (rps < 20.0) {
      EXPECT_LT(worst, -15.0);
    } else {
      EXPECT_GT(worst, 0.0);
    }
  }
}

TEST(AfcStability, max_stable_gain_is_the_boundary_of_the_check) {
  const ControllerConfig c;
  for (AfcMode mode : {AfcMode::dob, AfcMode::conventional}) {
    const double g = max_stable_gain(c, mode, 0);
    std::printf("[measured] %s: largest gain of h2 with h4 at its configured gain: %.2f\n", to_string(mode), g);
    ControllerConfig in = c, out = c;
    (mode == AfcMode::dob ? in.afc.harmonics[0].gain_dob : in.afc.harmonics[0].gain_conventional) = 0.98 * g;
    (mode == AfcMode::dob ? out.afc.harmonics[0].gain_dob : out.afc.harmonics[0].gain_conventional) = 1.05 * g;
    EXPECT_TRUE(check_afc_stability(in, mode).ok);
    EXPECT_FALSE(check_afc_stability(out, mode).ok);
    if (mode == AfcMode::dob) {
      EXPECT_GT(g, 100.0);
      EXPECT_LT(g, 200.0);
    } else {
      EXPECT_GT(g, 3.5);
      EXPECT_LT(g, 6.5);
    }
  }
}

TEST(AfcStability, describe_names_the_harmonic_the_speed_the_margin_and_the_bound) {
  const AfcStabilityReport bad = check_afc_stability(with_gain(AfcMode::dob, 200), AfcMode::dob);
  const std::string d = bad.describe();
  EXPECT_NE(d.find("unstable at harmonic " + std::to_string(bad.worst_order)), std::string::npos) << d;
  EXPECT_NE(d.find(" rps: phase margin -"), std::string::npos) << d;
  EXPECT_NE(d.find("needs >= 15"), std::string::npos) << d;
}

TEST(AfcStability, every_shipped_scenario_loads_so_passes_the_loader_check_in_both_modes) {
  // The daemon configs (config/hdtorqued*.yaml) are loaded by CheckConfig.exits_0_for_every_shipped_config.
  for (const char* f : {"quasi_constant.yaml", "variable_speed.yaml", "reference_step.yaml", "plant_mismatch.yaml",
                        "sensor_faults.yaml"}) {
    sim::Scenario s;
    EXPECT_NO_THROW(s = sim::load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/" + f)) << f;
    for (AfcMode m : {AfcMode::dob, AfcMode::conventional}) {
      const AfcStabilityReport r = check_afc_stability(s.controller, m);
      std::printf("[measured] %s %s: %s\n", f, to_string(m), r.describe().c_str());
      EXPECT_TRUE(r.ok) << f;
    }
  }
}

TEST(AfcLoopModel, a_true_plant_with_a_repeated_pole_is_modelled_like_its_neighbour_without) {
  // (s + 300)^2 (s + 800)^2 vs the same with each pair 0.01 % apart: the responses agree to 0.1 %.
  auto plant = [](std::vector<double> roots) {
    std::vector<double> c{1.0};
    for (double r : roots) {
      std::vector<double> n(c.size() + 1, 0.0);
      for (std::size_t i = 0; i < c.size(); ++i) {
        n[i] += c[i];
        n[i + 1] += c[i] * r;
      }
      c = n;
    }
    return ContinuousTf{{c.back()}, c};
  };
  const ContinuousTf rep = plant({300, 300, 800, 800}), near = plant({300, 300.03, 800, 800.08});
  const ControllerConfig cfg;
  const AfcLoopModel a(cfg, AfcMode::conventional, &rep), b(cfg, AfcMode::conventional, &near);
  for (double w : {10.0, 100.0, 500.0, 2000.0})
    EXPECT_NEAR(std::abs(a.g_at(w) / b.g_at(w)), 1.0, 1e-3) << w;
  EXPECT_NO_THROW((void)check_afc_stability(ControllerConfig{}, AfcMode::dob, &rep));
}

// The check covers every speed the AFC adapts at: from min_speed_rad_s (below speed_min_rps) up to
// speed_max_rps, above which the AFC holds (Afc.does_not_adapt_above_...). Up to the speed where
// h4 reaches Nyquist the shipped gains would not pass, which is why the adaptation stops at the
// checked range instead.
TEST(AfcStability, covers_the_speeds_from_min_speed_up_to_speed_max_and_the_shipped_gains_fail_up_to_h4_nyquist) {
  ControllerConfig cfg;  // shipped defaults: DOB 100, h = 2, 4, 0.5..40 rps, min_speed 1 rad/s
  const AfcStabilityReport r = check_afc_stability(cfg, AfcMode::dob);
  ASSERT_FALSE(r.rows.empty());
  double lo = 1e9, hi = 0.0;
  for (const auto& row : r.rows) {
    lo = std::min(lo, row.speed_rps);
    hi = std::max(hi, row.speed_rps);
  }
  std::printf("[measured] shipped dob check: speeds %.4f .. %.2f rps, ok %d (%s)\n", lo, hi, r.ok ? 1 : 0,
              r.describe().c_str());
  EXPECT_NEAR(lo, cfg.afc.min_speed_rad_s / (2.0 * M_PI), 1e-6) << "the lowest adapting speed is not checked";
  EXPECT_NEAR(hi, cfg.afc.check.speed_max_rps, 1e-9);
  EXPECT_TRUE(r.ok);

  ControllerConfig to_nyquist = cfg;
  to_nyquist.afc.check.speed_max_rps = 0.999 * 0.5 / cfg.period_s / 4.0;  // h4 just below Nyquist
  const AfcStabilityReport n = check_afc_stability(to_nyquist, AfcMode::dob);
  std::printf("[measured] up to %.1f rps: %s\n", to_nyquist.afc.check.speed_max_rps, n.describe().c_str());
  EXPECT_FALSE(n.ok);
  EXPECT_EQ(n.worst_order, 4);
}

// afc.min_notch_q: the adaptation uses min(g_h, h ωm / Q) (afc.h), and so does the check. At 14.1
// rps, where g = 200 makes the loop unstable at h4 (above), Q = 4 caps the gains at 2 ωm h / 4 =
// 44 /s (h2) and 89 /s (h4), below the 100 that passes: the check accepts it, and still refuses
// 200 with Q = 1 (caps of 177 and 354: h2 adapts with 177, h4 with 200).
TEST(AfcStability, with_min_notch_q_the_check_judges_the_capped_gain_the_adaptation_uses) {
  auto at_14rps = [](double q) {
    ControllerConfig c = with_gain(AfcMode::dob, 200.0);
    c.afc.min_notch_q = q;
    c.afc.check.speed_min_rps = c.afc.check.speed_max_rps = 14.1;
    c.afc.check.speeds = 1;
    c.afc.min_speed_rad_s = 2.0 * M_PI * 14.1 * 0.999;  // no extra low speeds
    return check_afc_stability(c, AfcMode::dob);
  };
  const AfcStabilityReport none = at_14rps(0.0), q1 = at_14rps(1.0), q4 = at_14rps(4.0);
  std::printf("[measured] 14.1 rps, g 200: %s\n[measured] Q 1: %s\n[measured] Q 4: %s\n", none.describe().c_str(),
              q1.describe().c_str(), q4.describe().c_str());
  EXPECT_FALSE(none.ok);
  EXPECT_FALSE(q1.ok);
  EXPECT_TRUE(q4.ok) << q4.describe();
}
