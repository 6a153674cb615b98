// The DOB-AFC's switch-on (afc.h: seed_from_dob, switch_on_ramp_s) on the simulated actuator
// (hdt_sim, quasi_constant.yaml, 1 ms with the CAN delay): the AFC is off for the first
// revolutions and switched on by the controller at a fixed motor revolution
// (afc.switch_on_revolution), against IMC alone on the same seed. On the true torque (the 4th
// harmonic's −20 dB line is at the 10-bit ADC's per-window noise floor on the sensor):
//  - rise: each harmonic's level around every half revolution whose span ends after the switch-on
//    (local_levels: one revolution, triangular weight) against the same run's level before the
//    switch-on (the mean of the spans from revolution 1 that end before it); for information also
//    the one-harmonic fit per half revolution (ripple_metrics.h) against IMC alone;
//  - convergence: the revolutions from the switch-on until every later half-revolution window
//    (joint fit of both harmonics) is below −20 dB of IMC alone.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "daemon/control/afc.h"
#include "daemon/design/design.h"
#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::sim;

namespace {

Scenario quasi_constant(double speed_rps, double switch_rev, double duration_s) {
  Scenario s = load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/quasi_constant.yaml");
  s.plant.initial_speed_rps = speed_rps;
  s.duration_s = duration_s;
  s.controller.afc.mode = control::AfcMode::off;
  s.controller.afc.switch_on_revolution = switch_rev;
  s.controller.afc.switch_on_mode = control::AfcMode::dob;
  return s;
}

// Half-revolution windows of e = y_true − r fitted jointly onto 1, cos/sin 2θm, cos/sin 4θm (least
// squares, normal equations by Gaussian elimination): amplitude per harmonic. Unlike fitting one
// harmonic at a time (ripple_metrics.h), a change of the 2nd harmonic's amplitude inside a window
// does not leak into the 4th's.
struct JointWindow {
  double rev_start = 0.0, rev_end = 0.0;
  double amp[2] = {0.0, 0.0};
};

std::vector<JointWindow> joint_windows(const Trace& tr) {
  std::vector<JointWindow> out;
  const double th0 = tr.theta_true_rad.front();
  std::size_t k = 0;
  const std::size_t n = tr.t_s.size();
  for (int w = 0;; ++w) {
    double m[5][6] = {};
    std::size_t cnt = 0;
    for (; k < n; ++k) {
      const double th = tr.theta_true_rad[k] - th0;
      if (th >= (w + 1) * M_PI) break;
      const double e = tr.y_true_nm[k] - tr.r_nm[k];
      const double f[5] = {1.0, std::cos(2 * th), std::sin(2 * th), std::cos(4 * th), std::sin(4 * th)};
      for (int i = 0; i < 5; ++i) {
        for (int j = 0; j < 5; ++j) m[i][j] += f[i] * f[j];
        m[i][5] += f[i] * e;
      }
      ++cnt;
    }
    if (k >= n) break;
    if (cnt < 16) continue;
    for (int c = 0; c < 5; ++c)
      for (int r = c + 1; r < 5; ++r) {
        const double q = m[r][c] / m[c][c];
        for (int j = c; j < 6; ++j) m[r][j] -= q * m[c][j];
      }
    double x[5];
    for (int r = 4; r >= 0; --r) {
      double v = m[r][5];
      for (int j = r + 1; j < 5; ++j) v -= m[r][j] * x[j];
      x[r] = v / m[r][r];
    }
    out.push_back({0.5 * w, 0.5 * (w + 1), {std::hypot(x[1], x[2]), std::hypot(x[3], x[4])}});
  }
  return out;
}

// The level of harmonic h around each half revolution: e = y_true − r demodulated by e^{−jhθm} and
// averaged with a triangular weight over one motor revolution centred on the half revolution
// (rev_start..rev_end is the span). The triangle (two half-revolution boxcars in series) has a
// double zero at every multiple of 2 per revolution away from h: the other harmonic, e's slowly
// varying part and h's own image leak nothing even while their amplitude changes linearly across
// the span. A faster change still shows: the 2nd harmonic's 4.1 Nm switched off by a 36 ms raised
// cosine reads up to 0.39 Nm at h4 (0.13 Nm for 80 ms, 0.066 Nm for 120 ms; the half-revolution
// fits read 0.87 Nm for a step and 0.47 Nm for 120 ms): the spectrum of a sinusoid switched
// off in a fraction of a revolution reaches the next harmonic, whatever the metric.
struct LocalLevel {
  double rev_start = 0.0, rev_end = 0.0;
  double amp = 0.0;
};

std::vector<LocalLevel> local_levels(const Trace& tr, int h) {
  std::vector<LocalLevel> out;
  const double th0 = tr.theta_true_rad.front();
  const std::size_t n = tr.t_s.size();
  const double last_rev = (tr.theta_true_rad.back() - th0) / (2.0 * M_PI);
  std::size_t k0 = 0;
  for (int w = 0;; ++w) {
    const double c = 0.5 * w + 0.25, lo = c - 0.5, hi = c + 0.5;
    if (hi > last_rev) break;
    if (lo < 0.0) continue;
    while (k0 < n && (tr.theta_true_rad[k0] - th0) / (2.0 * M_PI) < lo) ++k0;
    double re = 0.0, im = 0.0, sw = 0.0;
    for (std::size_t k = k0; k < n; ++k) {
      const double rev = (tr.theta_true_rad[k] - th0) / (2.0 * M_PI);
      if (rev >= hi) break;
      const double wt = 1.0 - std::abs(rev - c) / 0.5;
      const double e = tr.y_true_nm[k] - tr.r_nm[k];
      const double th = h * (tr.theta_true_rad[k] - th0);
      re += wt * e * std::cos(th);
      im += wt * e * std::sin(th);
      sw += wt;
    }
    out.push_back({lo, hi, 2.0 * std::hypot(re, im) / sw});
  }
  return out;
}

struct SwitchOn {
  std::vector<double> rise_db;       // per harmonic: worst local level after the switch-on vs before it
  std::vector<double> rise_single_db;  // worst one-harmonic fit per half revolution vs IMC alone (information)
  std::vector<double> converge_rev;  // per harmonic: revolutions after the switch-on to -20 dB for good (NaN: never)
  std::vector<double> end_db;        // per harmonic: sensor, last quarter of the windows vs IMC alone
  std::uint32_t guard_events = 0;
};

SwitchOn measure(const Scenario& s, const RunResult& base) {
  const RunResult a = run(s);
  SwitchOn out;
  out.guard_events = a.stats.guard_events;
  const double sw = s.controller.afc.switch_on_revolution;
  const auto ja = joint_windows(a.trace), jb = joint_windows(base.trace);
  for (int hi = 0; hi < 2; ++hi) {
    const int h = hi == 0 ? 2 : 4;
    // IMC alone's level at window i: the mean over i ± 2 (as compare_ripple smooths its baseline).
    const std::size_t nj = std::min(ja.size(), jb.size());
    auto jlevel = [&](std::size_t i) {
      double sum = 0.0;
      int c = 0;
      for (std::size_t j = i >= 2 ? i - 2 : 0; j < std::min(nj, i + 3); ++j, ++c) sum += jb[j].amp[hi];
      return sum / c;
    };
    double conv = std::nan("");
    std::size_t first = nj;
    for (std::size_t i = nj; i-- > 0;) {
      if (ja[i].rev_end <= sw || ja[i].amp[hi] > 0.1 * jlevel(i)) break;
      first = i;
    }
    if (first < nj) conv = std::max(0.0, ja[first].rev_start - sw);
    const auto wa = windows(a.trace, h, true), wb = windows(base.trace, h, true);
    const std::size_t n = std::min(wa.size(), wb.size());
    auto level = [&](std::size_t i) { return control::mean_amplitude(wb, i >= 2 ? i - 2 : 0, std::min(n, i + 3)); };
    double rise1 = -1e9;
    for (std::size_t i = 0; i < n; ++i)
      if (wa[i].rev_end > sw) rise1 = std::max(rise1, 20.0 * std::log10(wa[i].amplitude_nm / level(i)));
    const auto sa = windows(a.trace, h), sb = windows(base.trace, h);
    const std::size_t ns = std::min(sa.size(), sb.size());
    out.end_db.push_back(20.0 * std::log10(control::mean_amplitude(sa, ns - ns / 4, ns) / control::mean_amplitude(sb, ns - ns / 4, ns)));
    out.rise_single_db.push_back(rise1);
    const auto la = local_levels(a.trace, h);
    double pre = 0.0, rise = -1e9;
    int npre = 0;
    for (const LocalLevel& l : la)
      if (l.rev_start >= 1.0 && l.rev_end <= sw) {
        pre += l.amp;
        ++npre;
      }
    pre /= std::max(npre, 1);
    for (const LocalLevel& l : la)
      if (l.rev_end > sw) rise = std::max(rise, 20.0 * std::log10(l.amp / pre));
    out.rise_db.push_back(rise);
    out.converge_rev.push_back(conv);
  }
  return out;
}

}  // namespace

