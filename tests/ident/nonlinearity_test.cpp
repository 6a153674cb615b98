// Identification that reports nonlinearity: the odd random-phase multisine's lines, the distortion
// estimator against a signal with known distortion, and a two-mass actuator simulated here (output
// locked, sensor = spring torque) with a linear and with a hardening (soft near zero) spring, measured
// at several amplitudes; the robust design over the set.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/design/afc_stability.h"
#include "daemon/design/control_yaml.h"
#include "daemon/design/design.h"
#include "daemon/ident/excitation.h"
#include "daemon/ident/ident_report.h"
#include "daemon/ident/nonlinearity.h"

using namespace hdtorque::ident;
namespace control = hdtorque::control;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kT = 1e-3;

ExcitationConfig odd_config(double amplitude_nm) {
  ExcitationConfig c;
  c.kind = ExcitationKind::odd_multisine;
  c.amplitude_nm = amplitude_nm;
  c.bias_nm = 2.0;
  c.f_lo_hz = 2.0;
  c.f_hi_hz = 150.0;
  c.samples_per_period = 2000;
  c.periods = 4;
  c.settle_periods = 1;
  c.seed = 7;
  return c;
}

// 2/N-scaled DFT magnitude of one period at bin k.
double bin_mag(const std::vector<double>& x, int k) {
  const std::size_t n = x.size();
  std::complex<double> s{};
  for (std::size_t i = 0; i < n; ++i)
    s += x[i] * std::polar(1.0, -2.0 * kPi * static_cast<double>((static_cast<std::size_t>(k) * i) % n) /
                                    static_cast<double>(n));
  return 2.0 * std::abs(s) / static_cast<double>(n);
}

// Two-mass actuator with the output locked: J θ'' = u − c θ' − τ(θ), sensor y = τ(θ) + noise,
// τ(θ) = k (θ + θ³ / (3 θc²))  (stiffness k (1 + θ²/θc²): soft near zero, rising with torque;
// hardening = false: τ = k θ). ωn = sqrt(k/J) = 2π · 40 Hz, ζ = 0.1 at small θ, DC gain 1.
// u_i is applied over [(i+1)T, (i+2)T] (the CAN loop's order, loop_delay_cycles 1); RK4, 20 steps per T.
IdentRecord simulate(const ExcitationConfig& ec, bool hardening, double noise_nm, unsigned seed) {
  const Excitation ex = make_excitation(ec, kT);
  IdentRecord rec = start_record(ex, "sim", 1);
  const double k = 1.0, wn = 2.0 * kPi * 40.0, zeta = 0.1;
  const double j = k / (wn * wn), c = 2.0 * zeta * std::sqrt(k * j);
  const double theta_c = 2.0;
  auto tau = [&](double th) { return hardening ? k * (th + th * th * th / (3.0 * theta_c * theta_c)) : k * th; };
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_nm);
  // Start at the static equilibrium of the bias.
  double th = ec.bias_nm / k;
  for (int it = 0; it < 60; ++it) {
    const double d = hardening ? k * (1.0 + th * th / (theta_c * theta_c)) : k;
    th -= (tau(th) - ec.bias_nm) / d;
  }
  double om = 0.0, applied = ec.bias_nm;
  const std::size_t n_total = ex.total_samples(), n_per = ex.table.size();
  const int sub = 20;
  const double h = kT / sub;
  for (std::size_t i = 0; i < n_total; ++i) {
    const double y = tau(th) + noise(rng);
    const double e = ex.table[i % n_per];
    const double u = ec.bias_nm + e;
    rec.excitation_nm.push_back(e);
    rec.u_nm.push_back(u);
    rec.y_nm.push_back(y);
    rec.saturated.push_back(0);
    // Over [iT, (i+1)T] the drive applies the previous cycle's command.
    for (int s = 0; s < sub; ++s) {
      auto f = [&](double a, double b, double& da, double& db) {
        da = b;
        db = (applied - c * b - tau(a)) / j;
      };
      double k1a, k1b, k2a, k2b, k3a, k3b, k4a, k4b;
      f(th, om, k1a, k1b);
      f(th + 0.5 * h * k1a, om + 0.5 * h * k1b, k2a, k2b);
      f(th + 0.5 * h * k2a, om + 0.5 * h * k2b, k3a, k3b);
      f(th + h * k3a, om + h * k3b, k4a, k4b);
      th += h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a);
      om += h / 6.0 * (k1b + 2 * k2b + 2 * k3b + k4b);
    }
    applied = u;
  }
  return rec;
}

