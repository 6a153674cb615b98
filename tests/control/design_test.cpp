// Controller design from a model (design.h): the choices on the nominal model, the proposals on
// plants the shipped design was not made for, the YAML round trip, and a redesign for a first
// resonance 30 % low simulated on that plant, against the shipped design on the same plant.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/config_node.h"
#include "daemon/design/control_yaml.h"
#include "daemon/design/design.h"
#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::control;

namespace {

ContinuousTf scaled_dc(ContinuousTf p, double k) {
  for (double& c : p.num) c *= k;
  return p;
}

DesignProposal design_for(const ContinuousTf& plant) {
  DesignRequest r;
  r.plant = plant;
  return design_controller(r);
}

void print(const char* label, const DesignProposal& p) {
  std::printf("[measured] %s:\n", label);
  for (const auto& n : p.notes) std::printf("    %s\n", n.c_str());
  std::printf("    %s\n    %s\n", p.dob.describe().c_str(), p.conventional.describe().c_str());
}

ControllerConfig reload(const std::string& yaml, double period_s) {
  ConfigNode root = ConfigNode::load_string(yaml, "proposal.yaml");
  ConfigNode c = root.child("controller");
  return load_controller_config(c, period_s);
}

// IMC alone vs AFC on the plant of `s`, guard on; h2 and h4.
sim::Summary simulate(const sim::Scenario& s) {
  sim::Scenario b = s;
  b.controller.afc.mode = AfcMode::off;
  const sim::RunResult a = sim::run(s), base = sim::run(b);
  return sim::summarise(a, base, {2, 4});
}

// quasi_constant.yaml with the plant's first resonance scaled; ideal: noise-free sensor without
// ADC (the 10-bit ADC's floor is ≈ 0.02 Nm per window, near the 4th harmonic's -30 dB line).
sim::Scenario on_plant_with_first_resonance(double scale, const ControllerConfig& ctl, bool ideal) {
  sim::Scenario s = sim::load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/quasi_constant.yaml");
  if (ideal) {
    s.plant.noise_std_nm = 0.0;
    s.plant.adc_bits = 0;
  }
  s.controller = ctl;
  s.controller.estimator.counts_per_rev = s.plant.counts_per_rev;
  s.plant.resonance_scale = {scale, 1.0};
  s.duration_s = 3.0;
  return s;
}

}  // namespace

TEST(Design, nominal_model_gives_the_shipped_q_do_and_dob_gain_and_says_why_its_imc_differs) {
  const DesignProposal p = design_for(paper_plant_model());
  print("nominal", p);
  const ControllerConfig shipped;
  EXPECT_TRUE(p.dob.ok);
  EXPECT_TRUE(p.conventional.ok);
  EXPECT_EQ(p.config.dob.order, shipped.dob.order);
  EXPECT_EQ(p.config.dob.cutoff_hz, shipped.dob.cutoff_hz);
  ASSERT_EQ(p.config.afc.harmonics.size(), 2u);
  for (const auto& h : p.config.afc.harmonics) {
    EXPECT_EQ(h.gain_dob, 100.0) << h.order;
    EXPECT_GE(h.gain_conventional, 3.5) << h.order;  // the shipped 3.5 is within the designed range
  }
  // The shipped IMC is the standard filter; on this model the input-disturbance design is well
  // conditioned and chosen, and the notes say so (docs/control.md explains why it is not shipped).
  EXPECT_EQ(p.config.imc.design, ImcDesign::input_disturbance);
  EXPECT_LE(p.imc_conditioning, 1.0);
  bool said = false;
  for (const auto& n : p.notes) said = said || n.find("imc: input_disturbance") != std::string::npos;
  EXPECT_TRUE(said);
}

TEST(Design, a_model_without_a_resonance_gets_the_standard_imc_and_the_notes_say_why) {
  // Four real poles (300, 500, 800, 1200 rad/s): nothing to cancel.
  const ContinuousTf p{{1.44e11}, {1, 2800, 2.71e6, 1.068e9, 1.44e11}};
  const DesignProposal d = design_for(p);
  print("no resonance", d);
  EXPECT_EQ(d.config.imc.design, ImcDesign::standard);
  EXPECT_EQ(d.config.imc.wc_rad_s, 200.0);
  bool said = false;
  for (const auto& n : d.notes) said = said || n.find("input_disturbance not used: ") != std::string::npos;
  EXPECT_TRUE(said);
  EXPECT_TRUE(d.dob.ok);
}

