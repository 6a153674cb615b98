// The AFC's warm-start map (afc_map.h) on the simulated actuator (hdt_sim, quasi_constant.yaml,
// 11.4 motor rps, 1 ms with the CAN delay): a map learnt in one run starts the next run converged,
// a map of the opposite ripple phase is discarded after two revolutions and the adaptation
// restarts from zero; and the bins (edges, hysteresis) and the recording rules on the Afc itself.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "daemon/control/afc.h"
#include "daemon/control/afc_map.h"
#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::control;

namespace {

sim::Scenario quasi_constant(double duration_s) {
  sim::Scenario s = sim::load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/quasi_constant.yaml");
  s.duration_s = duration_s;
  s.controller.afc.mode = AfcMode::dob;
  // The IMC the design step proposes for this resonant plant (docs/control.md): its disturbance
  // response has no lightly damped mode, so the start from the map does not ring.
  s.controller.imc.design = ImcDesign::input_disturbance;
  s.controller.imc.wc_rad_s = 300.0;
  s.controller.imc.order = 6;
  return s;
}

AfcMapConfig map_config() {
  AfcMapConfig c;
  c.enabled = true;
  return c;
}

std::vector<int> orders_of(const sim::Scenario& s) {
  std::vector<int> o;
  for (const auto& h : s.controller.afc.harmonics) o.push_back(h.order);
  return o;
}

// Half-revolution windows of the true torque's ripple (ripple_metrics.h) against IMC alone: the
// ratio in dB per window, and the revolutions until every later window is below -20 dB.
struct Versus {
  std::vector<double> db;
  double converge_rev = std::nan("");
};

Versus versus(const sim::RunResult& a, const sim::RunResult& base, int h) {
  const auto wa = sim::windows(a.trace, h, true), wb = sim::windows(base.trace, h, true);
  const std::size_t n = std::min(wa.size(), wb.size());
  Versus v;
  for (std::size_t i = 0; i < n; ++i) {
    const double level = mean_amplitude(wb, i >= 2 ? i - 2 : 0, std::min(n, i + 3));
    v.db.push_back(20.0 * std::log10(wa[i].amplitude_nm / level));
  }
  for (std::size_t i = n; i-- > 0;) {
    if (v.db[i] > -20.0) break;
    v.converge_rev = wa[i].rev_start;
  }
  return v;
}

struct Runs {
  sim::RunResult imc, cold;
  std::vector<AfcMapEntry> learnt;
};

// IMC alone and a cold DOB-AFC run that records into a map; both on the same seed.
const Runs& runs() {
  static const Runs r = [] {
    Runs out;
    sim::Scenario s = quasi_constant(3.0);
    sim::Scenario base = s;
    base.controller.afc.mode = AfcMode::off;
    out.imc = sim::run(base);
    AfcMap learn(map_config(), orders_of(s), s.controller.period_s);
    learn.ready_non_rt();
    s.controller.afc.map_table = &learn;
    out.cold = sim::run(s);
    out.learnt = learn.entries_non_rt();
    return out;
  }();
  return r;
}

}  // namespace

TEST(AfcMap, a_learnt_map_starts_the_next_run_20_db_below_imc_alone_in_the_first_half_revolution) {
  const Runs& r = runs();
  sim::Scenario s = quasi_constant(3.0);
  AfcMap warm(map_config(), orders_of(s), s.controller.period_s);
  warm.entries_non_rt() = r.learnt;
  std::size_t valid = 0;
  for (const auto& e : r.learnt) valid += e.valid ? 1 : 0;
  ASSERT_GT(valid, 0u) << "the cold run learnt nothing";
  warm.ready_non_rt();
  s.controller.afc.map_table = &warm;
  const sim::RunResult w = sim::run(s);
  for (int h : {2, 4}) {
    const Versus vc = versus(r.cold, r.imc, h), vw = versus(w, r.imc, h);
    ASSERT_FALSE(vw.db.empty());
    std::printf("[measured] afc map, h%d: first half revolution %.1f dB warm, %.1f dB cold; -20 dB for good after "
                "%.2f rev warm, %.2f rev cold\n",
                h, vw.db[0], vc.db[0], vw.converge_rev, vc.converge_rev);
    // h2: -20 dB for good from the second half revolution on. h4 (0.3 Nm) settles at the 10-bit
    // sensor's noise floor, about -20 to -30 dB, where "for good" is a matter of noise: its first
    // revolution is compared with the cold run's instead.
    // The first half revolution holds the settling of the gravity step at the start (IMC alone has
    // it too): about -23 dB there.
    if (h == 2) {
      EXPECT_LE(vw.converge_rev, 0.5) << "h" << h;  // NaN (never) fails
      EXPECT_LT(vw.db[0], vc.db[0] - 6.0) << "h" << h;
    } else {
      EXPECT_LT(0.5 * (vw.db[0] + vw.db[1]), 0.5 * (vc.db[0] + vc.db[1]) - 6.0) << "h" << h;
    }
    if (std::getenv("HDT_TEST_VERBOSE"))
      for (std::size_t i = 0; i < vw.db.size(); ++i) std::printf("  h%d window %zu: warm %.1f dB, cold %.1f dB\n", h, i, vw.db[i], vc.db[i]);
    EXPECT_GT(vc.converge_rev, vw.converge_rev) << "h" << h << ": the warm start converges no earlier than the cold one";
  }
  EXPECT_EQ(warm.event_seq_from_any(), 1u);
  EXPECT_EQ(warm.event_non_rt().verdict, AfcMapVerdict::accepted);
  EXPECT_EQ(warm.discards_from_any(), 0u);
  EXPECT_EQ(w.stats.guard_events, 0u);
}

