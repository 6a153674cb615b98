// End to end on the simulated actuator (hdt_plant, output locked, default sensor noise and 10-bit
// ADC): play the excitation in the CAN cycle order, record u and y, estimate the FRF and fit. The
// identified first resonance, its damping and the DC gain are compared with the plant's own
// (perturbed) parameters, which the identification is not told. Also closed loop under the IMC, and
// the refusal when the excitation is far too small for the noise.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include "common/config_node.h"
#include "daemon/control/controller.h"
#include "daemon/design/design_torque_controller.h"
#include "daemon/ident/ident_report.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::ident;

namespace {

constexpr double kT = 1e-3;

plant::PlantConfig plant_from_yaml(const std::string& model_yaml) {
  const std::string yaml = "plant:\n  load: {locked: true}\n" + model_yaml;
  auto root = ConfigNode::load_string(yaml, "ident_sim.yaml");
  ConfigNode p(root.raw()["plant"], "ident_sim.yaml", "plant");
  return plant::load_plant_config(p);
}

// Cycle order of the CAN loop: y_k = sample at SYNC k, u_k computed in cycle k, applied (ZOH) over
// [t_{k+1}, t_{k+2}]: the plant advances over [t_k, t_{k+1}] with u_{k-1}.
IdentRecord run(const plant::PlantConfig& pc, const ExcitationConfig& ec, bool imc, std::uint64_t seed = 7) {
  const Excitation ex = make_excitation(ec, kT);
  plant::Plant pl(pc, seed);
  IdentRecord rec;
  rec.axis = "sim";
  rec.period_s = kT;
  rec.loop_delay_cycles = 1;
  rec.mode = imc ? "imc" : "open_loop";
  rec.excitation = ec;
  rec.lines = ex.lines;
  control::ControllerConfig cc;  // nominal model, AFC off
  cc.period_s = kT;
  control::TorqueController ctl(control::design_torque_controller(cc));
  ctl.set_afc_mode(control::AfcMode::off);
  double u_prev = 0.0;
  const std::size_t n = static_cast<std::size_t>(ec.samples_per_period);
  for (std::size_t i = 0; i < ex.total_samples(); ++i) {
    const plant::PlantOutputs o = pl.sample();
    const double e = ex.table[i % n];
    double u = ec.bias_nm + e;
    bool sat = false;
    if (imc) {
      const auto out = ctl.step({o.sensor_torque_nm, o.theta_m_rad, 0.0, ec.bias_nm + e});
      u = out.u_nm;
      sat = out.saturated;
    }
    rec.excitation_nm.push_back(e);
    rec.u_nm.push_back(u);
    rec.y_nm.push_back(o.sensor_torque_nm);
    rec.saturated.push_back(sat ? 1 : 0);
    pl.advance(u_prev, kT);
    u_prev = u;
  }
  return rec;
}

struct Case {
  const char* name;
  const char* yaml;
  double wn_scale, zeta_scale, dc_scale;
};

const Case kCases[] = {
    {"nominal", "", 1.0, 1.0, 1.0},
    {"resonance_x0.7", "  model: {resonance_scale: [0.7]}\n", 0.7, 1.0, 1.0},
    {"resonance_x1.3", "  model: {resonance_scale: [1.3]}\n", 1.3, 1.0, 1.0},
    {"damping_x0.5", "  model: {damping_scale: [0.5]}\n", 1.0, 0.5, 1.0},
    {"damping_x2", "  model: {damping_scale: [2.0]}\n", 1.0, 2.0, 1.0},
    {"dc_gain_x0.8", "  model: {num: [3.864e10]}\n", 1.0, 1.0, 0.8},
};

struct Errors {
  double wn, zeta, dc;
};

Errors identify_and_compare(const Case& c, const IdentRecord& rec, const char* tag) {
  const auto nominal_pair = plant::pole_pairs(plant::PlantConfig{}.den).at(0);
  const double wn_true = nominal_pair.wn_rad_s * c.wn_scale;
  const double z_true = nominal_pair.zeta * c.zeta_scale;
  const double dc_true = 4.83e10 / 4.84e10 * c.dc_scale;
  const auto t0 = std::chrono::steady_clock::now();
  const IdentResult r = identify_from_record(rec, FitOptions{});
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(r.fit.modes.size(), 1u);
  if (r.fit.modes.empty()) return {1, 1, 1};
  const Errors e{r.fit.modes[0].wn_rad_s / wn_true - 1.0, r.fit.modes[0].zeta / z_true - 1.0,
                 r.fit.dc_gain / dc_true - 1.0};
  std::printf("[measured] sim %-4s %-15s stds: wn1 %.3g zeta1 %.3g dc %.3g%s\n", tag, c.name, r.fit.modes[0].wn_std,
              r.fit.modes[0].zeta_std, r.fit.dc_gain_std,
              r.fit.modes.size() > 1 ? (" wn2 " + std::to_string(r.fit.modes[1].wn_std)).c_str() : "");
  std::printf("[measured] sim %-4s %-15s wn1 %.2f (true %.2f, %+.3f %%)  zeta1 %.4f (true %.4f, %+.2f %%)  "
              "dc %.4f (true %.4f, %+.3f %%)  lines %d/%zu  rms err %.3f  cost/dof %.2f  %s  identify %.0f ms (fit %.0f ms)\n",
              tag, c.name, r.fit.modes[0].wn_rad_s, wn_true, 100 * e.wn, r.fit.modes[0].zeta, z_true, 100 * e.zeta,
              r.fit.dc_gain, dc_true, 100 * e.dc, r.frf.usable_count(), r.frf.lines.size(), r.fit.rms_error,
              r.fit.reduced_cost,
              r.fit.modes.size() > 1 ? ("wn2 " + std::to_string(r.fit.modes[1].wn_rad_s)).c_str() : "",
              1e3 * secs, 1e3 * r.fit_seconds);
  return e;
}

}  // namespace