TEST(Design, proposals_for_perturbed_plants_pass_their_own_check_and_load) {
  const ContinuousTf nominal = paper_plant_model();
  struct Case {
    const char* label;
    ContinuousTf plant;
  };
  const Case cases[] = {
      {"first resonance x0.7", perturb_mode(nominal, 0, 0.7, 1.0)},
      {"first resonance x1.3", perturb_mode(nominal, 0, 1.3, 1.0)},
      {"first damping x0.5", perturb_mode(nominal, 0, 1.0, 0.5)},
      {"first damping x2", perturb_mode(nominal, 0, 1.0, 2.0)},
      {"DC gain x0.8", scaled_dc(nominal, 0.8)},
  };
  for (const Case& c : cases) {
    const DesignProposal p = design_for(c.plant);
    print(c.label, p);
    EXPECT_TRUE(p.dob.ok) << c.label << ": " << p.dob.describe();
    EXPECT_TRUE(p.conventional.ok) << c.label << ": " << p.conventional.describe();
    for (const auto& h : p.config.afc.harmonics) EXPECT_GE(h.gain_dob, 10.0) << c.label;
    EXPECT_NO_THROW((void)reload(controller_yaml(p), p.config.period_s)) << c.label;
  }
}

TEST(Design, controller_yaml_reads_back_to_the_same_configuration) {
  const DesignProposal p = design_for(perturb_mode(paper_plant_model(), 0, 0.7, 1.0));
  const std::string yaml = controller_yaml(p, 2);
  std::printf("%s", yaml.c_str());
  ConfigNode root = ConfigNode::load_string("axis:\n" + yaml, "proposal.yaml");
  ConfigNode n = root.child("axis").child("controller");
  const ControllerConfig a = p.config, b = load_controller_config(n, p.config.period_s);
  EXPECT_EQ(a.plant_model.num, b.plant_model.num);
  EXPECT_EQ(a.plant_model.den, b.plant_model.den);
  EXPECT_EQ(a.loop_delay_cycles, b.loop_delay_cycles);
  EXPECT_EQ(a.model_delay_cycles, b.model_delay_cycles);
  EXPECT_EQ(a.torque_limit_nm, b.torque_limit_nm);
  EXPECT_EQ(a.imc.design, b.imc.design);
  EXPECT_EQ(a.imc.wc_rad_s, b.imc.wc_rad_s);
  EXPECT_EQ(a.imc.order, b.imc.order);
  EXPECT_EQ(a.dob.order, b.dob.order);
  EXPECT_EQ(a.dob.cutoff_hz, b.dob.cutoff_hz);
  EXPECT_EQ(a.dob.prewarp, b.dob.prewarp);
  EXPECT_EQ(a.afc.mode, b.afc.mode);
  ASSERT_EQ(a.afc.harmonics.size(), b.afc.harmonics.size());
  for (std::size_t i = 0; i < a.afc.harmonics.size(); ++i) {
    EXPECT_EQ(a.afc.harmonics[i].order, b.afc.harmonics[i].order);
    EXPECT_EQ(a.afc.harmonics[i].gain_dob, b.afc.harmonics[i].gain_dob);
    EXPECT_EQ(a.afc.harmonics[i].gain_conventional, b.afc.harmonics[i].gain_conventional);
  }
  EXPECT_EQ(a.afc.phase_advance, b.afc.phase_advance);
  EXPECT_EQ(a.afc.predict_angle, b.afc.predict_angle);
  EXPECT_EQ(a.afc.max_amplitude_nm, b.afc.max_amplitude_nm);
  EXPECT_EQ(a.afc.min_speed_rad_s, b.afc.min_speed_rad_s);
  EXPECT_EQ(a.afc.check.speed_min_rps, b.afc.check.speed_min_rps);
  EXPECT_EQ(a.afc.check.speed_max_rps, b.afc.check.speed_max_rps);
  EXPECT_EQ(a.afc.check.speeds, b.afc.check.speeds);
  EXPECT_EQ(a.afc.check.min_phase_margin_deg, b.afc.check.min_phase_margin_deg);
  EXPECT_EQ(a.afc.check.max_sensitivity_db, b.afc.check.max_sensitivity_db);
}

