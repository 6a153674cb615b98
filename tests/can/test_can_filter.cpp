#include <gtest/gtest.h>

#include "drivers/can/can_filter.h"

namespace hdtorque::can {
namespace {

CanFrame data_frame(std::uint32_t id, bool extended = false, bool rtr = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.rtr = rtr;
  return f;
}

bool passes(const CanFilter& f, const CanFrame& fr) { return kernel_filter_passes(to_kernel_filter(f), fr); }

TEST(CanFilter, exact_standard_id_kernel_encoding) {
  const struct can_filter k = to_kernel_filter(CanFilter::exact(0x181));
  EXPECT_EQ(k.can_id, 0x181U);
  EXPECT_EQ(k.can_mask, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG);
}

TEST(CanFilter, exact_passes_only_that_standard_data_frame) {
  const CanFilter f = CanFilter::exact(0x181);
  EXPECT_TRUE(passes(f, data_frame(0x181)));
  EXPECT_FALSE(passes(f, data_frame(0x182)));
  EXPECT_FALSE(passes(f, data_frame(0x181, true)));        // same low bits, 29-bit frame
  EXPECT_FALSE(passes(f, data_frame(0x181, false, true)));  // remote frame
}

TEST(CanFilter, exact_extended_id) {
  const CanFilter f = CanFilter::exact(0x12345678, true);
  const struct can_filter k = to_kernel_filter(f);
  EXPECT_EQ(k.can_id, 0x12345678U | CAN_EFF_FLAG);
  EXPECT_EQ(k.can_mask, CAN_EFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG);
  EXPECT_TRUE(passes(f, data_frame(0x12345678, true)));
  EXPECT_FALSE(passes(f, data_frame(0x12345679, true)));
  EXPECT_FALSE(passes(f, data_frame(0x678)));
}

TEST(CanFilter, masked_selects_canopen_function_code) {
  const CanFilter tpdo1 = CanFilter::masked(0x180, 0x780);  // 0x180..0x1FF
  EXPECT_TRUE(passes(tpdo1, data_frame(0x181)));
  EXPECT_TRUE(passes(tpdo1, data_frame(0x1FF)));
  EXPECT_FALSE(passes(tpdo1, data_frame(0x17F)));
  EXPECT_FALSE(passes(tpdo1, data_frame(0x200)));
  EXPECT_FALSE(passes(tpdo1, data_frame(0x581)));
  const CanFilter heartbeat = CanFilter::masked(0x700, 0x780);
  EXPECT_TRUE(passes(heartbeat, data_frame(0x705)));
  EXPECT_FALSE(passes(heartbeat, data_frame(0x605)));
}

TEST(CanFilter, id_bits_outside_the_format_are_ignored) {
  const struct can_filter k = to_kernel_filter(CanFilter::masked(0xF181, 0xFFFF));
  EXPECT_EQ(k.can_id, 0x181U);
  EXPECT_EQ(k.can_mask & CAN_EFF_MASK, 0x7FFU);
}

TEST(CanFilter, remote_too_passes_remote_frames) {
  CanFilter f = CanFilter::exact(0x705);
  f.remote_too = true;
  EXPECT_EQ(to_kernel_filter(f).can_mask & CAN_RTR_FLAG, 0U);
  EXPECT_TRUE(passes(f, data_frame(0x705, false, true)));
  EXPECT_TRUE(passes(f, data_frame(0x705)));
}

TEST(CanFilter, inverted_passes_everything_else) {
  CanFilter f = CanFilter::exact(0x080);
  f.invert = true;
  EXPECT_NE(to_kernel_filter(f).can_id & CAN_INV_FILTER, 0U);
  EXPECT_FALSE(passes(f, data_frame(0x080)));
  EXPECT_TRUE(passes(f, data_frame(0x081)));
}

TEST(CanFilter, all_of_format_separates_standard_and_extended) {
  const CanFilter sff = CanFilter::all_of_format(false);
  const CanFilter eff = CanFilter::all_of_format(true);
  EXPECT_TRUE(passes(sff, data_frame(0x7FF)));
  EXPECT_TRUE(passes(sff, data_frame(0x123, false, true)));
  EXPECT_FALSE(passes(sff, data_frame(0x7FF, true)));
  EXPECT_TRUE(passes(eff, data_frame(0x1FFFFFFF, true)));
  EXPECT_FALSE(passes(eff, data_frame(0x100)));
}

TEST(CanFilter, error_frames_never_pass_data_filters) {
  CanFrame e;
  e.error = true;
  e.id = 0x40;
  EXPECT_FALSE(passes(CanFilter::masked(0, 0), e));
  EXPECT_FALSE(passes(CanFilter::all_of_format(true), e));
}

TEST(CanFilter, kernel_can_id_carries_flags) {
  EXPECT_EQ(kernel_can_id(data_frame(0x123)), 0x123U);
  EXPECT_EQ(kernel_can_id(data_frame(0x123, true)), 0x123U | CAN_EFF_FLAG);
  EXPECT_EQ(kernel_can_id(data_frame(0x123, false, true)), 0x123U | CAN_RTR_FLAG);
}

}  // namespace
}  // namespace hdtorque::can
