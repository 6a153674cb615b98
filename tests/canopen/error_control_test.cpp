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
  EXPECT_EQ(c.poll(10'000 * kMs), HB::none);  // not armed yet
  EXPECT_EQ(c.on_frame(F("705#05"), 0), HB::state_changed);
  EXPECT_TRUE(c.alive());
  EXPECT_EQ(c.on_frame(F("705#05"), 100 * kMs), HB::none);
  EXPECT_EQ(c.poll(400 * kMs), HB::none);
  EXPECT_EQ(c.poll(401 * kMs), HB::timed_out);
  EXPECT_EQ(c.poll(900 * kMs), HB::none);  // reported once
  EXPECT_FALSE(c.alive());
  EXPECT_EQ(c.timeouts(), 1u);
  EXPECT_EQ(c.on_frame(F("705#05"), 950 * kMs), HB::recovered);
  EXPECT_TRUE(c.alive());
  EXPECT_EQ(c.on_frame(F("705#7F"), 960 * kMs), HB::state_changed);
  EXPECT_EQ(c.state(), NmtState::pre_operational);
}

TEST(HeartbeatConsumer, armed_without_any_heartbeat_still_times_out) {
  HeartbeatConsumer c(5, 300 * kMs);
  c.arm(0);
  EXPECT_EQ(c.poll(301 * kMs), HB::timed_out);
}

TEST(HeartbeatConsumer, expected_bootup_versus_reboot_of_the_drive) {
  HeartbeatConsumer c(5, 300 * kMs);
  c.expect_bootup();
  EXPECT_EQ(c.on_frame(F("705#00"), 0), HB::boot_up);
  EXPECT_EQ(c.on_frame(F("705#05"), 10 * kMs), HB::state_changed);
  EXPECT_EQ(c.on_frame(F("705#00"), 20 * kMs), HB::rebooted);
  EXPECT_EQ(c.reboots(), 1u);
}

TEST(HeartbeatConsumer, malformed_and_foreign_frames) {
  HeartbeatConsumer c(5, 300 * kMs);
  EXPECT_EQ(c.on_frame(F("705#0500"), 0), HB::malformed);
  EXPECT_EQ(c.on_frame(F("705#42"), 0), HB::malformed);
  EXPECT_EQ(c.on_frame(F("706#05"), 0), HB::none);
  EXPECT_EQ(c.on_frame(F("185#05"), 0), HB::none);
  EXPECT_FALSE(c.alive());
}

TEST(EmcyConsumer, decodes_tracks_error_state_and_history) {
  EmcyConsumer c(5);
  EXPECT_EQ(c.on_frame(F("085#1023030000000000"), 0), EM::emcy);
  EXPECT_TRUE(c.error_active());
  EXPECT_EQ(c.last().code, 0x2310);
  EXPECT_EQ(c.on_frame(F("085#0000000000000000"), 1), EM::error_reset);
  EXPECT_FALSE(c.error_active());
  EXPECT_EQ(c.history_size(), 2u);
  EXPECT_EQ(c.history(0).code, 0x0000);
  EXPECT_EQ(c.history(1).code, 0x2310);
  EXPECT_EQ(c.on_frame(F("085#1023"), 2), EM::malformed);
  EXPECT_EQ(c.malformed(), 1u);
  EXPECT_EQ(c.on_frame(F("086#1023030000000000"), 2), EM::none);
}

TEST(EmcyConsumer, storm_is_reported_once_then_suppressed_until_the_window_ends) {
  EmcyConsumer c(5, 10, 1000 * kMs);
  int emcy = 0, storm = 0, suppressed = 0;
  for (int i = 0; i < 1000; ++i) {
    switch (c.on_frame(F("085#3042040000000000"), i * kMs / 10)) {  // 1000 EMCY in 100 ms
      case EM::emcy: ++emcy; break;
      case EM::storm: ++storm; break;
      case EM::suppressed: ++suppressed; break;
      default: break;
    }
  }
  EXPECT_EQ(emcy, 10);
  EXPECT_EQ(storm, 1);
  EXPECT_EQ(suppressed, 989);
  EXPECT_EQ(c.received(), 1000u);
  EXPECT_EQ(c.on_frame(F("085#3042040000000000"), 2000 * kMs), EM::emcy);  // new window
}

}  // namespace hdtorque::canopen