TEST(AfcMap, a_map_of_the_opposite_phase_is_discarded_after_two_revolutions_and_adaptation_restarts_from_zero) {
  const Runs& r = runs();
  sim::Scenario s = quasi_constant(3.0);
  AfcMap bad(map_config(), orders_of(s), s.controller.period_s);
  bad.entries_non_rt() = r.learnt;
  for (auto& e : bad.entries_non_rt()) {
    e.a_nm = -e.a_nm;
    e.b_nm = -e.b_nm;
  }
  bad.ready_non_rt();
  s.controller.afc.map_table = &bad;
  const sim::RunResult b = sim::run(s);
  ASSERT_EQ(bad.event_seq_from_any(), 1u);
  const AfcMapEvent e = bad.event_non_rt();
  EXPECT_EQ(e.verdict, AfcMapVerdict::discarded);
  EXPECT_EQ(bad.discards_from_any(), 1u);
  std::printf("[measured] afc map of the opposite phase: discarded on h%d, residual %.3f Nm vs %.3f Nm estimated "
              "without it\n",
              e.order, e.residual_nm, e.level_nm);
  EXPECT_GT(e.residual_nm, e.level_nm);
  // After the discard (held at the map two revolutions, checked over the second; from the eighth half
  // revolution on, after the rise of the restart from zero) nothing is worse than a cold start, and
  // the adaptation from zero converges as the cold run does
  // (the cold start's own worst window, the rise of its switch-on, is the bound: IMC alone + 1 dB at least).
  for (int h : {2, 4}) {
    const Versus vb = versus(b, r.imc, h), vc = versus(r.cold, r.imc, h);
    double cold_worst = -1e9;
    for (double d : vc.db) cold_worst = std::max(cold_worst, d);
    for (std::size_t i = 7; i < vb.db.size(); ++i)
      EXPECT_LE(vb.db[i], std::max(1.0, cold_worst + 1.0)) << "h" << h << " window " << i;
    std::printf("[measured] afc map of the opposite phase, h%d: first windows %.1f / %.1f / %.1f dB, -20 dB for good "
                "after %.2f rev (cold %.2f)\n",
                h, vb.db[0], vb.db[1], vb.db[2], vb.converge_rev, vc.converge_rev);
    if (h == 2) {
      EXPECT_LE(vb.converge_rev, vc.converge_rev + 3.5) << "h" << h;
    }
  }
  // The table was cleared at the discard and learnt again.
  std::size_t valid = 0;
  for (const auto& x : bad.entries_non_rt()) valid += x.valid ? 1 : 0;
  EXPECT_GT(valid, 0u);
}

