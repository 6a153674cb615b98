// Commissioning acceptance in simulation: identify, design, run. For each of five true plants the
// controller is not told about (first resonance x0.7 / x1.3, first damping x0.5 / x2, DC gain x0.8):
//  1. identification as the daemon runs it: output locked, open loop u = bias + excitation (defaults
//     of `identify start`: 5 Nm peak multisine 2..250 Hz, bias 2 Nm, N = 2000, 1 settle + 4 periods,
//     seed 1), CAN cycle order with the 1-cycle bus delay, simulated sensor noise and 10-bit ADC;
//  2. estimate_frf + fit_plant (identify_from_record, default options);
//  3. design_controller() from the FITTED model;
//  4. quasi_constant.yaml (free motion at ~11.4 rps, gravity reference, ripple at h2/h4) on the SAME
//     true plant with the proposed configuration in DOB-AFC mode, against IMC alone of the same
//     proposal (AFC off);
//  5. acceptance on the 10-bit sensor: h2 <= -30 dB on the sensor torque and -20 dB within 3 motor
//     revolutions, no guard event. h4 <= -30 dB on the true torque and -20 dB within 3 revolutions
//     is asserted with a noise-free sensor (same identified design; the identification itself was
//     done with noise and ADC). With the 10-bit sensor, h4 is NOT 30 dB down on three of the five
//     plants (x0.7: -19.1 dB, damping x0.5: -29.7 dB, DC x0.8: -25.1 dB): the redesigned IMC alone
//     leaves only 0.34..0.64 Nm of h4 there, so -30 dB is 0.011..0.020 Nm, while the sensor noise and
//     ADC fed back through the DOB and the IMC put 0.021..0.034 Nm per window of h4 into the true
//     torque with no ripple at all (measured here with the ripple switched off). What is asserted on
//     the 10-bit sensor for h4 instead: the residual is within 1.5x of that ripple-free floor.
// A counter-check: the shipped (nominal-model) design on the x0.7 plant does not reach -30 dB at h2,
// which is what commissioning buys.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <ostream>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/design/design.h"
#include "daemon/ident/ident_report.h"
#include "daemon/sim/sim.h"
#include "tests/support/locked_identification.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::ident;

namespace {

constexpr double kT = 1e-3;

struct TruePlant {
  const char* name;
  const char* model_yaml;      // plant.model section of the true plant
  double wn_scale, zeta_scale, dc_scale;
};

const TruePlant kPlants[] = {
    {"resonance_x0.7", "  model: {resonance_scale: [0.7]}\n", 0.7, 1.0, 1.0},
    {"resonance_x1.3", "  model: {resonance_scale: [1.3]}\n", 1.3, 1.0, 1.0},
    {"damping_x0.5", "  model: {damping_scale: [0.5]}\n", 1.0, 0.5, 1.0},
    {"damping_x2", "  model: {damping_scale: [2.0]}\n", 1.0, 2.0, 1.0},
    {"dc_gain_x0.8", "  model: {num: [3.864e10]}\n", 1.0, 1.0, 0.8},
};

void PrintTo(const TruePlant& p, std::ostream* os) { *os << p.name; }  // NOLINT(readability-identifier-naming): GoogleTest's name

// The true plant's model section applied to `extra` (the rest of a plant: section).
plant::PlantConfig plant_config(const TruePlant& p, const std::string& extra) {
  const std::string yaml = "plant:\n" + extra + p.model_yaml;
  auto root = ConfigNode::load_string(yaml, "commissioning.yaml");
  ConfigNode n(root.raw()["plant"], "commissioning.yaml", "plant");
  return plant::load_plant_config(n);
}

// What the daemon's locked identification does (tests/support/locked_identification.h).
IdentRecord identify_run(const plant::PlantConfig& pc, const ExcitationConfig& ec, double limit_nm) {
  return test::simulate_locked_identification(pc, ec, 7, "sim", limit_nm);
}

enum class Sensor { adc_10bit, ideal };

// quasi_constant.yaml on the true plant with controller `ctl`; DOB-AFC against IMC alone.
// ideal: noise-free sensor without ADC; ripple = false: the plant's ripple switched off.
sim::Summary quasi_constant(const TruePlant& p, const control::ControllerConfig& ctl, Sensor sensor = Sensor::adc_10bit,
                            bool ripple = true) {
  sim::Scenario s = sim::load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/quasi_constant.yaml");
  const plant::PlantConfig truth = plant_config(p, "");
  s.plant.num = truth.num;
  s.plant.den = truth.den;
  s.plant.resonance_scale = truth.resonance_scale;
  s.plant.damping_scale = truth.damping_scale;
  s.controller = ctl;
  s.controller.estimator.counts_per_rev = s.plant.counts_per_rev;
  s.controller.afc.mode = control::AfcMode::dob;
  s.duration_s = 3.0;
  if (sensor == Sensor::ideal) {
    s.plant.noise_std_nm = 0.0;
    s.plant.adc_bits = 0;
  }
  if (!ripple) s.plant_params.push_back({"ripple_scale", 0.0});
  sim::Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  const sim::RunResult a = sim::run(s), base = sim::run(b);
  return sim::summarise(a, base, {2, 4});
}

std::string gains(const control::ControllerConfig& c) {
  std::string g;
  for (const auto& h : c.afc.harmonics) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%sh%d dob %.3g conv %.3g", g.empty() ? "" : ", ", h.order, h.gain_dob,
                  h.gain_conventional);
    g += buf;
  }
  return g;
}