FitOptions second_order() {
  FitOptions f;
  f.den_order = 2;
  return f;
}

IdentSet measure(bool hardening, const std::vector<double>& amplitudes) {
  std::vector<IdentRecord> recs;
  std::vector<std::string> names;
  unsigned seed = 11;
  for (double a : amplitudes) {
    recs.push_back(simulate(odd_config(a), hardening, 0.01, seed++));
    names.push_back("A=" + std::to_string(a));
  }
  return identify_set(recs, names, second_order());
}

void print_set(const char* what, const IdentSet& s) {
  std::printf("[measured] %s\n%s", what, set_summary_text(s).c_str());
}

}  // namespace

TEST(IdentNonlinearity, odd_multisine_excites_only_odd_lines_and_skips_one_per_group) {
  const ExcitationConfig c = odd_config(5.0);
  const Excitation e = make_excitation(c, kT);
  ASSERT_FALSE(e.lines.empty());
  const std::set<int> ex(e.lines.begin(), e.lines.end());
  int odd_in_band = 0, skipped = 0;
  for (int k = 4; k <= 300; ++k) {  // the band's bins, 2..150 Hz on 0.5 Hz
    if (k % 2 == 0) {
      EXPECT_EQ(ex.count(k), 0u) << "even bin " << k << " excited";
      continue;
    }
    ++odd_in_band;
    if (!ex.count(k)) ++skipped;
  }
  // 148 odd bins in 37 whole groups of 4: one skipped in each.
  EXPECT_EQ(odd_in_band, 148);
  EXPECT_EQ(skipped, 37);
  // Every whole group of 4 consecutive odd bins has exactly one missing.
  for (int g = 0; g < 37; ++g) {
    int missing = 0;
    for (int j = 0; j < 4; ++j) missing += ex.count(5 + 2 * (4 * g + j)) ? 0 : 1;
    EXPECT_EQ(missing, 1) << "group " << g;
  }
  // The table carries energy only on the excited lines: even and skipped bins are empty.
  double worst_empty = 0.0, least_excited = 1e9;
  for (int k = 1; k < 1000; ++k) {
    const double m = bin_mag(e.table, k);
    if (ex.count(k)) least_excited = std::min(least_excited, m);
    else worst_empty = std::max(worst_empty, m);
  }
  EXPECT_LT(worst_empty, 1e-9 * c.amplitude_nm);
  EXPECT_GT(least_excited, 1e-3 * c.amplitude_nm);
  double pk = 0.0;
  for (double v : e.table) pk = std::max(pk, std::fabs(v));
  EXPECT_NEAR(pk, c.amplitude_nm, 1e-12);
  // Seeded: the same seed gives the same lines, another seed other skipped lines.
  EXPECT_EQ(odd_multisine_lines(c, kT), e.lines);
  ExcitationConfig c2 = c;
  c2.seed = 8;
  EXPECT_NE(odd_multisine_lines(c2, kT), e.lines);
  std::printf("[measured] odd multisine 2-150 Hz: %zu lines, crest factor %.3f\n", e.lines.size(), e.crest_factor);
}

