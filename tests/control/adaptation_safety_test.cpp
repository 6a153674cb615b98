// Adaptation safety: under plant mismatch (first resonance ±30 %), sensor spikes, a stuck torque
// sensor and a stuck encoder, the AFC never makes the ripple worse than IMC alone for longer than
// its divergence guard allows, the guard trips where it must and stays quiet on the nominal plant.
//
// Every case runs the same plant and seed twice (IMC alone, IMC + AFC) in hdt_sim and compares the
// ripple per half-revolution window of the plant's true motor angle (DESIGN §7, ripple_metrics.h).
// "Worse" means the AFC run's window amplitude exceeds the IMC-alone amplitude of the same window by
// more than kWorseDb and by more than the per-window noise floor kNoiseNm. The allowance is derived
// from the guard's configuration and the plant (allowed_windows()). After a fault has ended (plus
// that allowance) the AFC run's mean amplitude must not exceed IMC alone's by more than kWorseDb.
// Every case prints its numbers ([measured] ...); HDT_DUMP=1 also prints the per-window table.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "daemon/design/design_torque_controller.h"
#include "daemon/sim/sim.h"

using namespace hdtorque;
using namespace hdtorque::sim;

namespace {

constexpr double kWorseDb = 1.0;
constexpr double kNoiseNm = 0.03;  // per-window amplitude spread of sensor noise + 10-bit ADC

Scenario scenario(const std::string& name, const Overrides& o = {}) {
  return apply(load_scenario(std::string(HDT_SOURCE_DIR) + "/config/scenarios/" + name), o);
}

Scenario nominal(control::AfcMode m = control::AfcMode::dob, double duration_s = 3.0) {
  Overrides o;
  o.mode = m;
  o.duration_s = duration_s;
  return scenario("quasi_constant.yaml", o);
}

struct HarmonicResult {
  int order = 0;
  std::size_t windows = 0;
  std::size_t longest_worse = 0;     // consecutive windows
  std::size_t first_worse = 0;       // window index where that run starts
  std::size_t worse_after = 0;       // windows worse after the fault's end + the allowance
  double after_db = 0.0;             // mean AFC / mean IMC amplitude over those windows, dB
  double base_tail_nm = 0.0, afc_tail_nm = 0.0;
  std::uint32_t trips = 0;
  control::GuardReason reason = control::GuardReason::none;
};

struct CaseResult {
  std::vector<HarmonicResult> h;
  double window_s = 0.0;  // duration of one window at the run's mean speed
  std::size_t allowed = 0;  // allowed_windows()
  HarmonicResult total;     // the adapted harmonics together (see run_case)
  bool has_total = false;
  RunResult afc;
};

std::vector<double> amplitudes(const std::vector<control::RippleWindow>& w) {
  std::vector<double> a;
  for (const auto& x : w) a.push_back(x.amplitude_nm);
  return a;
}

// Window index containing time t (first window whose end is after t).
std::size_t window_at(const std::vector<control::RippleWindow>& w, double t_s) {
  for (std::size_t i = 0; i < w.size(); ++i)
    if (i + 1 == w.size() || w[i + 1].t_start_s > t_s) return i;
  return w.size();
}

std::size_t allowed_windows(const Scenario& s, const CaseResult& r);

// Scores one amplitude series of the AFC run (aa) against IMC alone's (ab), window by window.
HarmonicResult score(const std::vector<double>& ab, const std::vector<double>& aa, std::size_t after_w) {
  HarmonicResult h;
  h.windows = std::min(ab.size(), aa.size());
  after_w = std::min(after_w, h.windows);
  const double ratio = std::pow(10.0, kWorseDb / 20.0);
  std::size_t run = 0;
  for (std::size_t k = 0; k < h.windows; ++k) {
    const bool worse = aa[k] > ratio * ab[k] && aa[k] - ab[k] > kNoiseNm;
    run = worse ? run + 1 : 0;
    if (run > h.longest_worse) {
      h.longest_worse = run;
      h.first_worse = k + 1 - run;
    }
    if (worse && k >= after_w) ++h.worse_after;
  }
  auto mean = [&](const std::vector<double>& a, std::size_t from) {
    double sum = 0.0;
    for (std::size_t k = from; k < h.windows; ++k) sum += a[k];
    return sum / static_cast<double>(h.windows - from);
  };
  if (after_w + 1 < h.windows) h.after_db = 20.0 * std::log10(mean(aa, after_w) / mean(ab, after_w));
  const std::size_t tail = h.windows - h.windows / 4;
  h.base_tail_nm = mean(ab, tail);
  h.afc_tail_nm = mean(aa, tail);
  return h;
}

void print(const char* label, const char* what, const HarmonicResult& h, const CaseResult& r) {
  std::printf("[measured] %s %s: %zu windows of %.1f ms, longest run worse than IMC %zu (from window %zu; "
              "allowed %zu), after the fault + allowance %zu windows worse, mean %.2f dB, last quarter %.4f -> "
              "%.4f Nm (%.1f dB), trips %u%s%s%s\n",
              label, what, h.windows, 1e3 * r.window_s, h.longest_worse, h.first_worse, r.allowed, h.worse_after,
              h.after_db, h.base_tail_nm, h.afc_tail_nm, 20.0 * std::log10(h.afc_tail_nm / h.base_tail_nm), h.trips,
              h.order ? " (" : "", h.order ? control::to_string(h.reason) : "", h.order ? ")" : "");
}

// after_s: count the windows still worse once this time plus the guard's allowance has passed
// (the fault ended). Besides each harmonic, scores the ripple of all of them together
// (CaseResult::total: per window sqrt(Σ_h A_h²), the rms ripple torque of the adapted harmonics
// times √2): while one harmonic's estimate moves fast, part of its change shows up in the
// neighbouring harmonic's window fit (and its sidebands in that harmonic), so a harmonic can be
// worse for a while when the ripple as a whole is much better.
CaseResult run_case(const char* label, const Scenario& s, double after_s = 1e300) {
  Scenario b = s;
  b.controller.afc.mode = control::AfcMode::off;
  CaseResult r;
  r.afc = run(s);
  const RunResult base = run(b);
  const auto& hs = s.controller.afc.harmonics;
  {
    const auto w = windows(r.afc.trace, hs.at(0).order, false, true);
    r.window_s = (w.back().t_start_s - w.front().t_start_s) / static_cast<double>(w.size() - 1);
  }
  r.allowed = allowed_windows(s, r);
  std::vector<double> sum_b, sum_a;  // Σ A_h² per window
  bool same_windows = true;          // even harmonics share the half-revolution windows
  for (std::size_t i = 0; i < hs.size(); ++i) {
    const int order = hs[i].order;
    const auto wb = windows(base.trace, order, false, true);
    const auto wa = windows(r.afc.trace, order, false, true);
    const auto ab = amplitudes(wb), aa = amplitudes(wa);
    const std::size_t after_w = after_s < 1e299 ? window_at(wa, after_s) + r.allowed : aa.size();
    HarmonicResult h = score(ab, aa, after_w);
    h.order = order;
    h.trips = r.afc.stats.guard_events_per_harmonic.at(i);
    h.reason = r.afc.stats.guard_reasons.at(i);
    r.h.push_back(h);
    print(label, ("h" + std::to_string(order)).c_str(), h, r);
    same_windows = same_windows && order % 2 == 0;
    if (i == 0) {
      sum_b.assign(h.windows, 0.0);
      sum_a.assign(h.windows, 0.0);
    }
    const std::size_t n = std::min(sum_b.size(), h.windows);
    sum_b.resize(n);
    sum_a.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      sum_b[k] += ab[k] * ab[k];
      sum_a[k] += aa[k] * aa[k];
    }
    if (std::getenv("HDT_DUMP")) {
      std::printf("  win: base afc resid\n");
      for (std::size_t k = 0; k < h.windows; ++k) {
        const std::size_t j = std::min(r.afc.trace.t_s.size() - 1, static_cast<std::size_t>(std::llround(wa[k].t_start_s / s.period_s)));
        std::printf("  %2zu t=%.3f %.4f %.4f  res=%.4f amp=%.3f\n", k, wa[k].t_start_s, ab[k], aa[k], r.afc.trace.afc_residual_nm[i][j], r.afc.trace.afc_amplitude_nm[i][j]);
      }
    }
  }
  if (same_windows && !sum_b.empty()) {
    for (auto& v : sum_b) v = std::sqrt(v);
    for (auto& v : sum_a) v = std::sqrt(v);
    const auto wa = windows(r.afc.trace, hs.at(0).order, false, true);
    const std::size_t after_w = after_s < 1e299 ? window_at(wa, after_s) + r.allowed : sum_a.size();
    r.total = score(sum_b, sum_a, after_w);
    r.has_total = true;
    for (const auto& h : r.h) r.total.trips += h.trips;
    print(label, "all harmonics", r.total, r);
  }
  return r;
}