namespace {

struct Sweep {
  double worst_rise_db = -1e9;    // over both harmonics and every switch-on angle
  double worst_rise_single_db = -1e9;
  double worst_h2_rev = 0.0;      // slowest -20 dB of the 2nd harmonic (inf: one never)
  double worst_h4_rev = 0.0;
  std::uint32_t guard_events = 0;
};

using PlantEdit = void (*)(plant::PlantConfig&);

Sweep sweep(double rps, bool seed, PlantEdit plant = nullptr, const char* label = "",
            const control::ControllerConfig* ctl = nullptr) {
  const double dur = 14.0 / rps;  // 14 revolutions, the switch-on within the 4th
  auto at = [&](double sw) {
    Scenario s = quasi_constant(rps, sw, dur);
    if (ctl) {
      const control::AfcConfig keep = s.controller.afc;
      s.controller = *ctl;
      s.controller.afc.mode = control::AfcMode::off;
      s.controller.afc.switch_on_revolution = keep.switch_on_revolution;
      s.controller.afc.switch_on_mode = keep.switch_on_mode;
    }
    return s;
  };
  Scenario b = at(0.0);
  if (plant) plant(b.plant);
  const RunResult base = run(b);
  Sweep out;
  for (int j = 0; j < 20; ++j) {
    const double sw = 3.0 + j / 20.0;
    Scenario s = at(sw);
    if (plant) plant(s.plant);
    s.controller.afc.seed_from_dob = seed;
    const SwitchOn r = measure(s, base);
    std::printf("%s%s %5.1f rps, switch-on at %.2f rev: rise h2 %+.2f h4 %+.2f dB (half-revolution fit vs IMC alone "
                "%+.2f %+.2f), -20 dB after h2 %.2f h4 %.2f rev, end h2 %.1f h4 %.1f dB, guard %u\n",
                label, seed ? "seeded   " : "from zero", rps, sw, r.rise_db[0], r.rise_db[1], r.rise_single_db[0],
                r.rise_single_db[1], r.converge_rev[0], r.converge_rev[1], r.end_db[0], r.end_db[1], r.guard_events);
    out.worst_rise_db = std::max({out.worst_rise_db, r.rise_db[0], r.rise_db[1]});
    out.worst_rise_single_db = std::max({out.worst_rise_single_db, r.rise_single_db[0], r.rise_single_db[1]});
    auto rev = [](double v) { return std::isnan(v) ? std::numeric_limits<double>::infinity() : v; };
    out.worst_h2_rev = std::max(out.worst_h2_rev, rev(r.converge_rev[0]));
    out.worst_h4_rev = std::max(out.worst_h4_rev, rev(r.converge_rev[1]));
    out.guard_events += r.guard_events;
  }
  std::printf("%s%s %5.1f rps: worst rise %+.2f dB (half-revolution fit vs IMC alone %+.2f), slowest -20 dB h2 %.2f "
              "h4 %.2f rev, guard events %u\n",
              label, seed ? "seeded   " : "from zero", rps, out.worst_rise_db, out.worst_rise_single_db, out.worst_h2_rev,
              out.worst_h4_rev, out.guard_events);
  return out;
}

}  // namespace