TEST(IdentNonlinearity, odd_multisine_refuses_bad_detection_group_and_max_lines) {
  ExcitationConfig c = odd_config(5.0);
  c.detection_group = 1;
  EXPECT_THROW(make_excitation(c, kT), IdentError);
  try {
    make_excitation(c, kT);
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find("excitation.detection_group"), std::string::npos) << e.what();
  }
  c = odd_config(5.0);
  c.max_lines = 20;
  try {
    make_excitation(c, kT);
    ADD_FAILURE() << "max_lines accepted with odd_multisine";
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find("excitation.max_lines"), std::string::npos) << e.what();
  }
  EXPECT_EQ(parse_excitation_kind("odd_multisine"), ExcitationKind::odd_multisine);
  EXPECT_STREQ(to_string(ExcitationKind::odd_multisine), "odd_multisine");
}

// y = 0.8 e + known tones on one even and one skipped odd bin + white noise of known std: the
// estimator finds the tones' amplitudes on their lines, the noise std of the mean 2σ/sqrt(N M), and
// flags the bands that hold the tones and no others.
TEST(IdentNonlinearity, distortion_estimator_measures_a_known_distortion_level) {
  const ExcitationConfig c = odd_config(5.0);
  const Excitation ex = make_excitation(c, kT);
  IdentRecord rec = start_record(ex, "t", 1);
  const std::set<int> excited(ex.lines.begin(), ex.lines.end());
  int skipped = 0;
  for (int k = 101; k < 200; k += 2)
    if (!excited.count(k)) {
      skipped = k;
      break;
    }
  ASSERT_GT(skipped, 0);
  const int even = 40;  // 20 Hz
  const double a_even = 0.05, a_odd = 0.02, sigma = 0.01;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, sigma);
  const std::size_t n = ex.table.size();
  for (std::size_t i = 0; i < ex.total_samples(); ++i) {
    const double ph = 2.0 * kPi * static_cast<double>(i % n) / static_cast<double>(n);
    const double e = ex.table[i % n];
    rec.excitation_nm.push_back(e);
    rec.u_nm.push_back(e);
    rec.y_nm.push_back(0.8 * e + a_even * std::cos(even * ph + 0.3) + a_odd * std::sin(skipped * ph) + noise(rng));
    rec.saturated.push_back(0);
  }
  const DistortionReport d = estimate_distortion(rec);
  ASSERT_TRUE(d.available) << d.why;
  const double expect_noise = 2.0 * sigma / std::sqrt(static_cast<double>(n) * c.periods);
  double noise_sum = 0.0;
  int noise_n = 0;
  for (const auto& l : d.lines) {
    if (l.bin == even) {
      EXPECT_EQ(l.cls, LineClass::even);
      EXPECT_NEAR(l.level_nm, a_even, 4 * expect_noise);
    } else if (l.bin == skipped) {
      EXPECT_EQ(l.cls, LineClass::odd);
      EXPECT_NEAR(l.level_nm, a_odd, 4 * expect_noise);
    } else if (l.cls != LineClass::excited) {
      noise_sum += l.noise_nm * l.noise_nm;
      ++noise_n;
      EXPECT_LT(l.level_nm, 5 * expect_noise) << "bin " << l.bin;
    }
  }
  const double noise_rms = std::sqrt(noise_sum / noise_n);
  EXPECT_NEAR(noise_rms, expect_noise, 0.15 * expect_noise);
  // Band levels: the tone's band shows it (rms over the band's even lines = a / sqrt(count)), others none.
  int flagged_even = 0, flagged_odd = 0;
  for (const auto& b : d.bands) {
    const double f_even = even * 0.5, f_odd = skipped * 0.5;
    const bool has_even = f_even >= b.f_lo_hz && f_even < b.f_hi_hz;
    const bool has_odd = f_odd >= b.f_lo_hz && f_odd < b.f_hi_hz;
    if (has_even) {
      const double expect = 20.0 * std::log10(std::sqrt(a_even * a_even / b.even) / b.output_nm);
      EXPECT_NEAR(b.even_db, expect, 1.0);
    }
    EXPECT_EQ(b.even_detected, has_even) << b.f_lo_hz << ".." << b.f_hi_hz << " Hz even " << b.even_db << " noise "
                                         << b.noise_db;
    EXPECT_EQ(b.odd_detected, has_odd) << b.f_lo_hz << ".." << b.f_hi_hz << " Hz odd " << b.odd_db << " noise "
                                       << b.noise_db;
    flagged_even += b.even_detected;
    flagged_odd += b.odd_detected;
  }
  EXPECT_EQ(flagged_even, 1);
  EXPECT_EQ(flagged_odd, 1);
  EXPECT_TRUE(d.detected());
  // The warning names the band and the level.
  const auto w = distortion_warnings(d, -60.0);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NE(w[0].find("even-order distortion"), std::string::npos) << w[0];
  EXPECT_NE(w[0].find(" Hz"), std::string::npos) << w[0];
  EXPECT_TRUE(distortion_warnings(d, 0.0).empty());
  std::printf("[measured] known tones: noise of the mean %.3g Nm (expected %.3g)\n", noise_rms, expect_noise);
}