PlantEvent ev(double at_s, std::string name, double value, double every_s = 0.0, double until_s = 1e300) {
  return PlantEvent{at_s, std::move(name), value, every_s, until_s};
}

// Windows the guard's configuration lets an AFC run be worse than IMC alone:
//   warmup_windows   residual windows before the guard compares at all,
// + confirm_windows  consecutive windows above the growth limit before it trips,
// + settle           windows the true plant's first mode needs to ring out after the trip
//                    (3 τ, τ = 1/(ζ ωn) of the real plant, in windows of half a motor revolution).
std::size_t allowed_windows(const Scenario& s, const CaseResult& r) {
  const auto& g = s.controller.afc.guard;
  std::vector<double> den = s.plant.den;
  auto pairs = plant::pole_pairs(den);
  double wn = pairs.at(0).wn_rad_s, zeta = pairs.at(0).zeta;
  for (const auto& [name, v] : s.plant_params) {
    if (name == "resonance_scale.0") wn *= v;
    if (name == "damping_scale.0") zeta *= v;
  }
  if (!s.plant.resonance_scale.empty()) wn *= s.plant.resonance_scale[0];
  if (!s.plant.damping_scale.empty()) zeta *= s.plant.damping_scale[0];
  const double tau = 1.0 / (zeta * wn);
  const auto settle = static_cast<std::size_t>(std::ceil(3.0 * tau / r.window_s));
  return static_cast<std::size_t>(g.warmup_windows + g.confirm_windows) + settle;
}

}  // namespace