class CommissioningSim : public ::testing::TestWithParam<TruePlant> {};

}  // namespace

TEST_P(CommissioningSim, identify_fit_and_redesign_cancel_h2_by_30dB_in_3_revolutions_and_h4_to_the_sensor_floor) {
  const TruePlant& p = GetParam();

  // 1. identification, defaults of `identify start` (control_server.h IdentifyCommand)
  ExcitationConfig ec;
  ec.kind = ExcitationKind::multisine;
  ec.amplitude_nm = 5.0;
  ec.bias_nm = 2.0;
  ec.f_lo_hz = 2.0;
  ec.f_hi_hz = 250.0;
  ec.samples_per_period = 2000;
  ec.periods = 4;
  ec.settle_periods = 1;
  ec.seed = 1;
  const control::ControllerConfig shipped;
  const IdentRecord rec = identify_run(plant_config(p, "  load: {locked: true}\n"), ec, shipped.torque_limit_nm);

  // 2. fit
  const IdentResult id = identify_from_record(rec, FitOptions{});
  ASSERT_GE(id.fit.modes.size(), 1u);
  const auto nominal_pair = plant::pole_pairs(plant::PlantConfig{}.den).at(0);
  const double wn_true = nominal_pair.wn_rad_s * p.wn_scale;
  const double z_true = nominal_pair.zeta * p.zeta_scale;
  const double dc_true = 4.83e10 / 4.84e10 * p.dc_scale;
  const double wn_err = 100.0 * (id.fit.modes[0].wn_rad_s / wn_true - 1.0);
  const double z_err = 100.0 * (id.fit.modes[0].zeta / z_true - 1.0);
  const double dc_err = 100.0 * (id.fit.dc_gain / dc_true - 1.0);

  // 3. design from the fitted model
  control::DesignRequest req;
  req.plant = id.fit.model;
  req.period_s = kT;
  req.loop_delay_cycles = 1;
  const control::DesignProposal prop = control::design_controller(req);
  EXPECT_TRUE(prop.dob.ok) << p.name << ": " << prop.dob.describe();

  // 4. closed loop on the true plant: 10-bit sensor, noise-free sensor, and the ripple-free floor
  const sim::Summary s = quasi_constant(p, prop.config);
  const sim::Summary si = quasi_constant(p, prop.config, Sensor::ideal);
  const sim::Summary sf = quasi_constant(p, prop.config, Sensor::adc_10bit, false);
  ASSERT_EQ(s.harmonics.size(), 2u);
  ASSERT_EQ(si.harmonics_true.size(), 2u);
  ASSERT_EQ(sf.harmonics_true.size(), 2u);
  const auto& h2 = s.harmonics[0];
  const auto& h4 = s.harmonics[1];
  const auto& h2t = s.harmonics_true[0];
  const auto& h4t = s.harmonics_true[1];
  const auto& h4i = si.harmonics_true[1];
  const double h4_floor = sf.harmonics_true[1].with_afc_nm;

  const auto& c = prop.config;
  std::printf("[measured] commissioning %-15s ident wn1 %.2f (%+.2f %%) zeta1 %.4f (%+.1f %%) dc %.4f (%+.2f %%) | "
              "imc %s wc %.0f n %d, dob %d/%.0f Hz, %s | 10-bit: h2 %.1f dB (true %.1f), h4 sensor %.1f dB (true %.1f, "
              "%.4f -> %.4f Nm, ripple-free floor %.4f Nm), -20 dB after h2 %.2f rev (sensor), h4 %.2f rev (true), "
              "guard events %u | ideal sensor: h2 %.1f dB, h4 %.1f dB (true), -20 dB after h2 %.2f rev, h4 %.2f rev, "
              "guard events %u\n",
              p.name, id.fit.modes[0].wn_rad_s, wn_err, id.fit.modes[0].zeta, z_err, id.fit.dc_gain, dc_err,
              c.imc.design == control::ImcDesign::input_disturbance ? "input_disturbance" : "standard", c.imc.wc_rad_s,
              c.imc.order, c.dob.order, c.dob.cutoff_hz, gains(c).c_str(), h2.reduction_db, h2t.reduction_db,
              h4.reduction_db, h4t.reduction_db, h4t.baseline_nm, h4t.with_afc_nm, h4_floor, h2.convergence_rev,
              h4t.convergence_rev, s.stats.guard_events, si.harmonics[0].reduction_db, h4i.reduction_db,
              si.harmonics[0].convergence_rev, h4i.convergence_rev, si.stats.guard_events);
  for (const auto& n : prop.notes) std::printf("    %s\n", n.c_str());

  // 5. acceptance (NaN convergence = never converged: the comparisons fail)
  // 10-bit sensor: h2 in full, no guard event.
  EXPECT_LE(h2.reduction_db, -30.0) << p.name << ": h2 on the sensor torque";
  EXPECT_LE(h2.convergence_rev, 3.0) << p.name << ": h2 -20 dB (sensor)";
  EXPECT_EQ(s.stats.guard_events, 0u) << p.name;
  EXPECT_TRUE(s.stats.finite) << p.name;
  // 10-bit sensor, h4 (true torque): at the sensor-noise floor, see the file comment for why not -30 dB.
  EXPECT_LE(h4t.with_afc_nm, 1.5 * h4_floor) << p.name << ": h4 residual against the ripple-free floor";
  // Noise-free sensor: h4 (true torque) in full, and h2 still.
  EXPECT_LE(h4i.reduction_db, -30.0) << p.name << ": h4 on the true torque, ideal sensor";
  EXPECT_LE(h4i.convergence_rev, 3.0) << p.name << ": h4 -20 dB (true torque), ideal sensor";
  EXPECT_LE(si.harmonics[0].reduction_db, -30.0) << p.name << ": h2, ideal sensor";
  EXPECT_EQ(si.stats.guard_events, 0u) << p.name << ": ideal sensor";
}

INSTANTIATE_TEST_SUITE_P(FiveTruePlants, CommissioningSim, ::testing::ValuesIn(kPlants),
                         [](const ::testing::TestParamInfo<TruePlant>& i) {
                           std::string n = i.param.name;
                           for (char& ch : n)
                             if (ch == '.') ch = 'p';
                           return n;
                         });

TEST(CommissioningSim, shipped_nominal_design_on_the_x0p7_plant_misses_minus_30dB_at_h2) {
  const sim::Summary s = quasi_constant(kPlants[0], control::ControllerConfig{});
  ASSERT_EQ(s.harmonics.size(), 2u);
  std::printf("[measured] commissioning counter-check: shipped design on %s: h2 %.1f dB (true %.1f), "
              "h4 sensor %.1f dB (true %.1f), -20 dB after h2 %.2f rev, h4 %.2f rev (true), guard events %u\n",
              kPlants[0].name, s.harmonics[0].reduction_db, s.harmonics_true[0].reduction_db, s.harmonics[1].reduction_db,
              s.harmonics_true[1].reduction_db, s.harmonics[0].convergence_rev, s.harmonics_true[1].convergence_rev,
              s.stats.guard_events);
  EXPECT_GT(s.harmonics[0].reduction_db, -30.0);
}