// 20 switch-on angles (3.00, 3.05, ... 3.95 revolutions) at 2.85, 5.7, 11.4 and 17.1 rps (at 17.1
// the 2nd harmonic, 34.2 Hz, sits on the mode the standard IMC leaves, 32.5 Hz): the switch-on
// from the DOB's estimate against the paper's switch-on from zero, same law otherwise. No harmonic
// rises 1 dB above its level before the switch-on; the 2nd harmonic is 20 dB below IMC alone for
// good within one revolution up to 11.4 rps (at 17.1: the mode's decay, 72 ms, sets it), sooner
// than from zero; no guard event.
TEST(AfcSwitchOn, seeded_switch_on_rises_under_1dB_and_reaches_minus_20dB_at_h2_within_a_revolution_over_20_angles) {
  struct Case {
    double rps, h2_rev;
  };
  for (const Case c : {Case{2.85, 1.0}, Case{5.7, 1.0}, Case{11.4, 1.0}, Case{17.1, 3.0}}) {
    const Sweep old = sweep(c.rps, false), neu = sweep(c.rps, true);
    EXPECT_LE(neu.worst_rise_db, 1.0) << c.rps << " rps";
    EXPECT_LE(neu.worst_h2_rev, c.h2_rev) << c.rps << " rps";
    EXPECT_LT(neu.worst_h2_rev, old.worst_h2_rev) << c.rps << " rps";
    EXPECT_LT(neu.worst_rise_db, old.worst_rise_db) << c.rps << " rps";
    EXPECT_EQ(neu.guard_events, 0u) << c.rps << " rps";
  }
}

