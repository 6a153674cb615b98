#include <gtest/gtest.h>

#include "drivers/canopen/error_control.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::F;
using HB = HeartbeatConsumer::Event;
using EM = EmcyConsumer::Event;

namespace {
constexpr std::int64_t kMs = 1'000'000;
}

TEST(HeartbeatConsumer, times_out_once_after_silence_and_recovers) {
  HeartbeatConsumer c(5, 300 * kMs);
  EXPECT_EQ(c.poll(10'000 * kMs), HB::None);  // not armed yet
  EXPECT_EQ(c.on_frame(F("705#05"), 0), HB::StateChanged);
  EXPECT_TRUE(c.alive());
  EXPECT_EQ(c.on_frame(F("705#05"), 100 * kMs), HB::None);
  EXPECT_EQ(c.poll(400 * kMs), HB::None);
  EXPECT_EQ(c.poll(401 * kMs), HB::TimedOut);
  EXPECT_EQ(c.poll(900 * kMs), HB::None);  // reported once
  EXPECT_FALSE(c.alive());
  EXPECT_EQ(c.timeouts(), 1u);
  EXPECT_EQ(c.on_frame(F("705#05"), 950 * kMs), HB::Recovered);
  EXPECT_TRUE(c.alive());
  EXPECT_EQ(c.on_frame(F("705#7F"), 960 * kMs), HB::StateChanged);
  EXPECT_EQ(c.state(), NmtState::PreOperational);
}

TEST(HeartbeatConsumer, armed_without_any_heartbeat_still_times_out) {
  HeartbeatConsumer c(5, 300 * kMs);
  c.arm(0);
  EXPECT_EQ(c.poll(301 * kMs), HB::TimedOut);
}

TEST(HeartbeatConsumer, expected_bootup_versus_reboot_of_the_drive) {
  HeartbeatConsumer c(5, 300 * kMs);
  c.expect_bootup();
  EXPECT_EQ(c.on_frame(F("705#00"), 0), HB::BootUp);
  EXPECT_EQ(c.on_frame(F("705#05"), 10 * kMs), HB::StateChanged);
  EXPECT_EQ(c.on_frame(F("705#00"), 20 * kMs), HB::Rebooted);
  EXPECT_EQ(c.reboots(), 1u);
}

TEST(HeartbeatConsumer, malformed_and_foreign_frames) {
  HeartbeatConsumer c(5, 300 * kMs);
  EXPECT_EQ(c.on_frame(F("705#0500"), 0), HB::Malformed);
  EXPECT_EQ(c.on_frame(F("705#42"), 0), HB::Malformed);
  EXPECT_EQ(c.on_frame(F("706#05"), 0), HB::None);
  EXPECT_EQ(c.on_frame(F("185#05"), 0), HB::None);
  EXPECT_FALSE(c.alive());
}

TEST(EmcyConsumer, decodes_tracks_error_state_and_history) {
  EmcyConsumer c(5);
  EXPECT_EQ(c.on_frame(F("085#1023030000000000"), 0), EM::Emcy);
  EXPECT_TRUE(c.error_active());
  EXPECT_EQ(c.last().code, 0x2310);
  EXPECT_EQ(c.on_frame(F("085#0000000000000000"), 1), EM::ErrorReset);
  EXPECT_FALSE(c.error_active());
  EXPECT_EQ(c.history_size(), 2u);
  EXPECT_EQ(c.history(0).code, 0x0000);
  EXPECT_EQ(c.history(1).code, 0x2310);
  EXPECT_EQ(c.on_frame(F("085#1023"), 2), EM::Malformed);
  EXPECT_EQ(c.malformed(), 1u);
  EXPECT_EQ(c.on_frame(F("086#1023030000000000"), 2), EM::None);
}

TEST(EmcyConsumer, storm_is_reported_once_then_suppressed_until_the_window_ends) {
  EmcyConsumer c(5, 10, 1000 * kMs);
  int emcy = 0, storm = 0, suppressed = 0;
  for (int i = 0; i < 1000; ++i) {
    switch (c.on_frame(F("085#3042040000000000"), i * kMs / 10)) {  // 1000 EMCY in 100 ms
      case EM::Emcy: ++emcy; break;
      case EM::Storm: ++storm; break;
      case EM::Suppressed: ++suppressed; break;
      default: break;
    }
  }
  EXPECT_EQ(emcy, 10);
  EXPECT_EQ(storm, 1);
  EXPECT_EQ(suppressed, 989);
  EXPECT_EQ(c.received(), 1000u);
  EXPECT_EQ(c.on_frame(F("085#3042040000000000"), 2000 * kMs), EM::Emcy);  // new window
}

}  // namespace hdtorque::canopen
