// Identification of the gear as it is (config/scenarios/ident_real_gear.yaml, the plant of
// real_gear.yaml with the output locked: torque-dependent stiffness, hysteresis, lost motion, motor
// friction, current loop, sensor low-pass), at several
// amplitudes with the odd random-phase multisine, against the same actuator with every gear effect
// off. The gear shows nonlinear distortion above the noise and a first resonance that moves with
// the amplitude; the linear actuator shows neither (docs/identification.md, "The gear as it is").
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/ident/excitation.h"
#include "daemon/ident/ident_report.h"
#include "daemon/ident/nonlinearity.h"
#include "tests/support/locked_identification.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque::ident;
namespace plant = hdtorque::plant;

namespace {

constexpr double kBiasNm = 20.0;  // the larger amplitude crosses the stiffness break at 29 Nm

plant::PlantConfig real_gear(bool gear_effects) {
  hdtorque::ConfigNode root =
      hdtorque::ConfigNode::load_file(std::string(HDT_SOURCE_DIR) + "/config/scenarios/ident_real_gear.yaml");
  hdtorque::ConfigNode section = root.child("plant");
  plant::PlantConfig pc = plant::load_plant_config(section);
  EXPECT_TRUE(pc.locked);  // the bench case of `hdtorquectl identify --locked`
  if (!gear_effects) pc.gear = plant::GearConfig{};
  return pc;
}

// One locked run of the odd multisine around kBiasNm (tests/support/locked_identification.h).
IdentRecord record(const plant::PlantConfig& pc, double amplitude_nm) {
  ExcitationConfig ec;
  ec.kind = ExcitationKind::odd_multisine;
  ec.amplitude_nm = amplitude_nm;
  ec.bias_nm = kBiasNm;
  ec.f_lo_hz = 2.0;
  ec.f_hi_hz = 250.0;
  ec.samples_per_period = 2000;
  ec.periods = 4;
  ec.settle_periods = 1;
  ec.seed = 3;
  return hdtorque::test::simulate_locked_identification(pc, ec, 5, "joint1");
}

IdentSet measure(bool gear_effects, const std::vector<double>& amplitudes) {
  const plant::PlantConfig pc = real_gear(gear_effects);
  std::vector<IdentRecord> recs;
  std::vector<std::string> names;
  for (const double a : amplitudes) {
    recs.push_back(record(pc, a));
    names.push_back("locked run at " + std::to_string(a) + " Nm");
  }
  return identify_set(recs, names, FitOptions{});
}

void print_set(const char* what, const IdentSet& s) {
  for (const auto& r : s.runs) {
    const auto* m = r.fit.modes.empty() ? nullptr : &r.fit.modes[0];
    std::string kind;
    const double worst = r.distortion.worst_db(nullptr, &kind);
    std::printf("[measured] %s, %g Nm: wn1 %.1f rad/s, zeta1 %.3f, DC gain %.4f, distortion %s (worst %s %.1f dB)\n",
                what, r.amplitude_nm, m ? m->wn_rad_s : 0.0, m ? m->zeta : 0.0, r.fit.dc_gain,
                r.distortion.detected() ? "detected" : "none", kind.c_str(), worst);
  }
  std::printf("[measured] %s: wn1 spread %.2f %% (%s), DC gain spread %.2f %% (%s)\n", what, 100.0 * s.wn1.rel,
              s.wn1.significant ? "significant" : "not significant", 100.0 * s.dc_gain.rel,
              s.dc_gain.significant ? "significant" : "not significant");
}

}  // namespace

TEST(IdentRealGear, the_gear_shows_distortion_above_noise_and_its_resonance_moving_with_amplitude) {
  const IdentSet s = measure(true, {3.0, 15.0});
  print_set("real gear", s);
  ASSERT_EQ(s.runs.size(), 2u);
  bool any = false;
  for (const auto& r : s.runs) any = any || r.distortion.detected();
  EXPECT_TRUE(any);
  ASSERT_TRUE(s.has_wn1);
  EXPECT_TRUE(s.wn1.significant) << s.wn1.rel;
  bool names_wn = false;
  for (const auto& w : set_warnings(s)) names_wn = names_wn || w.find("first resonance moves") != std::string::npos;
  EXPECT_TRUE(names_wn);
}

TEST(IdentRealGear, the_same_actuator_without_gear_effects_shows_neither) {
  const IdentSet s = measure(false, {3.0, 15.0});
  print_set("linear actuator", s);
  ASSERT_EQ(s.runs.size(), 2u);
  for (const auto& r : s.runs) EXPECT_FALSE(r.distortion.detected()) << summary_text(r);
  ASSERT_TRUE(s.has_wn1);
  EXPECT_FALSE(s.wn1.significant) << s.wn1.rel;
  EXPECT_FALSE(s.dc_gain.significant) << s.dc_gain.rel;
}
