// The daemon's view of the AFC divergence guard (daemon/law/torque_law): every trip
// and every re-arm published by the RT side reaches the non-RT poll exactly once, with the
// harmonic, the reason and the values, and becomes one log line naming the axis; the exact text of
// that line for every reason is pinned (GuardLog/GuardLine), as the docs quote it.
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <limits>
#include <ostream>
#include <string>

#include "daemon/law/torque_law.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

constexpr double kT = 1e-3;
constexpr std::int32_t kCountsPerCycle = 68;  // 11.3 rps with 6000 counts/rev

control::ControllerConfig config() {
  control::ControllerConfig c;
  c.period_s = kT;
  c.afc.mode = control::AfcMode::dob;
  c.afc.harmonics = {{2, 100.0, 3.5}};
  return c;
}

// Sensor torque with a 2nd-harmonic ripple of `amp(k)` Nm on an open loop (no plant): the DOB
// sees it as an input disturbance the AFC cannot cancel, so its estimate grows.
template <typename Amp>
void drive(TorqueLaw& law, std::int64_t& k, std::int64_t cycles, Amp amp) {
  for (std::int64_t i = 0; i < cycles; ++i, ++k) {
    LawInput in;
    in.controlling = true;  // a controlled cycle with a fresh sample: the law steps
    in.fresh = true;
    in.t_s = static_cast<double>(k) * kT;
    in.counts = static_cast<std::int32_t>(k * kCountsPerCycle);
    const double theta = 2.0 * M_PI * static_cast<double>(k * kCountsPerCycle) / 6000.0;
    in.y_nm = amp(k) * std::cos(2.0 * theta);
    (void)law.update_from_rt(in);
  }
}

LawCommand afc_reset() {
  LawCommand c;
  c.kind = LawCommand::Kind::afc_reset;
  return c;
}

// The log line of `e` on axis `axis` (printed, so the run shows it) contains every one of `parts`.
void expect_line_names(const std::string& axis, const GuardEvent& e, std::initializer_list<const char*> parts) {
  const std::string line = describe_guard_event(axis, e);
  std::printf("[measured] log: %s\n", line.c_str());
  for (const char* p : parts) EXPECT_NE(line.find(p), std::string::npos) << "'" << p << "' not in: " << line;
}

}  // namespace

TEST(GuardLog, an_amplitude_bound_trip_and_its_rearm_are_polled_once_each_with_harmonic_reason_and_values) {
  control::ControllerConfig c = config();
  c.afc.max_amplitude_nm = 0.2;
  c.afc.guard.hold_s = 0.1;
  TorqueLaw law(c, control::ReferenceConfig{});
  GuardEvent ev[8];
  std::int64_t k = 0;
  drive(law, k, 50, [](std::int64_t) { return 0.0; });
  EXPECT_EQ(law.poll_guard_events_non_rt(ev, 8), 0);

  drive(law, k, 400, [](std::int64_t) { return 3.0; });
  ASSERT_EQ(law.poll_guard_events_non_rt(ev, 8), 1);
  EXPECT_EQ(ev[0].harmonic, 2);
  EXPECT_FALSE(ev[0].rearmed);
  EXPECT_EQ(ev[0].reason, control::GuardReason::amplitude_bound);
  EXPECT_NEAR(ev[0].amplitude_nm, 0.2, 1e-9);
  EXPECT_NEAR(ev[0].limit_nm, 0.2, 1e-12);
  EXPECT_GE(ev[0].at_bound_s, 0.1 - 1e-9);
  EXPECT_EQ(ev[0].trips, 1u);
  EXPECT_EQ(law.guard_trips_from_any(), 1u);
  expect_line_names("joint1", ev[0], {"axis joint1", "harmonic 2 frozen", "amplitude_bound", "0.2000 Nm"});
  // Nothing new: nothing reported again.
  drive(law, k, 100, [](std::int64_t) { return 3.0; });
  EXPECT_EQ(law.poll_guard_events_non_rt(ev, 8), 0);

  law.command_from_rt(afc_reset());
  ASSERT_EQ(law.poll_guard_events_non_rt(ev, 8), 1);
  EXPECT_TRUE(ev[0].rearmed);
  EXPECT_EQ(ev[0].harmonic, 2);
  EXPECT_EQ(ev[0].rearms, 1u);
  EXPECT_EQ(law.guard_rearms_from_any(), 1u);
  expect_line_names("joint1", ev[0], {"harmonic 2 re-armed"});
  // A reset with nothing frozen is no re-arm.
  law.command_from_rt(afc_reset());
  EXPECT_EQ(law.poll_guard_events_non_rt(ev, 8), 0);
}

