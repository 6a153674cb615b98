// The daemon's view of the AFC divergence guard (daemon/hdtorqued/controller_binding): every trip
// and every re-arm published by the RT side reaches the non-RT poll exactly once, with the
// harmonic, the reason and the values, and becomes one log line naming the axis.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "daemon/hdtorqued/controller_binding.h"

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
    in.t_s = static_cast<double>(k) * kT;
    in.counts = static_cast<std::int32_t>(k * kCountsPerCycle);
    const double theta = 2.0 * M_PI * static_cast<double>(k * kCountsPerCycle) / 6000.0;
    in.y_nm = amp(k) * std::cos(2.0 * theta);
    (void)law.step_from_rt(in);
  }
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
  const std::string line = describe_guard_event("joint1", ev[0]);
  std::printf("[measured] log: %s\n", line.c_str());
  EXPECT_NE(line.find("axis joint1"), std::string::npos) << line;
  EXPECT_NE(line.find("harmonic 2 frozen"), std::string::npos) << line;
  EXPECT_NE(line.find("amplitude_bound"), std::string::npos) << line;
  EXPECT_NE(line.find("0.2000 Nm"), std::string::npos) << line;
  // Nothing new: nothing reported again.
  drive(law, k, 100, [](std::int64_t) { return 3.0; });
  EXPECT_EQ(law.poll_guard_events_non_rt(ev, 8), 0);

  LawCommand reset;
  reset.kind = LawCommand::Kind::afc_reset;
  law.command_from_rt(reset);
  ASSERT_EQ(law.poll_guard_events_non_rt(ev, 8), 1);
  EXPECT_TRUE(ev[0].rearmed);
  EXPECT_EQ(ev[0].harmonic, 2);
  EXPECT_EQ(ev[0].rearms, 1u);
  EXPECT_EQ(law.guard_rearms_from_any(), 1u);
  const std::string rl = describe_guard_event("joint1", ev[0]);
  std::printf("[measured] log: %s\n", rl.c_str());
  EXPECT_NE(rl.find("harmonic 2 re-armed"), std::string::npos) << rl;
  // A reset with nothing frozen is no re-arm.
  law.command_from_rt(reset);
  EXPECT_EQ(law.poll_guard_events_non_rt(ev, 8), 0);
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
  const std::string line = describe_guard_event("a", ev[0]);
  std::printf("[measured] log: %s\n", line.c_str());
  EXPECT_NE(line.find("residual_growth"), std::string::npos) << line;
  EXPECT_NE(line.find(">"), std::string::npos) << line;
}

TEST(GuardLog, trip_and_rearm_between_two_polls_are_both_reported_in_order) {
  control::ControllerConfig c = config();
  c.afc.max_amplitude_nm = 0.2;
  c.afc.guard.hold_s = 0.05;
  TorqueLaw law(c, control::ReferenceConfig{});
  GuardEvent ev[8];
  std::int64_t k = 0;
  drive(law, k, 300, [](std::int64_t) { return 3.0; });
  LawCommand reset;
  reset.kind = LawCommand::Kind::afc_reset;
  law.command_from_rt(reset);
  drive(law, k, 300, [](std::int64_t) { return 3.0; });  // trips again
  const int n = law.poll_guard_events_non_rt(ev, 8);
  ASSERT_EQ(n, 2);
  EXPECT_TRUE(ev[0].rearmed);
  EXPECT_FALSE(ev[1].rearmed);
  EXPECT_EQ(ev[1].trips, 2u);
}

TEST(GuardLog, a_wander_trip_line_names_the_wander_and_its_limit) {
  GuardEvent e;
  e.harmonic = 4;
  e.reason = control::GuardReason::estimate_wander;
  e.wander_nm = 3.25;
  e.limit_nm = 1.5;
  e.amplitude_nm = 4.0;
  e.trips = 1;
  const std::string line = describe_guard_event("j2", e);
  EXPECT_NE(line.find("axis j2: AFC harmonic 4 frozen"), std::string::npos) << line;
  EXPECT_NE(line.find("estimate_wander"), std::string::npos) << line;
  EXPECT_NE(line.find("3.2500 Nm rms"), std::string::npos) << line;
  EXPECT_NE(line.find("limit 1.5000 Nm"), std::string::npos) << line;
}