namespace {

// An Afc on its own (no loop tables: no phase advance), with a map of speed edges 2 and 4 rps.
struct Bare {
  AfcMap map;
  Afc afc;
  explicit Bare(double min_revolutions)
      : map(
            [&] {
              AfcMapConfig c = map_config();
              c.speed_edges_rps = {2.0, 4.0};
              c.min_revolutions = min_revolutions;
              return c;
            }(),
            {2}, 1e-3),
        afc(
            [&] {
              AfcConfig c;
              c.harmonics = {{2, 100.0, 3.5}};
              c.seed_from_dob = false;
              c.guard.enabled = false;
              c.map_table = &map;
              return c;
            }(),
            1e-3, 1.0, Afc::Tables{}) {
    map.ready_non_rt();
  }
  // n cycles at `rps`: ξ is a 2nd harmonic of 0.2 Nm per rps less the feedforward (a loop G = 1,
  // so that the estimate converges to X = 0.2 rps).
  void run(double rps, int n) {
    for (int k = 0; k < n; ++k) {
      theta += 2.0 * M_PI * rps * 1e-3;
      const auto& h = afc.harmonic(0);
      const double xi = 0.2 * rps * std::cos(2.0 * theta) - (h.a_nm * std::cos(2.0 * theta) + h.b_nm * std::sin(2.0 * theta));
      afc.step(xi, 0.0, theta, 2.0 * M_PI * rps);
    }
  }
  const AfcMapEntry& entry(std::size_t speed_bin) const { return map.entries_non_rt()[map.index(speed_bin, 0, 0)]; }
  double theta = 0.0;
};

}  // namespace

TEST(AfcMap, entries_record_per_speed_bin_and_a_bin_changes_only_past_the_hysteresis) {
  EXPECT_EQ(Bare(1.0).map.speed_bin_of(2.0 * M_PI * 1.0), 0u);
  EXPECT_EQ(Bare(1.0).map.speed_bin_of(-2.0 * M_PI * 3.0), 1u);
  EXPECT_EQ(Bare(1.0).map.speed_bin_of(2.0 * M_PI * 40.0), 2u);
  Bare b(1.0);
  b.run(3.0, 500);  // 1.5 revolutions in bin 1
  EXPECT_TRUE(b.entry(1).valid);
  EXPECT_NEAR(b.entry(1).revolutions, 1.5, 0.01);
  EXPECT_FALSE(b.entry(2).valid);
  b.run(4.05, 500);  // past the edge 4 rps by 1.25 %: within the 3 % hysteresis, still bin 1
  EXPECT_EQ(b.entry(2).revolutions, 0.0);
  EXPECT_NEAR(b.entry(1).revolutions, 1.5 + 4.05 * 0.5, 0.01);
  b.run(8.0, 500);  // past the margin: bin 2
  EXPECT_NEAR(b.entry(2).revolutions, 8.0 * 0.5, 0.01);
  EXPECT_NEAR(b.afc.harmonic(0).a_nm, 1.6, 0.05);
  // Back in bin 1: its entry's estimate (learnt at 4.05 rps) is the one the AFC continues from.
  const AfcMapEntry e1 = b.entry(1);
  EXPECT_NEAR(e1.a_nm, 0.81, 0.05);
  b.run(3.0, 1);
  EXPECT_NEAR(b.afc.harmonic(0).a_nm, e1.a_nm, 0.1);
}

TEST(AfcMap, an_entry_is_used_only_after_min_revolutions_and_a_reset_starts_from_the_map) {
  Bare b(2.0);
  b.run(3.0, 500);  // 1.5 revolutions: not yet valid
  EXPECT_FALSE(b.entry(1).valid);
  EXPECT_NEAR(b.afc.harmonic(0).a_nm, 0.6, 0.05);
  b.afc.reset();
  b.run(3.0, 1);  // one adaptation step from zero moves the estimate by at most g T |ξ| = 0.06 Nm
  EXPECT_LT(std::abs(b.afc.harmonic(0).a_nm), 0.07) << "a map entry below min_revolutions was used";
  b.run(3.0, 1000);
  ASSERT_TRUE(b.entry(1).valid);
  const AfcMapEntry e = b.entry(1);
  b.afc.reset();
  EXPECT_EQ(b.afc.harmonic(0).a_nm, 0.0);
  b.run(3.0, 1);
  EXPECT_NEAR(b.afc.harmonic(0).a_nm, e.a_nm, 0.1) << "the reset did not start from the map";
  // Switched off and on: from the map again.
  b.afc.set_mode(AfcMode::off);
  EXPECT_EQ(b.afc.harmonic(0).a_nm, 0.0);
  b.afc.set_mode(AfcMode::dob);
  b.run(3.0, 1);
  EXPECT_NEAR(b.afc.harmonic(0).a_nm, e.a_nm, 0.1) << "the switch-on did not start from the map";
  b.map.clear_from_rt();
  b.afc.reset();
  b.run(3.0, 1);
  EXPECT_LT(std::abs(b.afc.harmonic(0).a_nm), 0.07);
}