TEST(GuardLog, an_automatic_rearm_is_polled_as_automatic_and_an_afc_reset_is_not) {
  control::ControllerConfig c = config();
  c.afc.max_amplitude_nm = 0.2;
  c.afc.guard.hold_s = 0.1;
  c.afc.guard.rearm_after_s = 0.2;
  TorqueLaw law(c, control::ReferenceConfig{});
  GuardEvent ev[8];
  std::int64_t k = 0;
  drive(law, k, 200, [](std::int64_t) { return 3.0; });  // trips after ~0.1 s at the bound
  ASSERT_EQ(law.poll_guard_events_non_rt(ev, 8), 1);
  EXPECT_FALSE(ev[0].rearmed);
  // 0.2 s after the trip it is re-armed by itself (the same input trips it again 0.1 s later).
  drive(law, k, 150, [](std::int64_t) { return 3.0; });
  const int n = law.poll_guard_events_non_rt(ev, 8);
  ASSERT_EQ(n, 1);
  const auto re = std::find_if(ev, ev + n, [](const GuardEvent& e) { return e.rearmed; });
  ASSERT_NE(re, ev + n);
  EXPECT_TRUE(re->automatic);
  EXPECT_EQ(re->auto_rearms, 1u);
  expect_line_names("joint1", *re, {"harmonic 2 re-armed automatically", "1 of them automatic"});
  // An operator's reset while it is frozen: a re-arm, not an automatic one.
  drive(law, k, 150, [](std::int64_t) { return 3.0; });
  (void)law.poll_guard_events_non_rt(ev, 8);
  law.command_from_rt(afc_reset());
  ASSERT_EQ(law.poll_guard_events_non_rt(ev, 8), 1);
  EXPECT_TRUE(ev[0].rearmed);
  EXPECT_FALSE(ev[0].automatic);
}

TEST(GuardLog, a_residual_growth_trip_reports_the_residual_above_its_limit) {
  TorqueLaw law(config(), control::ReferenceConfig{});
  GuardEvent ev[8];
  std::int64_t k = 0;
  // A small ripple for 0.5 s (the guard's minimum), then 20 times more.
  drive(law, k, 500, [](std::int64_t) { return 0.05; });
  EXPECT_EQ(law.poll_guard_events_non_rt(ev, 8), 0);
  drive(law, k, 500, [](std::int64_t) { return 10.0; });
  const int n = law.poll_guard_events_non_rt(ev, 8);
  ASSERT_EQ(n, 1);
  EXPECT_EQ(ev[0].harmonic, 2);
  EXPECT_EQ(ev[0].reason, control::GuardReason::residual_growth);
  EXPECT_GT(ev[0].residual_nm, ev[0].limit_nm);
  EXPECT_GT(ev[0].limit_nm, 0.0);
  expect_line_names("a", ev[0], {"residual_growth", ">"});
}

TEST(GuardLog, trip_and_rearm_between_two_polls_are_both_reported_in_order) {
  control::ControllerConfig c = config();
  c.afc.max_amplitude_nm = 0.2;
  c.afc.guard.hold_s = 0.05;
  TorqueLaw law(c, control::ReferenceConfig{});
  GuardEvent ev[8];
  std::int64_t k = 0;
  drive(law, k, 300, [](std::int64_t) { return 3.0; });
  law.command_from_rt(afc_reset());
  drive(law, k, 300, [](std::int64_t) { return 3.0; });  // trips again
  const int n = law.poll_guard_events_non_rt(ev, 8);
  ASSERT_EQ(n, 2);
  EXPECT_TRUE(ev[0].rearmed);
  EXPECT_FALSE(ev[1].rearmed);
  EXPECT_EQ(ev[1].trips, 2u);
}

// The exact line for every kind of guard action, as docs/reliability.md and docs/control.md quote it:
// one row per reason (and the re-arm), each with values that differ from each other, so that a field
// printed in the wrong place shows.
struct GuardLineCase {
  const char* name;  // the test's name: what the row proves
  const char* axis;
  GuardEvent event;
  const char* line;
};

GuardEvent trip(int harmonic, control::GuardReason reason, std::uint32_t trips) {
  GuardEvent e;
  e.harmonic = harmonic;
  e.reason = reason;
  e.trips = trips;
  return e;
}

GuardEvent with(GuardEvent e, double residual, double limit, double amplitude, double at_bound_s, double wander) {
  e.residual_nm = residual;
  e.limit_nm = limit;
  e.amplitude_nm = amplitude;
  e.at_bound_s = at_bound_s;
  e.wander_nm = wander;
  return e;
}

GuardEvent rearm(int harmonic, std::uint32_t rearms, std::uint32_t trips) {
  GuardEvent e = trip(harmonic, control::GuardReason::amplitude_bound, trips);
  e.rearmed = true;
  e.rearms = rearms;
  return e;
}