TEST(IdentNonlinearity, linear_plant_shows_no_distortion_and_amplitudes_agree) {
  const IdentSet s = measure(false, {1.0, 3.0});
  print_set("linear two-mass plant, 1 and 3 Nm", s);
  ASSERT_EQ(s.runs.size(), 2u);
  for (const auto& r : s.runs) {
    ASSERT_TRUE(r.distortion.available);
    EXPECT_FALSE(r.distortion.detected()) << summary_text(r);
    ASSERT_EQ(r.fit.modes.size(), 1u);
    EXPECT_NEAR(r.fit.modes[0].wn_rad_s, 2 * kPi * 40.0, 0.01 * 2 * kPi * 40.0);
    EXPECT_NEAR(r.fit.dc_gain, 1.0, 0.01);
  }
  ASSERT_TRUE(s.has_wn1);
  EXPECT_FALSE(s.wn1.significant) << s.wn1.rel;
  EXPECT_FALSE(s.dc_gain.significant) << s.dc_gain.rel;
  EXPECT_LT(s.wn1.rel, 0.005);
  EXPECT_TRUE(set_warnings(s).empty());
  const std::string json = set_json(s);
  EXPECT_NE(json.find("\"detected\": false"), std::string::npos);
  EXPECT_EQ(json.find("\"detected\": true"), std::string::npos);
}

TEST(IdentNonlinearity, hardening_spring_shows_distortion_and_the_resonance_moving_with_amplitude) {
  const IdentSet s = measure(true, {0.5, 2.0, 4.0});
  print_set("hardening two-mass plant, 0.5 / 2 / 4 Nm", s);
  ASSERT_EQ(s.runs.size(), 3u);
  EXPECT_EQ(s.nominal, 1u);
  EXPECT_DOUBLE_EQ(s.runs[s.nominal].amplitude_nm, 2.0);
  // The largest amplitude shows odd distortion above the noise (a cubic spring), and on the bias
  // even distortion too.
  const DistortionReport& big = s.runs.back().distortion;
  ASSERT_TRUE(big.available);
  EXPECT_TRUE(big.detected());
  bool odd = false, even = false;
  for (const auto& b : big.bands) {
    odd = odd || b.odd_detected;
    even = even || b.even_detected;
  }
  EXPECT_TRUE(odd);
  EXPECT_TRUE(even);
  // The resonance moves with amplitude (stiffer at larger torque swings), significantly.
  ASSERT_TRUE(s.has_wn1);
  EXPECT_TRUE(s.wn1.significant);
  ASSERT_EQ(s.runs.front().fit.modes.size(), 1u);
  ASSERT_EQ(s.runs.back().fit.modes.size(), 1u);
  EXPECT_GT(s.runs.back().fit.modes[0].wn_rad_s, s.runs.front().fit.modes[0].wn_rad_s * 1.01);
  EXPECT_GT(s.wn1.rel, 0.01);
  // Warnings: the distortion (band and level) and the moving resonance.
  const auto w = set_warnings(s);
  bool names_band = false, names_wn = false;
  for (const auto& x : w) {
    names_band = names_band || (x.find("distortion") != std::string::npos && x.find(" Hz") != std::string::npos &&
                                x.find(" dB") != std::string::npos);
    names_wn = names_wn || x.find("first resonance moves") != std::string::npos;
  }
  EXPECT_TRUE(names_band);
  EXPECT_TRUE(names_wn);
  const std::string yaml = set_result_yaml(s);
  EXPECT_NE(yaml.find("amplitude_set:"), std::string::npos);
  EXPECT_NE(yaml.find("wn1_spread: {"), std::string::npos);
  EXPECT_NE(yaml.find("# WARNING: "), std::string::npos);
  const std::string json = set_json(s);
  EXPECT_NE(json.find("\"significant\": true"), std::string::npos);
}