// The plants of the identification scenarios (config/scenarios/ident_*.yaml) after commissioning:
// the controller designed (design.h) for the model of each (input-disturbance IMC: no mode left to
// shape around), and run on it at 11.4 rps, 20 switch-on angles. The seeded switch-on trips no
// guard (neither does the switch-on from zero) and its 2nd harmonic reaches -20 dB within 1.1
// revolutions, sooner than from zero.
TEST(AfcSwitchOn, after_commissioning_on_the_identification_plants_seeded_is_faster_at_h2_and_trips_no_guard) {
  using control::ContinuousTf;
  const ContinuousTf nominal = control::paper_plant_model();
  ContinuousTf dc = nominal;
  for (double& v : dc.num) v *= 0.8;
  struct Case {
    const char* label;
    ContinuousTf model;
    PlantEdit edit;
  };
  const Case cases[] = {
      {"resonance x0.7: ", control::perturb_mode(nominal, 0, 0.7, 1.0), [](plant::PlantConfig& p) { p.resonance_scale = {0.7, 1.0}; }},
      {"resonance x1.3: ", control::perturb_mode(nominal, 0, 1.3, 1.0), [](plant::PlantConfig& p) { p.resonance_scale = {1.3, 1.0}; }},
      {"damping x0.5:   ", control::perturb_mode(nominal, 0, 1.0, 0.5), [](plant::PlantConfig& p) { p.damping_scale = {0.5, 1.0}; }},
      {"damping x2:     ", control::perturb_mode(nominal, 0, 1.0, 2.0), [](plant::PlantConfig& p) { p.damping_scale = {2.0, 1.0}; }},
      {"DC gain x0.8:   ", dc, [](plant::PlantConfig& p) { for (double& v : p.num) v *= 0.8; }},
  };
  for (const Case& c : cases) {
    control::DesignRequest req;
    req.plant = c.model;
    const control::DesignProposal prop = control::design_controller(req);
    const Sweep old = sweep(11.4, false, c.edit, c.label, &prop.config), neu = sweep(11.4, true, c.edit, c.label, &prop.config);
    EXPECT_EQ(old.guard_events, 0u) << c.label;
    EXPECT_EQ(neu.guard_events, 0u) << c.label;
    EXPECT_LT(neu.worst_h2_rev, old.worst_h2_rev) << c.label;
    EXPECT_LE(neu.worst_h2_rev, 1.1) << c.label;
    EXPECT_LE(neu.worst_rise_db, 1.0) << c.label;
  }
}