using R = control::GuardReason;
const GuardLineCase kGuardLines[] = {
    {"residual_growth_names_the_window_residual_above_its_limit_and_the_estimate_before_zeroing", "joint1",
     with(trip(2, R::residual_growth, 1), 2.4656, 2.0, 5.6875, 0.0, 0.0),
     "axis joint1: AFC harmonic 2 frozen by the divergence guard (residual_growth): window residual 2.4656 Nm > "
     "limit 2.0000 Nm, estimate |X| 5.6875 Nm before zeroing (trip 1)"},
    {"estimate_wander_names_the_wander_rms_above_its_limit_the_estimate_and_the_residual", "j2",
     with(trip(4, R::estimate_wander, 1), 0.125, 1.5, 4.0, 0.0, 3.25),
     "axis j2: AFC harmonic 4 frozen by the divergence guard (estimate_wander): estimate wandered 3.2500 Nm rms in "
     "one window > limit 1.5000 Nm (|X| 4.0000 Nm before zeroing, residual 0.1250 Nm; trip 1)"},
    {"residual_creep_names_the_mean_residual_above_its_limit_and_the_estimate_before_zeroing", "joint1",
     with(trip(4, R::residual_creep, 1), 0.8125, 0.75, 0.3125, 0.0, 0.0),
     "axis joint1: AFC harmonic 4 frozen by the divergence guard (residual_creep): mean residual of the last "
     "windows 0.8125 Nm > limit 0.7500 Nm (crept above its level before the AFC acted), estimate |X| 0.3125 Nm "
     "before zeroing (trip 1)"},
    {"amplitude_bound_names_the_estimate_the_bound_the_time_held_there_and_the_residual", "joint1",
     with(trip(2, R::amplitude_bound, 3), 0.75, 0.2, 0.1999, 0.125, 0.0),
     "axis joint1: AFC harmonic 2 frozen by the divergence guard (amplitude_bound): estimate |X| 0.1999 Nm held at "
     "the bound 0.2000 Nm for 0.125 s, last window residual 0.7500 Nm (trip 3)"},
    {"non_finite_prints_the_values_as_they_are_even_nan", "a",
     with(trip(6, R::non_finite, 2), std::numeric_limits<double>::quiet_NaN(), 0.0, 1.5, 0.0, 0.0),
     "axis a: AFC harmonic 6 frozen by the divergence guard (non_finite): last window residual nan Nm, "
     "estimate |X| 1.5 Nm (trip 2)"},
    {"reason_none_falls_back_to_the_residual_and_the_estimate", "a",
     with(trip(1, R::none, 1), 0.00012346, 0.0, 12345.678, 0.0, 0.0),
     "axis a: AFC harmonic 1 frozen by the divergence guard (none): last window residual 0.0001235 Nm, "
     "estimate |X| 1.235e+04 Nm (trip 1)"},
    {"automatic_rearm_says_so_and_counts_the_automatic_ones", "joint1",
     [] {
       GuardEvent e = rearm(4, 3, 3);
       e.automatic = true;
       e.auto_rearms = 2;
       return e;
     }(),
     "axis joint1: AFC harmonic 4 re-armed automatically (afc.guard.rearm_after_s; estimate zeroed, guard "
     "restarted; re-arm 3, 2 of them automatic, trips 3)"},
    {"rearm_names_the_rearm_and_trip_counts_whatever_the_last_reason", "joint1", rearm(2, 2, 3),
     "axis joint1: AFC harmonic 2 re-armed (estimate zeroed, guard restarted; re-arm 2, trips 3)"},
};

void PrintTo(const GuardLineCase& c, std::ostream* os) { *os << c.name; }  // NOLINT(readability-identifier-naming): GoogleTest's name

class GuardLine : public ::testing::TestWithParam<GuardLineCase> {};

TEST_P(GuardLine, is_exactly_the_documented_text) {
  const GuardLineCase& c = GetParam();
  EXPECT_EQ(describe_guard_event(c.axis, c.event), c.line);
}

INSTANTIATE_TEST_SUITE_P(GuardLog, GuardLine, ::testing::ValuesIn(kGuardLines),
                         [](const ::testing::TestParamInfo<GuardLineCase>& i) { return std::string(i.param.name); });

TEST(GuardLog, a_line_longer_than_any_fixed_buffer_is_not_cut) {
  const std::string axis(400, 'x');
  const GuardEvent e = with(trip(2, R::residual_growth, 1), 1e30, 2.0, 3.0, 0.0, 0.0);
  const std::string line = describe_guard_event(axis, e);
  EXPECT_EQ(line.rfind("axis " + axis + ": AFC harmonic 2 frozen", 0), 0u) << line;
  EXPECT_NE(line.find("window residual 1000000000000000019884624838656.0000 Nm > limit 2.0000 Nm"), std::string::npos)
      << line;
  EXPECT_EQ(line.substr(line.size() - 8), "(trip 1)") << line;
}