TEST(IdentSim, excitation_of_the_default_config_lasts_at_most_10_s) {
  const Excitation ex = make_excitation(ExcitationConfig{}, kT);
  EXPECT_LE(ex.duration_s(), 10.0);
  std::printf("[measured] excitation: %zu samples, %.1f s, %zu lines, crest factor %.2f\n", ex.total_samples(),
              ex.duration_s(), ex.lines.size(), ex.crest_factor);
}

TEST(IdentSim, open_loop_identification_of_five_perturbed_plants_and_the_nominal_one) {
  ExcitationConfig ec;  // 5 Nm peak multisine 2..250 Hz, 1 + 4 periods of 2 s
  ec.bias_nm = 10.0;
  for (const Case& c : kCases) {
    const IdentRecord rec = run(plant_from_yaml(c.yaml), ec, false);
    const Errors e = identify_and_compare(c, rec, "open");
    EXPECT_LT(std::fabs(e.wn), 0.03) << c.name;
    EXPECT_LT(std::fabs(e.zeta), 0.25) << c.name;
    EXPECT_LT(std::fabs(e.dc), 0.03) << c.name;
  }
}

TEST(IdentSim, periodic_chirp_excitation_identifies_the_plant_too) {
  ExcitationConfig ec;
  ec.kind = ExcitationKind::chirp;
  ec.bias_nm = 10.0;
  const Case& c = kCases[1];  // resonance x0.7
  const IdentRecord rec = run(plant_from_yaml(c.yaml), ec, false);
  const Errors e = identify_and_compare(c, rec, "chrp");
  EXPECT_LT(std::fabs(e.wn), 0.03);
  EXPECT_LT(std::fabs(e.zeta), 0.25);
  EXPECT_LT(std::fabs(e.dc), 0.03);
}

TEST(IdentSim, closed_loop_under_imc_with_measured_u_identifies_the_plant) {
  // The controller's model is the nominal plant; the actuator is not (first resonance x1.3). The
  // reference is bias + excitation; the FRF uses the u the controller actually sent.
  ExcitationConfig ec;
  ec.bias_nm = 10.0;
  for (const Case& c : {kCases[0], kCases[2]}) {
    const IdentRecord rec = run(plant_from_yaml(c.yaml), ec, true);
    const Errors e = identify_and_compare(c, rec, "imc");
    EXPECT_LT(std::fabs(e.wn), 0.03) << c.name;
    EXPECT_LT(std::fabs(e.zeta), 0.25) << c.name;
    EXPECT_LT(std::fabs(e.dc), 0.03) << c.name;
    // Using the reference instead of the measured u would give Q_im-shaped nonsense: check that
    // the excitation and u really differ in closed loop.
    double diff = 0;
    for (std::size_t i = 0; i < rec.u_nm.size(); ++i) diff = std::max(diff, std::fabs(rec.u_nm[i] - 10.0 - rec.excitation_nm[i]));
    EXPECT_GT(diff, 1.0);
  }
}