TEST(AfcSwitchOn, switch_on_revolution_switches_the_afc_on_at_that_angle_once_and_never_in_a_hold) {
  control::ControllerConfig c;
  c.afc.mode = control::AfcMode::off;
  c.afc.switch_on_revolution = 2.5;
  c.afc.switch_on_mode = control::AfcMode::dob;
  const double w = 2.0 * M_PI * 10.0;  // 10 rps: 100 cycles per revolution
  control::TorqueController held(control::design_torque_controller(c)), ctl(control::design_torque_controller(c));
  int on_at = -1;
  for (int k = 0; k < 400; ++k) {
    control::ControllerInput in;
    in.theta_m_rad = 1.0 + w * 1e-3 * k;  // from 1 rad: counted from the first step's angle
    in.omega_m_rad_s = w;
    (void)ctl.step(in);
    if (on_at < 0 && ctl.afc_mode() != control::AfcMode::off) on_at = k;
    if (k == 300) ctl.set_afc_mode(control::AfcMode::off);  // off again: it stays off
    in.hold_adaptation = true;
    (void)held.step(in);
  }
  EXPECT_NEAR(on_at, 250, 1);  // 2.5 revolutions of 100 cycles (rounding of the angle)
  EXPECT_EQ(ctl.afc_mode(), control::AfcMode::off);
  EXPECT_EQ(held.afc_mode(), control::AfcMode::off);
}

namespace {

// The AFC's tables for a loop with G = 1 at every frequency (no phase advance, the seed is Ξ
// itself): for tests of the AFC alone.
control::Afc::Tables unit_loop_tables(double T) {
  control::Afc::Tables tab;
  tab.w_max_rad_s = M_PI / T;
  tab.dob.assign(control::Afc::kPhaseTable, {1.0, 0.0});
  tab.conventional.assign(control::Afc::kPhaseTable, {1.0, 0.0});
  tab.dob_response.assign(control::Afc::kPhaseTable, {1.0, 0.0});
  return tab;
}

}  // namespace

// The revolution fit that seeds the switch-on, alone: ξ = 1.5 cos 2θ plus noise whose spectrum
// rises with frequency as the sensor noise does through Q_do P^-1 (the second difference of white
// noise, std 2.45 Nm), 20 noise draws at 11.9 rps with G = 1. The seed X_2 = Ξ_2 must come out
// within 1.5 % rms of 1.5 Nm: a window with hard edges lets the noise leak in (about 3 % rms), the
// raised-cosine weight keeps it near the in-band floor (about 0.5 %).
TEST(AfcSwitchOn, revolution_fit_of_xi_rejects_high_frequency_noise_in_the_seed) {
  const double T = 1e-3, om = 74.6, A = 1.5;
  control::AfcConfig cfg;
  cfg.mode = control::AfcMode::off;
  cfg.seed_from_dob = true;
  cfg.harmonics = {{2, 100.0, 3.5}};
  control::Afc::Tables tab = unit_loop_tables(T);
  std::mt19937 gen(7);
  std::normal_distribution<double> white(0.0, 1.0);
  double sum_sq = 0.0;
  const int draws = 20;
  for (int d = 0; d < draws; ++d) {
    control::Afc afc(cfg, T, 1.0, tab);
    double w1 = white(gen), w2 = white(gen);
    // Two and a half revolutions: the fit of the second one is the last complete one.
    for (int k = 0; k < 210; ++k) {
      const double th = 0.3 + 0.37 * d + om * T * k;
      const double w0 = white(gen);
      afc.step(A * std::cos(2.0 * th) + (w0 - 2.0 * w1 + w2), 0.0, th, om);
      w2 = w1;
      w1 = w0;
    }
    afc.set_mode(control::AfcMode::dob);
    const control::AfcHarmonicState& h = afc.harmonic(0);
    ASSERT_EQ(h.seeds, 1u) << "draw " << d;
    const double err = std::hypot(h.seed_a_nm - A, h.seed_b_nm) / A;
    sum_sq += err * err;
  }
  const double rms = std::sqrt(sum_sq / draws);
  std::printf("revolution fit: seed error %.2f %% rms over %d draws\n", 100.0 * rms, draws);
  EXPECT_LT(rms, 0.015);
}