TEST(Design, redesign_for_a_first_resonance_30_percent_low_cancels_h2_and_h4_where_the_shipped_design_does_not) {
  const ContinuousTf truth = perturb_mode(paper_plant_model(), 0, 0.7, 1.0);
  const DesignProposal p = design_for(truth);
  print("x0.7 (redesign)", p);
  for (bool ideal : {true, false}) {
    const sim::Summary re = simulate(on_plant_with_first_resonance(0.7, p.config, ideal));
    const sim::Summary sh = simulate(on_plant_with_first_resonance(0.7, ControllerConfig{}, ideal));
    const char* sensor = ideal ? "ideal sensor" : "10-bit sensor";
    for (std::size_t i = 0; i < 2; ++i) {
      std::printf("[measured] x0.7 plant, %s, h%d: redesign %.4f -> %.4f Nm = %.1f dB (true torque %.1f dB, "
                  "-20 dB after %.1f rev); shipped design %.4f -> %.4f Nm = %.1f dB (-20 dB after %.1f rev); "
                  "guard events %u vs %u\n",
                  sensor, re.harmonics[i].harmonic, re.harmonics[i].baseline_nm, re.harmonics[i].with_afc_nm,
                  re.harmonics[i].reduction_db, re.harmonics_true[i].reduction_db, re.harmonics_true[i].convergence_rev,
                  sh.harmonics[i].baseline_nm, sh.harmonics[i].with_afc_nm, sh.harmonics[i].reduction_db,
                  sh.harmonics_true[i].convergence_rev, re.stats.guard_events, sh.stats.guard_events);
    }
    EXPECT_EQ(re.stats.guard_events, 0u) << sensor;
    // The shipped (nominal-model) design on the same plant does not cancel h2 (docs/results.md).
    EXPECT_GT(sh.harmonics[0].reduction_db, -20.0) << sensor;
    if (ideal) {
      for (std::size_t i = 0; i < 2; ++i) {
        EXPECT_LE(re.harmonics[i].reduction_db, -30.0) << "h" << re.harmonics[i].harmonic;
        EXPECT_LE(re.harmonics_true[i].convergence_rev, 3.0) << "h" << re.harmonics[i].harmonic;
      }
    } else {
      // With the 10-bit ADC: h2 as above; h4 starts from 0.34 Nm (the redesigned IMC alone already
      // removes most of it) and ends at the sensor's floor, still below -20 dB.
      EXPECT_LE(re.harmonics[0].reduction_db, -30.0);
      EXPECT_LE(re.harmonics_true[0].convergence_rev, 3.0);
      EXPECT_LE(re.harmonics[1].reduction_db, -20.0);
    }
  }
}

TEST(Design, each_harmonic_gets_the_gain_its_own_loop_allows_not_a_common_one) {
  // Four real poles (no resonance): the conventional AFC's loops of h2 and h4 allow different gains.
  const ContinuousTf p{{1.44e11}, {1, 2800, 2.71e6, 1.068e9, 1.44e11}};
  const DesignProposal d = design_for(p);
  print("no resonance", d);
  ASSERT_EQ(d.config.afc.harmonics.size(), 2u);
  std::vector<double> own;
  for (std::size_t i = 0; i < 2; ++i) {
    ControllerConfig t = d.config;
    for (auto& h : t.afc.harmonics) h.gain_conventional = 0.0;
    own.push_back(max_stable_gain(t, AfcMode::conventional, i));
  }
  std::printf("own loops: h2 %.2f, h4 %.2f; designed %.2f, %.2f\n", own[0], own[1],
              d.config.afc.harmonics[0].gain_conventional, d.config.afc.harmonics[1].gain_conventional);
  ASSERT_NE(own[0], own[1]);
  const std::size_t more = own[0] > own[1] ? 0 : 1;
  EXPECT_GT(d.config.afc.harmonics[more].gain_conventional, d.config.afc.harmonics[1 - more].gain_conventional);
  for (std::size_t i = 0; i < 2; ++i) EXPECT_LE(d.config.afc.harmonics[i].gain_conventional, own[i] / 1.25);
  EXPECT_TRUE(check_afc_stability(d.config, AfcMode::conventional).ok);
}
