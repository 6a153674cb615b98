// The hand-over of the AFC's harmonic state from the RT side (daemon/law/harmonic_publisher.h):
// a published snapshot equals the AFC's state value for value, and a full guard-event ring drops and
// counts instead of blocking while the snapshot's counters stay exact.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "daemon/control/afc.h"
#include "daemon/law/torque_law.h"
#include "daemon/law/harmonic_publisher.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

constexpr double kT = 1e-3;
constexpr double kOmega = 2.0 * M_PI * 5.0;  // 5 rps

control::AfcConfig two_harmonics() {
  control::AfcConfig c;
  c.mode = control::AfcMode::dob;
  c.harmonics = {{2, 100.0, 3.5}, {4, 60.0, 3.5}};
  return c;
}

// One step of `afc` at sample k with a ripple of `amp` at harmonics 2 and 4 in ξ.
void step(control::Afc& afc, std::int64_t k, double amp) {
  const double theta = kOmega * kT * static_cast<double>(k);
  const double xi = amp * (std::cos(2.0 * theta + 0.3) + 0.5 * std::sin(4.0 * theta));
  (void)afc.step(xi, 0.0, theta, kOmega);
}

}  // namespace

TEST(HarmonicSnapshot, holds_the_orders_only_until_the_first_publish_then_the_afc_state_value_for_value) {
  control::Afc afc(two_harmonics(), kT, 1.0, {});
  HarmonicPublisher pub(afc);
  HarmonicSnapshot s = pub.snapshot_non_rt();
  ASSERT_EQ(s.count, 2);
  EXPECT_EQ(s.h[0].order, 2);
  EXPECT_EQ(s.h[1].order, 4);
  EXPECT_EQ(s.h[0].gain, 0.0);
  EXPECT_EQ(s.h[0].a_nm, 0.0);

  afc.set_gain(1, 75.0);
  for (std::int64_t k = 0; k < 700; ++k) step(afc, k, 1.5);
  afc.set_frozen(1, true);
  pub.publish_from_rt(afc);
  s = pub.snapshot_non_rt();
  ASSERT_EQ(s.count, static_cast<int>(afc.harmonic_count()));
  for (std::size_t i = 0; i < afc.harmonic_count(); ++i) {
    const control::AfcHarmonicState& h = afc.harmonic(i);
    EXPECT_EQ(s.h[i].order, h.order);
    EXPECT_EQ(s.h[i].a_nm, h.a_nm);  // exact: copied, not recomputed
    EXPECT_EQ(s.h[i].b_nm, h.b_nm);
    EXPECT_EQ(s.h[i].gain, h.gain);
    EXPECT_EQ(s.h[i].frozen, h.frozen);
    EXPECT_EQ(s.h[i].trips, h.guard_events);
    EXPECT_EQ(s.h[i].rearms, h.rearms);
    EXPECT_EQ(s.h[i].auto_rearms, h.auto_rearms_total);
  }
  EXPECT_GT(std::hypot(s.h[0].a_nm, s.h[0].b_nm), 0.5);  // it adapted: not a snapshot of zeros
  EXPECT_EQ(s.h[1].gain, 75.0);
  EXPECT_TRUE(s.h[1].frozen);
  // The newest publish wins; a second read without a publish gives the same values.
  step(afc, 700, 1.5);
  pub.publish_from_rt(afc);
  EXPECT_EQ(pub.snapshot_non_rt().h[0].a_nm, afc.harmonic(0).a_nm);
  EXPECT_EQ(pub.snapshot_non_rt().h[0].a_nm, afc.harmonic(0).a_nm);
}

TEST(HarmonicSnapshot, a_full_event_ring_counts_the_dropped_events_and_the_snapshot_counters_stay_exact) {
  control::AfcConfig c = two_harmonics();
  c.harmonics = {{2, 100.0, 3.5}};
  c.max_amplitude_nm = 0.05;
  c.guard.hold_s = 0.002;
  control::Afc afc(c, kT, 1.0, {});
  HarmonicPublisher pub(afc);
  // Trip, publish, reset, publish: two events per round, never polled.
  constexpr int kRounds = 40;
  std::int64_t k = 0;
  for (int r = 0; r < kRounds; ++r) {
    while (!afc.harmonic(0).frozen) step(afc, k++, 5.0);
    pub.publish_from_rt(afc);
    afc.reset();
    pub.publish_from_rt(afc);
  }
  const std::uint64_t pushed = 2 * kRounds;
  const std::uint64_t held = HarmonicPublisher::kEventRingSize - 1;
  EXPECT_EQ(pub.dropped_events_from_any(), pushed - held);
  const HarmonicSnapshot s = pub.snapshot_non_rt();
  EXPECT_EQ(s.h[0].trips, static_cast<std::uint32_t>(kRounds));
  EXPECT_EQ(s.h[0].rearms, static_cast<std::uint32_t>(kRounds));
  // The poll reports what the ring held (the first 31 actions: trips 1..16, re-arms 1..15), per
  // harmonic the newest re-arm and the newest trip in the order they happened ...
  GuardEvent ev[8];
  ASSERT_EQ(pub.poll_guard_events_non_rt(ev, 8), 2);
  EXPECT_TRUE(ev[0].rearmed);
  EXPECT_FALSE(ev[1].rearmed);
  EXPECT_EQ(ev[1].trips, static_cast<std::uint32_t>(held / 2 + 1));  // the later ones were dropped
  EXPECT_EQ(ev[1].rearms, static_cast<std::uint32_t>(held / 2));
  EXPECT_EQ(pub.poll_guard_events_non_rt(ev, 8), 0);
  // ... and once drained the ring takes the next trip again.
  while (!afc.harmonic(0).frozen) step(afc, k++, 5.0);
  pub.publish_from_rt(afc);
  ASSERT_EQ(pub.poll_guard_events_non_rt(ev, 8), 1);
  EXPECT_EQ(ev[0].trips, static_cast<std::uint32_t>(kRounds + 1));
  EXPECT_EQ(ev[0].reason, control::GuardReason::amplitude_bound);
  EXPECT_EQ(pub.dropped_events_from_any(), pushed - held);
}

TEST(HarmonicSnapshot, the_law_reports_the_published_gains_and_trip_totals_of_its_controller) {
  control::ControllerConfig c;
  c.period_s = kT;
  c.afc.mode = control::AfcMode::dob;
  c.afc.harmonics = {{2, 100.0, 3.5}, {4, 80.0, 3.5}};
  TorqueLaw law(c, control::ReferenceConfig{});
  LawCommand g;
  g.kind = LawCommand::Kind::gain;
  g.harmonic = 4;
  g.a = 42.0;
  law.command_from_rt(g);
  double gain[kMaxHarmonics];
  bool frozen[kMaxHarmonics];
  ASSERT_EQ(law.harmonic_gains(gain, frozen, static_cast<int>(kMaxHarmonics)), 2);
  EXPECT_EQ(gain[0], 100.0);
  EXPECT_EQ(gain[1], 42.0);
  EXPECT_FALSE(frozen[0]);
  int orders[kMaxHarmonics];
  double a[kMaxHarmonics], b[kMaxHarmonics];
  ASSERT_EQ(law.harmonics(orders, a, b, 1), 1);  // at most `max`
  EXPECT_EQ(orders[0], 2);
  EXPECT_EQ(law.guard_trips_from_any(), 0u);
  EXPECT_EQ(law.guard_rearms_from_any(), 0u);
}