// The seed's envelope around a lightly damped mode (afc.h, "(shaping)"), alone: the mode of
// damped frequency 204 rad/s and decay 14 /s (the nominal plant's), the 2nd harmonic at 11.4 rps.
// The phasor X(k) the AFC applies during the envelope drives that mode as the phasor's response
// sees it, z' = p z + X with p = −σ + j(ωd − hωm) (integrated exactly over each cycle); once the
// envelope is complete, z must sit at its final value −X_seed/p with no free oscillation left.
// The same envelope without its derivative term (one raised cosine of the same length) leaves one
// of about half the final value.
TEST(AfcSwitchOn, the_seed_envelope_leaves_the_mode_without_a_free_oscillation) {
  const double T = 1e-3, om = 2.0 * M_PI * 11.4, A = 1.5, wd = 204.0, sigma = 14.0;
  control::AfcConfig cfg;
  cfg.mode = control::AfcMode::off;
  cfg.harmonics = {{2, 100.0, 3.5}};
  control::Afc::Tables tab = unit_loop_tables(T);
  tab.mode_w_rad_s = wd;
  tab.mode_decay_per_s = sigma;
  control::Afc afc(cfg, T, 1.0, tab);
  double th = 0.4;
  for (int k = 0; k < 220; ++k, th += om * T) afc.step(A * std::cos(2.0 * th), 0.0, th, om);
  afc.set_mode(control::AfcMode::dob);
  const control::AfcHarmonicState& h = afc.harmonic(0);
  ASSERT_EQ(h.seeds, 1u);
  const std::complex<double> seed(h.seed_a_nm, -h.seed_b_nm);
  const std::uint32_t n = h.ramp_left;
  const std::complex<double> p(-sigma, wd - 2.0 * om);
  // L = max(4π / (h ωm + ωd), π / |p|) = 50 ms here.
  EXPECT_EQ(n, static_cast<std::uint32_t>(std::lround(std::max(4.0 * M_PI / (2.0 * om + wd), M_PI / std::abs(p)) / T)));
  std::vector<std::complex<double>> x;
  for (std::uint32_t k = 0; k < n; ++k, th += om * T) {
    afc.step(0.0, 0.0, th, om);
    x.emplace_back(h.a_nm, -h.b_nm);
    EXPECT_LE(std::abs(x.back()), 1.5 * std::abs(seed)) << "cycle " << k;
  }
  EXPECT_EQ(h.ramp_left, 0u);
  EXPECT_NEAR(std::abs(x.back() - seed), 0.0, 1e-9);
  EXPECT_LT(std::abs(x.front()), 0.2 * std::abs(seed));
  const std::complex<double> ep = std::exp(p * T), bp = (ep - 1.0) / p;
  auto free_oscillation = [&](const std::vector<std::complex<double>>& drive) {
    std::complex<double> z = 0.0;
    for (const auto& v : drive) z = ep * z + bp * v;
    const std::complex<double> fin = -seed / p;
    return std::abs(z - fin) / std::abs(fin);
  };
  std::vector<std::complex<double>> plain;
  for (std::uint32_t k = 1; k <= n; ++k)
    plain.push_back(seed * 0.5 * (1.0 - std::cos(M_PI * static_cast<double>(k) / static_cast<double>(n))));
  const double shaped = free_oscillation(x), unshaped = free_oscillation(plain);
  std::printf("free oscillation of the mode after the envelope: %.3f of its final value (without the derivative term %.3f)\n",
              shaped, unshaped);
  EXPECT_LT(shaped, 0.05);
  EXPECT_GT(unshaped, 0.3);
}