// The robust design checks the AFC on every model of the set: with models whose first resonance is
// 0.7 / 1 / 1.3 times the nominal, the gains that pass on each one are kept and the note says so.
TEST(IdentNonlinearity, robust_design_passes_the_afc_check_on_every_model_of_the_set) {
  control::DesignRequest req;
  // The simulated actuator's nominal structure: two modes (a 4th-order model).
  const double w1 = 2 * kPi * 60, z1 = 0.08, w2 = 2 * kPi * 400, z2 = 0.3;
  req.plant.den = {1.0, 2 * z1 * w1 + 2 * z2 * w2, w1 * w1 + w2 * w2 + 4 * z1 * z2 * w1 * w2,
                   2 * z1 * w1 * w2 * w2 + 2 * z2 * w2 * w1 * w1, w1 * w1 * w2 * w2};
  req.plant.num = {w1 * w1 * w2 * w2};
  req.check.speeds = 16;  // of 60 by default: the same range, fewer points (test time)
  std::vector<control::ContinuousTf> models{control::perturb_mode(req.plant, 0, 0.7, 1.0), req.plant,
                                            control::perturb_mode(req.plant, 0, 1.3, 1.0)};
  const RobustDesign rd = design_for_models(req, models, {"x0.7", "x1", "x1.3"});
  EXPECT_TRUE(rd.ok);
  ASSERT_EQ(rd.notes.size(), 2u);
  EXPECT_NE(rd.notes[0].find("robust over 3 identified models"), std::string::npos) << rd.notes[0];
  EXPECT_NE(rd.notes[0].find("passes for every one"), std::string::npos) << rd.notes[0];
  for (const auto& m : models)
    for (control::AfcMode md : {control::AfcMode::dob, control::AfcMode::conventional})
      EXPECT_TRUE(control::check_afc_stability(rd.proposal.config, md, &m).ok) << control::to_string(md);
  // The nominal design alone (not robust) is what this improves on when it fails on a model.
  const control::DesignProposal nominal = control::design_controller(req);
  int nominal_fails = 0;
  for (const auto& m : models)
    for (control::AfcMode md : {control::AfcMode::dob, control::AfcMode::conventional})
      nominal_fails += control::check_afc_stability(nominal.config, md, &m).ok ? 0 : 1;
  EXPECT_GT(nominal_fails, 0);
  std::printf("[measured] robust design: %s; %s; the nominal design fails %d of 6 checks\n", rd.notes[0].c_str(),
              rd.notes[1].c_str(), nominal_fails);
}

namespace {
// The proposed `controller:` section of a result, loaded as the daemon would.
control::ControllerConfig proposed(const std::string& yaml) {
  const std::size_t at = yaml.find(kControllerMarker);
  if (at == std::string::npos) throw std::runtime_error("no proposal in:\n" + yaml);
  hdtorque::ConfigNode root = hdtorque::ConfigNode::load_string(yaml.substr(at), "proposal.yaml");
  hdtorque::ConfigNode c = root.child("controller");
  return control::load_controller_config(c, 1e-3);
}
}  // namespace

