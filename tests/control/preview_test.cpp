// Reference preview (two-degree-of-freedom reference path, reference.preview): the IMC follows
// r(k + n) from the generator, so that the torque follows the gravity reference without the
// closed loop's delay, on the nominal plant and on plants the controller was not told about, while
// a step is no worse in overshoot and is anticipated only when the generator schedules it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "common/config_node.h"
#include "daemon/design/control_yaml.h"
#include "daemon/design/design_torque_controller.h"
#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::sim;

namespace {

Scenario scenario(const std::string& name, const Overrides& o = {}) {
  return apply(load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/" + name), o);
}

Overrides preview(control::PreviewMode m) {
  Overrides o;
  o.preview = m;
  return o;
}

struct Tracking {
  double worst_nm = 0.0;        // largest |mean of y − r over one motor revolution| after the start
  double slope_at_worst = 0.0;  // |dr/dt| there [Nm/s]
  double max_slope = 0.0;       // largest |dr/dt| over the evaluated part [Nm/s]
};

// The slowly varying part of y − r (true torque): its mean over one motor revolution (the period
// of every ripple harmonic; the samples within ±π of θm[k]), centred on each cycle k with t_from <=
// t_k <= t_to.
Tracking tracking(const RunResult& res, double t_from, double t_to) {
  const Trace& tr = res.trace;
  const std::size_t n = tr.t_s.size();
  const double T = tr.t_s[1] - tr.t_s[0];
  Tracking out;
  std::size_t lo = 0, hi = 0;  // the window [lo, hi)
  double sum = 0.0;
  for (std::size_t k = 1; k + 1 < n; ++k) {
    if (tr.t_s[k] < t_from || tr.t_s[k] > t_to) continue;
    const double th = tr.theta_m_rad[k];
    while (hi < n && (hi <= k || std::abs(tr.theta_m_rad[hi] - th) <= M_PI)) {
      sum += tr.y_true_nm[hi] - tr.r_nm[hi];
      ++hi;
    }
    while (lo < k && std::abs(tr.theta_m_rad[lo] - th) > M_PI) {
      sum -= tr.y_true_nm[lo] - tr.r_nm[lo];
      ++lo;
    }
    if (hi == n || lo == 0 || hi - lo < 8) continue;  // a whole revolution on both sides only
    const double mean = sum / static_cast<double>(hi - lo);
    const double slope = std::abs(tr.r_nm[k + 1] - tr.r_nm[k - 1]) / (2.0 * T);
    out.max_slope = std::max(out.max_slope, slope);
    if (std::abs(mean) > out.worst_nm) {
      out.worst_nm = std::abs(mean);
      out.slope_at_worst = slope;
    }
  }
  return out;
}

// Overshoot of y over the final value of a 0 → 1 Nm step, and the cycle where y first passes 0.5.
struct StepShape {
  double overshoot_nm = 0.0;
  double t_half_s = -1.0;
};

StepShape step_shape(const RunResult& res, double final_nm) {
  StepShape s;
  double peak = -1e300;
  for (std::size_t k = 0; k < res.trace.t_s.size(); ++k) {
    peak = std::max(peak, res.trace.y_true_nm[k]);
    if (s.t_half_s < 0.0 && res.trace.y_true_nm[k] >= 0.5 * final_nm) s.t_half_s = res.trace.t_s[k];
  }
  s.overshoot_nm = peak - final_nm;
  return s;
}

}  // namespace

TEST(ReferencePreview, auto_preview_is_the_group_delay_of_q_im_plus_the_bus_cycle) {
  const Scenario s = scenario("quasi_constant.yaml");
  const control::TorqueController c(control::design_torque_controller(s.controller));
  // Q_im = wc^4 / (s + wc)^4, wc = 200 rad/s: 4 / wc = 20 ms = 20 cycles, plus L = 1.
  EXPECT_NEAR(c.reference_delay_cycles(), 21.0, 1e-9);
  control::ReferenceConfig r;
  EXPECT_EQ(control::preview_cycles(r, c.reference_delay_cycles()), 0.0);  // off by default
  r.preview = control::PreviewMode::automatic;
  EXPECT_NEAR(control::preview_cycles(r, c.reference_delay_cycles()), 21.0, 1e-9);
}

TEST(ReferencePreview, gravity_tracking_error_stays_within_0p1_nm_at_51_nm_per_s_with_the_dob_afc) {
  // 3 s: r = −35.4 sin(θm / 50) passes its steepest slope (51 Nm/s at 11.4 rps) again near 2.2 s.
  // Evaluated from 1 s on, once the DOB-AFC has cancelled the ripple (its adaptation transient is
  // not periodic and does not average out over a revolution). Nominal plant and first resonance
  // +30 % (plant_mismatch.yaml; at −30 % h2 sits on the resonance and the uncommissioned AFC is
  // frozen by the guard either way: the next test covers that plant).
  struct Case {
    const char* file;
    const char* what;
  };
  for (const Case& c : {Case{"quasi_constant.yaml", "nominal"}, Case{"plant_mismatch.yaml", "resonance +30 %"}}) {
    Overrides on = preview(control::PreviewMode::automatic);
    Overrides off = preview(control::PreviewMode::off);
    on.duration_s = off.duration_s = 3.0;
    const RunResult r_on = run(scenario(c.file, on)), r_off = run(scenario(c.file, off));
    const Tracking with = tracking(r_on, 1.0, 3.0), without = tracking(r_off, 1.0, 3.0);
    std::printf("dob_afc, %s: slowly varying |y - r| <= %.4f Nm with preview, %.4f Nm without (|dr/dt| %.1f Nm/s "
                "there); largest |dr/dt| %.1f Nm/s; guard events %u with, %u without\n",
                c.what, with.worst_nm, without.worst_nm, without.slope_at_worst, with.max_slope,
                r_on.stats.guard_events, r_off.stats.guard_events);
    EXPECT_GE(with.max_slope, 50.0) << c.what;  // the evaluated part covers the steepest slope
    EXPECT_LE(with.worst_nm, 0.1) << c.what;
    EXPECT_LE(r_on.stats.guard_events, r_off.stats.guard_events) << c.what;
  }
}

TEST(ReferencePreview, gravity_tracking_error_stays_within_0p1_nm_on_plants_the_controller_was_not_told_about) {
  // The reference path alone: IMC, the plant without ripple, the nominal controller on the nominal
  // plant and on the identification plants' mismatches (first resonance ×0.7, ×1.3, its damping
  // ×0.5, ×2). From 0.25 s (after the start from rest) to 3 s.
  struct Case {
    const char* param;
    double value;
  };
  for (const Case& c : {Case{"resonance_scale.0", 1.0}, Case{"resonance_scale.0", 0.7}, Case{"resonance_scale.0", 1.3},
                        Case{"damping_scale.0", 0.5}, Case{"damping_scale.0", 2.0}}) {
    Overrides on = preview(control::PreviewMode::automatic);
    Overrides off = preview(control::PreviewMode::off);
    for (Overrides* o : {&on, &off}) {
      o->duration_s = 3.0;
      o->mode = control::AfcMode::off;
      o->plant_params = {{"ripple_scale", 0.0}, {c.param, c.value}};
    }
    const Tracking with = tracking(run(scenario("quasi_constant.yaml", on)), 0.25, 3.0);
    const Tracking without = tracking(run(scenario("quasi_constant.yaml", off)), 0.25, 3.0);
    std::printf("imc, %s x%.1f: slowly varying |y - r| <= %.4f Nm with preview, %.4f Nm without (|dr/dt| %.1f Nm/s "
                "there); largest |dr/dt| %.1f Nm/s\n",
                c.param, c.value, with.worst_nm, without.worst_nm, without.slope_at_worst, with.max_slope);
    EXPECT_GE(with.max_slope, 50.0) << c.param << " " << c.value;
    EXPECT_LE(with.worst_nm, 0.1) << c.param << " " << c.value;
  }
}

TEST(ReferencePreview, a_scheduled_step_is_anticipated_with_no_more_overshoot_nominal_and_mismatched) {
  // IMC only, locked output, ideal sensor; 0 → 1 Nm scheduled at 10 ms (reference_step.yaml),
  // here at 60 ms so that the preview (21 cycles) starts after the start of the run.
  for (const double scale : {1.0, 0.7, 1.3}) {
    Overrides on = preview(control::PreviewMode::automatic), off = preview(control::PreviewMode::off);
    for (Overrides* o : {&on, &off}) {
      o->duration_s = 0.25;
      if (scale != 1.0) o->plant_params.emplace_back("resonance_scale.0", scale);
    }
    Scenario s_on = scenario("reference_step.yaml", on), s_off = scenario("reference_step.yaml", off);
    s_on.reference.steps = s_off.reference.steps = {{0.06, 1.0}};
    const StepShape with = step_shape(run(s_on), 1.0), without = step_shape(run(s_off), 1.0);
    std::printf("resonance x%.1f: overshoot %.4f Nm with preview, %.4f without; y passes 0.5 Nm at %.1f ms with, "
                "%.1f ms without (step at 60 ms)\n",
                scale, with.overshoot_nm, without.overshoot_nm, with.t_half_s * 1e3, without.t_half_s * 1e3);
    EXPECT_LE(with.overshoot_nm, without.overshoot_nm + 1e-3) << scale;
    // The preview shifts the response ahead by its 21 cycles: y passes half the step about when r does.
    EXPECT_LT(with.t_half_s, without.t_half_s - 0.015) << scale;
    EXPECT_NEAR(with.t_half_s, 0.06, 0.004) << scale;
  }
}

TEST(ReferencePreview, the_generator_previews_only_what_it_schedules) {
  control::ReferenceConfig c;
  c.type = control::ReferenceType::constant;
  c.value_nm = 1.0;
  c.steps = {{0.1, 2.0}, {0.2, 3.0}};
  control::ReferenceGenerator g(c);
  EXPECT_EQ(g.step(0.05, 0.0), 1.0);
  EXPECT_EQ(g.preview_from_rt(0.05, 0.0, 0.0, 0.04), 1.0);  // 0.09: before the first step
  EXPECT_EQ(g.preview_from_rt(0.05, 0.0, 0.0, 0.05), 3.0);  // the scheduled step (+2), 50 ms ahead
  EXPECT_EQ(g.preview_from_rt(0.05, 0.0, 0.0, 0.16), 4.0);  // and the one after it (+3)
  EXPECT_EQ(g.step(0.05, 0.0), 1.0);                        // the preview changed nothing
  // A value set at run time is not known before it is set: the preview holds the current value.
  control::ReferenceConfig k;
  k.value_nm = 0.5;
  control::ReferenceGenerator h(k);
  (void)h.step(0.0, 0.0);
  EXPECT_EQ(h.preview_from_rt(0.0, 0.0, 0.0, 0.021), 0.5);
  h.set_value_from_rt(4.0);
  EXPECT_EQ(h.preview_from_rt(0.001, 0.0, 0.0, 0.021), 4.0);
  // Gravity: the angle ahead from the speed.
  control::ReferenceConfig gc;
  gc.type = control::ReferenceType::gravity;
  control::ReferenceGenerator gr(gc);
  (void)gr.step(0.0, 10.0);
  EXPECT_NEAR(gr.preview_from_rt(0.0, 10.0, 70.0, 0.021), -35.4 * std::sin((10.0 + 70.0 * 0.021) / 50.0), 1e-12);
}

TEST(ReferencePreview, yaml_preview_key_is_parsed_and_bad_values_name_the_key) {
  auto load = [](const std::string& y) {
    ConfigNode n = ConfigNode::load_string(y, "ref.yaml");
    return control::load_reference_config(n, 1e-3);
  };
  EXPECT_EQ(load("type: gravity\n").preview, control::PreviewMode::off);
  EXPECT_EQ(load("type: gravity\npreview: auto\n").preview, control::PreviewMode::automatic);
  const control::ReferenceConfig c = load("type: constant\npreview: 12.5\n");
  EXPECT_EQ(c.preview, control::PreviewMode::cycles);
  EXPECT_EQ(c.preview_cycles, 12.5);
  EXPECT_EQ(load("type: constant\npreview: 0\n").preview, control::PreviewMode::off);
  for (const char* bad : {"preview: soon\n", "preview: -1\n", "preview: 201\n", "preview: [1]\n"}) {
    try {
      (void)load(std::string("type: constant\n") + bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("ref.yaml:2: preview: must be off, auto or a number of cycles"),
                std::string::npos)
          << e.what();
    }
  }
}
