// The virtual drive's cyclic path (SYNC, RPDO, TPDO, heartbeat, supervision) allocates nothing once
// running: global operator new is counted around steady-state cycles.
#include <gtest/gtest.h>

#include <algorithm>
#include <initializer_list>

#include "tests/support/alloc_counter.h"
#include "vcan_sim/vdrive/virtual_drive.h"

namespace hdtorque::vdrive {
namespace {

can::CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> d) {
  can::CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(d.size());
  std::copy(d.begin(), d.end(), f.data.begin());
  return f;
}

TEST(VirtualDriveRt, steady_state_cycles_allocate_nothing) {
  VdriveConfig cfg;  // full plant
  VirtualDrive d(cfg);
  std::int64_t now = 1'000'000'000;
  d.power_on(now);
  can::CanFrame out;
  auto drain = [&] {
    int n = 0;
    while (d.pop_tx(out)) ++n;
    return n;
  };
  drain();
  d.on_frame(frame(0x000, {0x01, 0x01}), now);
  d.on_frame(frame(0x601, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0}), now);
  for (int cw : {0x06, 0x07, 0x0F, 0x0F}) {
    d.on_frame(frame(0x201, {static_cast<std::uint8_t>(cw), 0, 0, 0}), now);
    now += 1'000'000;
    d.on_frame(frame(0x080, {}), now);
  }
  drain();
  ASSERT_EQ(d.state_machine().state(), cia402::State::operation_enabled);
  const test::AllocationCount rt;
  int sent = 0;
  for (int k = 0; k < 3000; ++k) {
    now += 1'000'000;
    d.on_frame(frame(0x080, {}), now);
    sent += drain();
    d.on_frame(frame(0x201, {0x0F, 0, static_cast<std::uint8_t>(k & 0x7F), 0}), now + 300'000);
    d.poll(now + 500'000);
    sent += drain();
  }
  EXPECT_EQ(rt.count(), 0);
  EXPECT_EQ(d.state_machine().state(), cia402::State::operation_enabled);
  EXPECT_GE(sent, 3000 + 30);  // a TPDO per SYNC plus heartbeats
}

}  // namespace
}  // namespace hdtorque::vdrive