TEST(IdentSim, far_too_little_excitation_for_the_noise_is_refused_with_a_message) {
  // Noise 0.05 Nm rms plus a 0.195 Nm ADC step against a 0.005 Nm peak excitation: no line stands
  // out of the noise, estimate_frf refuses.
  ExcitationConfig ec;
  ec.amplitude_nm = 0.005;
  ec.bias_nm = 10.0;
  const IdentRecord rec = run(plant_from_yaml(""), ec, false);
  try {
    const IdentResult r = identify_from_record(rec, FitOptions{});
    FAIL() << "no refusal: " << r.frf.usable_count() << " lines usable\n" << summary_text(r);
  } catch (const IdentError& e) {
    const std::string m = e.what();
    std::printf("[measured] refusal at 0.005 Nm: %s\n", m.c_str());
    EXPECT_NE(m.find("too little excitation for the noise: 0 of 497 lines usable, need 8"), std::string::npos) << m;
  }
}

TEST(IdentSim, excitation_that_lifts_only_the_resonance_out_of_the_noise_is_refused_by_the_fit) {
  // At 0.05 Nm peak only the lines near the first resonance pass the SNR test; a model can be
  // fitted through them but its DC gain or its first resonance is not determined (which one depends
  // on the noise's last bits), and the fit says so.
  ExcitationConfig ec;
  ec.amplitude_nm = 0.05;
  ec.bias_nm = 10.0;
  const IdentRecord rec = run(plant_from_yaml(""), ec, false);
  const Frf frf = estimate_frf(rec);
  EXPECT_GE(frf.usable_count(), 8);
  EXPECT_LT(frf.usable_count(), 60);
  try {
    const IdentResult r = identify_from_record(rec, FitOptions{});
    FAIL() << "no refusal: " << r.frf.usable_count() << " lines usable\n" << summary_text(r);
  } catch (const IdentError& e) {
    const std::string m = e.what();
    std::printf("[measured] refusal at 0.05 Nm: %s\n", m.c_str());
    EXPECT_TRUE(m.find("the data do not determine the DC gain") != std::string::npos ||
                m.find("the data do not determine the first resonance") != std::string::npos)
        << m;
    EXPECT_NE(m.find("too little excitation for the noise"), std::string::npos) << m;
  }
}

TEST(IdentSim, estimate_frf_refuses_a_record_shorter_than_its_metadata) {
  ExcitationConfig ec;
  ec.samples_per_period = 500;
  ec.f_lo_hz = 2;
  ec.f_hi_hz = 100;
  IdentRecord rec = run(plant_from_yaml(""), ec, false);
  rec.u_nm.resize(1800);
  rec.y_nm.resize(1800);
  rec.excitation_nm.resize(1800);
  rec.saturated.resize(1800);
  try {
    estimate_frf(rec);
    FAIL();
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find("1800 samples is too short for its metadata: (1 settle + 4 periods) x 500 = 2500"),
              std::string::npos)
        << e.what();
  }
  // With allow_incomplete, the 2 whole periods after the settle period are used.
  FrfOptions o;
  o.allow_incomplete = true;
  EXPECT_EQ(estimate_frf(rec, o).periods_used, 2);
  rec.stop_reason = "operator stop";
  EXPECT_THROW(estimate_frf(rec), IdentError);
}

TEST(IdentSim, saturated_record_is_refused) {
  ExcitationConfig ec;
  ec.samples_per_period = 500;
  ec.f_hi_hz = 100;
  IdentRecord rec = run(plant_from_yaml(""), ec, false);
  for (std::size_t i = 600; i < 700; ++i) rec.saturated[i] = 1;
  try {
    estimate_frf(rec);
    FAIL();
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find("100 of 2000 analysed samples saturated"), std::string::npos) << e.what();
  }
}