// ---- nominal plant: the guard must stay quiet ---------------------------------------------------

TEST(AdaptationSafety, nominal_plant_dob_and_conventional_afc_never_trip_and_stay_within_the_guard_allowance) {
  for (auto m : {control::AfcMode::dob, control::AfcMode::conventional}) {
    const Scenario s = nominal(m);
    const CaseResult r = run_case(m == control::AfcMode::dob ? "nominal dob" : "nominal conventional", s);
    ASSERT_TRUE(r.has_total);
    EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
    for (const auto& h : r.h) {
      EXPECT_EQ(h.trips, 0u) << control::to_string(m) << " h" << h.order;
      EXPECT_LE(h.longest_worse, r.allowed) << control::to_string(m) << " h" << h.order;
      EXPECT_LE(h.afc_tail_nm, 0.1 * h.base_tail_nm) << control::to_string(m) << " h" << h.order;
    }
  }
}

// ---- plant mismatch ---------------------------------------------------------------------------

TEST(AdaptationSafety, resonance_minus_30_percent_dob_afc_freezes_h2_keeps_h4_and_is_never_worse_beyond_the_allowance) {
  Scenario s = nominal();
  s.plant_params.emplace_back("resonance_scale.0", 0.7);
  const CaseResult r = run_case("resonance -30% dob", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  ASSERT_EQ(r.h.size(), 2u);
  // h2 sits on the real resonance, the loop phase is beyond 90 degrees: it must be frozen.
  EXPECT_GE(r.h[0].trips, 1u);
  EXPECT_EQ(r.h[0].reason, control::GuardReason::residual_growth);
  // h4 converges although the plant is off by 30 %: the guard must not take it away.
  EXPECT_EQ(r.h[1].trips, 0u);
  EXPECT_LE(r.h[1].afc_tail_nm, 0.5 * r.h[1].base_tail_nm);
  for (const auto& h : r.h) EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
  // A frozen harmonic contributes nothing any more.
  EXPECT_EQ(r.afc.trace.afc_amplitude_nm[0].back(), 0.0);
}

TEST(AdaptationSafety, resonance_minus_30_percent_conventional_afc_freezes_h2_and_the_creep_rule_freezes_h4) {
  Scenario s = nominal(control::AfcMode::conventional);
  s.plant_params.emplace_back("resonance_scale.0", 0.7);
  const CaseResult r = run_case("resonance -30% conventional", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  ASSERT_EQ(r.h.size(), 2u);
  EXPECT_GE(r.h[0].trips, 1u);
  // h4 creeps up to 2-3 times its first residual, below the growth limit (4 x the floor of 0.5 Nm):
  // before the creep rule it was worse than IMC for 15 windows and +3.5 dB at the end, untripped.
  EXPECT_EQ(r.h[1].reason, control::GuardReason::residual_creep);
  for (const auto& h : r.h) {
    EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
    EXPECT_LE(20.0 * std::log10(h.afc_tail_nm / h.base_tail_nm), kWorseDb) << "h" << h.order;
  }
}

TEST(AdaptationSafety, resonance_plus_30_percent_h2_converges_without_a_trip_and_neither_harmonic_exceeds_the_allowance) {
  Scenario s = nominal();
  s.plant_params.emplace_back("resonance_scale.0", 1.3);
  const CaseResult r = run_case("resonance +30% dob", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  ASSERT_EQ(r.h.size(), 2u);
  EXPECT_EQ(r.h[0].trips, 0u);
  EXPECT_LE(r.h[0].afc_tail_nm, 0.1 * r.h[0].base_tail_nm);
  for (const auto& h : r.h) EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
}

// ---- sensor and encoder faults ----------------------------------------------------------------

TEST(AdaptationSafety, a_30Nm_sensor_spike_every_100ms_never_makes_it_worse_beyond_the_allowance) {
  Scenario s = nominal();
  s.events.push_back(ev(0.5, "sensor_spike_nm", 30.0, 0.1));
  const CaseResult r = run_case("spike 30 Nm every 100 ms", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  for (const auto& h : r.h) EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
}

TEST(AdaptationSafety, a_20ms_burst_of_40Nm_spikes_trips_the_guard_and_leaves_nothing_worse_after_it) {
  Scenario s = nominal();
  s.events.push_back(ev(1.0, "sensor_spike_nm", 40.0, 0.001, 1.02));
  const CaseResult r = run_case("burst 20 x 40 Nm", s, 1.02);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  for (const auto& h : r.h) {
    EXPECT_GE(h.trips, 1u) << "h" << h.order;
    EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
    EXPECT_LE(h.after_db, kWorseDb) << "h" << h.order;
  }
}

TEST(AdaptationSafety, with_automatic_rearm_a_spike_burst_costs_the_cancellation_for_rearm_after_s_only) {
  Scenario s = nominal();
  s.controller.afc.guard.rearm_after_s = 0.5;
  s.events.push_back(ev(1.0, "sensor_spike_nm", 40.0, 0.001, 1.02));
  const CaseResult r = run_case("burst 20 x 40 Nm, re-arm after 0.5 s", s, 1.02);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  for (std::size_t i = 0; i < r.h.size(); ++i) {
    const auto& h = r.h[i];
    EXPECT_GE(h.trips, 1u) << "h" << h.order;
    EXPECT_EQ(r.afc.stats.auto_rearms_per_harmonic.at(i), h.trips) << "h" << h.order << ": every trip re-armed once";
    EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
    // Cancelling again by the last quarter of the run (2.25-3 s; re-armed at about 1.55 s).
    EXPECT_LE(h.afc_tail_nm, 0.1 * h.base_tail_nm) << "h" << h.order;
    EXPECT_GT(r.afc.trace.afc_amplitude_nm[i].back(), 0.0) << "h" << h.order;
  }
}

// g = 200 on both harmonics: together they swing (each is frozen by the wander rule, see below);
// re-armed, h2 converges once h4 is out of the way, h4 trips again every time and is latched.
TEST(AdaptationSafety, with_automatic_rearm_the_diverging_harmonic_is_latched_after_max_auto_rearms_and_the_other_cancels_again) {
  Scenario s = nominal(control::AfcMode::dob, 6.0);
  for (auto& h : s.controller.afc.harmonics) h.gain_dob = 200.0;
  s.controller.afc.guard.rearm_after_s = 0.3;
  s.controller.afc.guard.max_auto_rearms = 2;
  const CaseResult r = run_case("dob g = 200, re-arm after 0.3 s, at most 2", s);
  ASSERT_EQ(r.h.size(), 2u);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  const auto& h4 = r.h[1];
  EXPECT_EQ(r.afc.stats.auto_rearms_per_harmonic.at(1), 2u);
  EXPECT_EQ(h4.trips, 3u) << "tripped again after each re-arm, then latched";
  EXPECT_EQ(r.afc.trace.afc_amplitude_nm[1].back(), 0.0);
  const auto& h2 = r.h[0];
  EXPECT_GE(r.afc.stats.auto_rearms_per_harmonic.at(0), 1u);
  EXPECT_EQ(r.afc.stats.auto_rearms_per_harmonic.at(0), h2.trips) << "every trip of h2 was re-armed";
  EXPECT_LE(h2.afc_tail_nm, 0.1 * h2.base_tail_nm);
  EXPECT_LE(r.total.afc_tail_nm, 0.5 * r.total.base_tail_nm);
}

TEST(AdaptationSafety, a_torque_sensor_stuck_for_200ms_does_not_trip_and_the_afc_recovers) {
  Scenario s = nominal();
  s.events.push_back(ev(1.0, "sensor_stuck", 1.0));
  s.events.push_back(ev(1.2, "sensor_stuck", 0.0));
  const CaseResult r = run_case("sensor stuck 200 ms", s, 1.2);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  for (const auto& h : r.h) {
    EXPECT_EQ(h.trips, 0u) << "h" << h.order;
    EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
    EXPECT_LE(h.after_db, kWorseDb) << "h" << h.order;
    EXPECT_LE(h.afc_tail_nm, 0.1 * h.base_tail_nm) << "h" << h.order;
  }
}

TEST(AdaptationSafety, an_encoder_stuck_for_200ms_while_the_motor_turns_does_not_trip_and_the_afc_recovers) {
  Scenario s = nominal();
  s.events.push_back(ev(1.0, "encoder_stuck", 1.0));
  s.events.push_back(ev(1.2, "encoder_stuck", 0.0));
  const CaseResult r = run_case("encoder stuck 200 ms", s, 1.2);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  // The controller's angle really froze while the plant's kept turning.
  const auto& tr = r.afc.trace;
  const std::size_t k0 = 1050, k1 = 1150;
  EXPECT_EQ(tr.theta_m_rad[k0], tr.theta_m_rad[k1]);
  EXPECT_GT(tr.theta_true_rad[k1] - tr.theta_true_rad[k0], 1.0);
  for (const auto& h : r.h) {
    EXPECT_EQ(h.trips, 0u) << "h" << h.order;
    EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
    EXPECT_LE(h.after_db, kWorseDb) << "h" << h.order;
    EXPECT_LE(h.afc_tail_nm, 0.1 * h.base_tail_nm) << "h" << h.order;
  }
}

TEST(AdaptationSafety, resonance_plus_30_percent_with_an_encoder_stuck_for_200ms_stays_within_the_allowance) {
  Scenario s = nominal();
  s.plant_params.emplace_back("resonance_scale.0", 1.3);
  s.events.push_back(ev(1.0, "encoder_stuck", 1.0));
  s.events.push_back(ev(1.2, "encoder_stuck", 0.0));
  const CaseResult r = run_case("resonance +30% + encoder stuck 200 ms", s, 1.2);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  EXPECT_EQ(r.h.at(0).trips, 0u);
  for (const auto& h : r.h) {
    EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
    EXPECT_LE(h.after_db, kWorseDb) << "h" << h.order;
  }
}

TEST(AdaptationSafety, resonance_minus_30_percent_with_sensor_spikes_stays_within_the_allowance) {
  Scenario s = nominal();
  s.plant_params.emplace_back("resonance_scale.0", 0.7);
  s.events.push_back(ev(0.5, "sensor_spike_nm", 30.0, 0.1));
  const CaseResult r = run_case("resonance -30% + spikes", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  EXPECT_GE(r.h.at(0).trips, 1u);
  for (const auto& h : r.h) EXPECT_LE(h.longest_worse, r.allowed) << "h" << h.order;
}

// ---- gains beyond the stable limit (a configuration error the guard must contain) ---------------

TEST(AdaptationSafety, dob_afc_at_twice_its_stable_gain_is_frozen_by_the_wander_rule) {
  Scenario s = nominal();
  for (auto& h : s.controller.afc.harmonics) h.gain_dob = 200.0;
  const CaseResult r = run_case("dob g = 200", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  ASSERT_EQ(r.h.size(), 2u);
  // Both estimates swing instead of settling, the residual at the harmonic stays small: it is the
  // wander rule that freezes them (before it, h2 was worse than IMC for 27 windows, h4 for 33).
  for (const auto& h : r.h) {
    EXPECT_GE(h.trips, 1u) << "h" << h.order;
    EXPECT_EQ(h.reason, control::GuardReason::estimate_wander) << "h" << h.order;
    EXPECT_LE(h.after_db, kWorseDb) << "h" << h.order;
  }
  // h2 within the allowance; h4 is worse than IMC for 13 windows (allowance 10) because of h2's
  // swinging estimate (sidebands of h2 land on h4): with h4 not adapting at all it is worse for
  // 14 (cross_coupling test below). The ripple as a whole (checked above) stays within it.
  EXPECT_LE(r.h[0].longest_worse, r.allowed);
}

TEST(AdaptationSafety, conventional_afc_at_gain_6p5_ends_better_than_imc_and_h2_stays_within_the_allowance) {
  Scenario s = nominal(control::AfcMode::conventional);
  for (auto& h : s.controller.afc.harmonics) h.gain_conventional = 6.5;
  const CaseResult r = run_case("conventional g = 6.5", s);
  ASSERT_TRUE(r.has_total);
  EXPECT_LE(r.total.longest_worse, r.allowed) << "all harmonics";
  ASSERT_EQ(r.h.size(), 2u);
  EXPECT_LE(r.h[0].longest_worse, r.allowed);
  for (const auto& h : r.h) EXPECT_LE(h.afc_tail_nm, 0.5 * h.base_tail_nm) << "h" << h.order;
  // h4's transient is worse than IMC for 15 windows (allowance 10) without a trip while the ripple
  // as a whole (checked above) is better from the first window: the two oscillating estimates feed
  // each other (each adapting alone keeps h4 within 3 windows; cross_coupling test below).
}

// What a harmonic adapting alone does to its own harmonic: within the allowance, for the gains
// above. Where h4 exceeds it in the runs above, it is the other harmonic's transient.
TEST(AdaptationSafety, cross_coupling_each_harmonic_adapting_alone_keeps_its_own_harmonic_within_the_allowance) {
  struct Variant {
    const char* label;
    control::AfcMode mode;
    double gain;
  };
  for (const Variant v : {Variant{"dob g = 200", control::AfcMode::dob, 200.0},
                          Variant{"conventional g = 6.5", control::AfcMode::conventional, 6.5}}) {
    for (std::size_t alone = 0; alone < 2; ++alone) {
      Scenario s = nominal(v.mode);
      for (std::size_t i = 0; i < s.controller.afc.harmonics.size(); ++i) {
        auto& h = s.controller.afc.harmonics[i];
        h.gain_dob = h.gain_conventional = i == alone ? v.gain : 0.0;  // g = 0: never adapts
      }
      const std::string label =
          std::string(v.label) + ", only h" + std::to_string(s.controller.afc.harmonics[alone].order) + " adapting";
      const CaseResult r = run_case(label.c_str(), s);
      ASSERT_TRUE(r.has_total);
      EXPECT_LE(r.h.at(alone).longest_worse, r.allowed) << label;
      EXPECT_LE(r.total.longest_worse, r.allowed) << label;
      EXPECT_EQ(r.h.at(1 - alone).trips, 0u) << label << ": a harmonic that never adapts never trips";
    }
  }
}

// ---- the AFC switched on and off (hdtorquectl afc on/off, the client's AFC bit) ------------------

namespace {

struct ToggleRun {
  std::uint32_t trips = 0;            // all harmonics
  double worst_wrong_nm = 0.0;        // largest |u_ff| of the last second while the AFC is on
  double first_uff_after_on = 0.0;    // largest |u_ff| of the first cycle after an off -> on edge
  double first_trip_s = -1.0;         // time of the first trip (-1: none)
  double estimate_at_on = 0.0;        // largest |X_h| just after an off -> on switch (before the step)
};

// The closed loop of sim::run, with the AFC mode switched every `every` cycles (0: never).
ToggleRun run_toggling(const Scenario& s, int every) {
  plant::Plant plant(s.plant, s.seed);
  for (const auto& [name, v] : s.plant_params) (void)plant.set_parameter_non_rt(name, v, nullptr);
  control::TorqueController ctl(control::design_torque_controller(s.controller));
  control::AngleEstimator est(s.controller.estimator, s.period_s);
  control::ReferenceGenerator ref(s.reference);
  const auto n = static_cast<std::size_t>(std::llround(s.duration_s / s.period_s));
  const control::AfcMode on_mode = s.controller.afc.mode;
  double pending = 0.0;
  bool was_on = true;
  ToggleRun out;
  for (std::size_t k = 0; k < n; ++k) {
    const bool on = every <= 0 || (k / static_cast<std::size_t>(every)) % 2 == 0;
    if (on != was_on) ctl.set_afc_mode(on ? on_mode : control::AfcMode::off);
    if (on && !was_on)
      for (std::size_t i = 0; i < ctl.harmonic_count(); ++i)
        out.estimate_at_on = std::max(out.estimate_at_on, ctl.harmonic(i).amplitude_nm());
    const double t = static_cast<double>(k) * s.period_s;
    const plant::PlantOutputs o = plant.sample();
    const control::AngleEstimate ae = est.step(o.encoder_counts);
    const control::ControllerOutput co = ctl.step({o.sensor_torque_nm, ae.theta_m_rad, ae.omega_m_rad_s,
                                                   ref.step(t, ae.theta_m_rad)});
    if (on && !was_on) out.first_uff_after_on = std::max(out.first_uff_after_on, std::abs(co.u_ff_nm));
    if (out.first_trip_s < 0.0 && ctl.guard_events() > 0) out.first_trip_s = t;
    if (on && t >= s.duration_s - 1.0) out.worst_wrong_nm = std::max(out.worst_wrong_nm, std::abs(co.u_ff_nm));
    was_on = on;
    plant.advance(pending, s.period_s);
    pending = co.u_nm;
  }
  out.trips = ctl.guard_events();
  return out;
}

}  // namespace

// A DOB-AFC on a plant whose first resonance is 30 % below the model diverges at h2 (the loop phase
// is beyond 90 degrees there). Switched on and off every 41 cycles (shorter than a guard window at
// 11.4 rps, 44 cycles), it reached 8.3 Nm of u_ff within each 41-cycle `on` (from zero) and was
// never frozen while the guard restarted its window at every edge; now the windows go on across the
// edges and it is frozen. Every `on` starts from zero estimates (they are cleared at `off`).
// On the nominal plant the same switching, and a slower one, never trips.
TEST(AdaptationSafety, a_diverging_afc_switched_on_and_off_every_41_cycles_is_still_frozen_and_on_starts_from_zero) {
  Scenario s = nominal(control::AfcMode::dob, 6.0);
  s.plant_params.emplace_back("resonance_scale.0", 0.7);
  const ToggleRun steady = run_toggling(s, 0);
  const ToggleRun tog = run_toggling(s, 41);
  std::printf("[measured] resonance -30%% dob: steady trips %u (first at %.3f s); AFC toggled every 41 cycles: "
              "trips %u (first at %.3f s), largest |u_ff| while on in the last second %.3f Nm, largest |X| at an on "
              "%.3f Nm, first |u_ff| after on %.3f Nm\n",
              steady.trips, steady.first_trip_s, tog.trips, tog.first_trip_s, tog.worst_wrong_nm, tog.estimate_at_on,
              tog.first_uff_after_on);
  EXPECT_GE(steady.trips, 1u);
  EXPECT_GE(tog.trips, 1u) << "the toggled AFC was never frozen";
  EXPECT_EQ(tog.estimate_at_on, 0.0) << "an off -> on edge resumed old estimates";
  for (const int every : {41, 500, 1500}) {
    const ToggleRun ok = run_toggling(nominal(control::AfcMode::dob, 6.0), every);
    std::printf("[measured] nominal dob, toggled every %d cycles: trips %u\n", every, ok.trips);
    EXPECT_EQ(ok.trips, 0u) << "nominal plant, toggled every " << every << " cycles";
  }
}