// A set with warnings (the hardening spring) gets the notch-quality cap in its proposal; the linear
// plant's does not.
TEST(IdentNonlinearity, a_nonlinear_set_proposes_the_notch_quality_cap_and_a_linear_one_does_not) {
  const IdentSet hard = measure(true, {0.5, 2.0, 4.0});
  ASSERT_FALSE(set_warnings(hard).empty());
  const std::string y = set_result_yaml(hard);
  EXPECT_NE(y.find("# design: afc.min_notch_q 3 (the identification warns of a nonlinear plant"), std::string::npos) << y;
  EXPECT_EQ(proposed(y).afc.min_notch_q, 3.0) << y;
  DesignContext off;
  off.nonlinear_notch_q = 0.0;
  EXPECT_EQ(proposed(set_result_yaml(hard, off)).afc.min_notch_q, 0.0);
  const IdentSet lin = measure(false, {1.0, 3.0});
  ASSERT_TRUE(set_warnings(lin).empty());
  const std::string yl = set_result_yaml(lin);
  EXPECT_EQ(yl.find("min_notch_q"), std::string::npos) << yl;
  EXPECT_EQ(proposed(yl).afc.min_notch_q, 0.0);
}

// --resonance-band: the gains must pass on the first resonance scaled across the band too. On the
// linear set the proposal without a band fails the check on the model at the band's top; with it, it
// passes there, and the note names the added models.
TEST(IdentNonlinearity, the_resonance_band_makes_the_gains_pass_on_a_stiffer_gear) {
  const IdentSet lin = measure(false, {1.0, 3.0});
  const control::ContinuousTf stiff = control::perturb_mode(lin.runs[lin.nominal].fit.model, 0, 1.3, 1.0);
  const control::ControllerConfig plain = proposed(set_result_yaml(lin));
  DesignContext band;
  ASSERT_EQ(parse_resonance_band("1,1.3", band), "");
  const std::string y = set_result_yaml(lin, band);
  const control::ControllerConfig banded = proposed(y);
  EXPECT_NE(y.find("with the first resonance x1.3"), std::string::npos) << y;
  EXPECT_NE(y.find("passes for every one"), std::string::npos) << y;
  EXPECT_FALSE(control::check_afc_stability(plain, control::AfcMode::dob, &stiff).ok &&
               control::check_afc_stability(plain, control::AfcMode::conventional, &stiff).ok)
      << "the band's top is not a harder plant for this design: the test proves nothing";
  EXPECT_TRUE(control::check_afc_stability(banded, control::AfcMode::dob, &stiff).ok);
  EXPECT_TRUE(control::check_afc_stability(banded, control::AfcMode::conventional, &stiff).ok);
  std::printf("[measured] resonance band 1..1.3: h2 gain_dob %.1f -> %.1f, gain_conventional %.2f -> %.2f\n",
              plain.afc.harmonics[0].gain_dob, banded.afc.harmonics[0].gain_dob,
              plain.afc.harmonics[0].gain_conventional, banded.afc.harmonics[0].gain_conventional);
}

TEST(IdentNonlinearity, a_resonance_band_that_is_not_lo_1_hi_is_refused_by_name) {
  for (const char* bad : {"1.2,1", "0.9", "0.4,1", "1,2.5", "a,1", "1,", ",1.2", "1,1.2x"}) {
    DesignContext d;
    const std::string why = parse_resonance_band(bad, d);
    EXPECT_NE(why.find(std::string("'") + bad + "'"), std::string::npos) << bad << ": " << why;
    EXPECT_EQ(d.resonance_band_hi, 1.0) << bad;
  }
  DesignContext d;
  EXPECT_EQ(parse_resonance_band("0.9,1.25", d), "");
  EXPECT_EQ(d.resonance_band_lo, 0.9);
  EXPECT_EQ(d.resonance_band_hi, 1.25);
}
