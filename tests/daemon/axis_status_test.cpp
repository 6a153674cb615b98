// What `hdtorquectl status` says an axis waits for and its last error (daemon/hdtorqued/axis_waiting.h),
// from the supervisor's phase, the loop's flags and the fault records.
#include <gtest/gtest.h>

#include <deque>
#include <string>

#include "daemon/hdtorqued/axis_waiting.h"

using namespace hdtorque;
using namespace hdtorque::daemon;
using Phase = AxisSupervisor::Phase;

TEST(AxisStatus, a_node_that_never_answers_is_reported_as_waiting_for_its_boot_up_with_the_time) {
  AxisWaitInputs in;
  in.phase = Phase::boot;
  in.phase_s = 12.7;
  in.node_id = 5;
  in.last_boot_error = "boot node 5: step 2 'wait for boot-up': no boot-up (0x705 00) within 3000 ms";
  EXPECT_EQ(axis_waiting_for(in), "boot-up of node 5 (no answer since 12 s)");
  in.last_boot_error = "boot node 5: step 3 'read device type 0x1000:00': 0x00000000, expected 0x00020192";
  EXPECT_EQ(axis_waiting_for(in), "the start-up of node 5 to succeed (failing since 12 s, retried every 1 s)");
  in.last_boot_error.clear();
  EXPECT_EQ(axis_waiting_for(in), "boot-up and start-up of node 5 (since 12 s)");
}

TEST(AxisStatus, a_controlling_axis_waits_for_nothing_and_every_other_phase_says_what_it_waits_for) {
  AxisWaitInputs in;
  in.node_id = 3;
  in.phase = Phase::running;
  in.controlling = true;
  in.stale = false;
  in.tpdo_seen = true;
  EXPECT_EQ(axis_waiting_for(in), "");
  in.controlling = false;
  EXPECT_NE(axis_waiting_for(in).find("TPDOs from node 3"), std::string::npos);
  in.phase = Phase::enabling;
  in.cia402_state = "switched on";
  in.phase_s = 2.0;
  EXPECT_EQ(axis_waiting_for(in), "operation enabled on node 3 (CiA 402 switched on, since 2 s)");
  in.stale = true;
  EXPECT_EQ(axis_waiting_for(in), "TPDOs from node 3 (none fresh since 2 s)");
  in.phase = Phase::fault_held;
  EXPECT_NE(axis_waiting_for(in).find("'hdtorquectl fault reset'"), std::string::npos);
  in.phase = Phase::stopped;
  EXPECT_NE(axis_waiting_for(in).find("'hdtorquectl fault reset'"), std::string::npos);
  in.phase = Phase::lost;
  EXPECT_EQ(axis_waiting_for(in), "heartbeat or boot-up of node 3 (lost since 2 s)");
  in.phase = Phase::wait_reset;
  EXPECT_NE(axis_waiting_for(in).find("'hdtorquectl fault reset' (node 3 back after"), std::string::npos);
  in.phase = Phase::fault_wait;
  EXPECT_EQ(axis_waiting_for(in), "the automatic fault reset of node 3");
  in.phase = Phase::running;
  in.controlling = true;
  in.ident_hold = true;
  EXPECT_NE(axis_waiting_for(in).find("stopped identification run"), std::string::npos);
}

TEST(AxisStatus, last_error_is_the_newest_record_of_that_axis_with_its_code_and_age) {
  std::deque<ctl::FaultRecord> r;
  EXPECT_EQ(axis_last_error(r, 0, 1.0), "");
  r.push_back({1.0, 0, "boot", 0, "no boot-up (701 00) within 3000 ms"});
  r.push_back({2.0, 1, "emcy", 0x2310, "continuous over-current"});
  r.push_back({4.5, 0, "boot", 0, "no boot-up (701 00) within 3000 ms, again"});
  r.push_back({5.0, -1, "bus-off", 0, "bus off"});
  EXPECT_EQ(axis_last_error(r, 0, 6.0), "boot: no boot-up (701 00) within 3000 ms, again (1.5 s ago)");
  EXPECT_EQ(axis_last_error(r, 1, 6.0), "emcy 0x2310: continuous over-current (4.0 s ago)");
  EXPECT_EQ(axis_last_error(r, 2, 6.0), "");
  EXPECT_EQ(axis_last_error_text(r, 1, "boot"), "");
  EXPECT_EQ(axis_last_error_text(r, 0, "boot"), "no boot-up (701 00) within 3000 ms, again");
}
