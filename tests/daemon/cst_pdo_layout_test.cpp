// CstPdoLayout: the one description of TPDO1 / TPDO2 / RPDO1, and its RT codecs against frames
// written byte by byte here (little endian, as a drive sends them).
#include <gtest/gtest.h>

#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "daemon/config/daemon_config.h"
#include "tests/support/alloc_counter.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

AxisConfig axis(std::uint8_t node) {
  AxisConfig ax;
  ax.node_id = node;
  ax.scaling.sensor_nm_per_lsb = 0.01;
  ax.scaling.rated_torque_nm = 35.0;
  return ax;
}

can::CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  can::CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return f;
}

}  // namespace

TEST(CstPdoLayout, cob_ids_default_to_the_predefined_set_and_follow_the_configuration) {
  AxisConfig ax = axis(9);
  CstPdoLayout l = make_cst_pdo_layout(ax);
  EXPECT_EQ(l.tpdo1_cob, 0x189u);
  EXPECT_EQ(l.rpdo1_cob, 0x209u);
  EXPECT_FALSE(l.has_sample_counter());
  EXPECT_EQ(l.tpdo2_cob, 0u);
  ax.pdo.tpdo_cob_id = 0x1F0;
  ax.pdo.rpdo_cob_id = 0x2F0;
  ax.pdo.sample_counter_index = 0x2200;
  l = make_cst_pdo_layout(ax);
  EXPECT_EQ(l.tpdo1_cob, 0x1F0u);
  EXPECT_EQ(l.rpdo1_cob, 0x2F0u);
  EXPECT_TRUE(l.has_sample_counter());
  EXPECT_EQ(l.tpdo2_cob, 0x289u);
  ax.pdo.sample_counter_cob_id = 0x3F0;
  EXPECT_EQ(make_cst_pdo_layout(ax).tpdo2_cob, 0x3F0u);
  EXPECT_EQ(l.tpdo1.frame_length(), 8);
  EXPECT_EQ(l.tpdo2.frame_length(), 1);
  EXPECT_EQ(l.rpdo1.frame_length(), 4);
}

TEST(CstPdoLayout, tpdo1_decodes_statusword_signed_scaled_torque_and_signed_position) {
  const CstPdoLayout l = make_cst_pdo_layout(axis(1));
  // sw 0x0627, torque -1234 lsb (0xFB2E), position -100000 (0xFFFE7960)
  const can::CanFrame f = frame(0x181, {0x27, 0x06, 0x2E, 0xFB, 0x60, 0x79, 0xFE, 0xFF});
  Tpdo1Sample s;
  ASSERT_TRUE(decode_tpdo1_from_rt(l, f, s));
  EXPECT_EQ(s.statusword, 0x0627);
  EXPECT_NEAR(s.sensor_torque_nm, -12.34, 1e-12);
  EXPECT_EQ(s.position_counts, -100000);
}

TEST(CstPdoLayout, frames_of_other_ids_shorter_rtr_or_error_are_not_tpdos) {
  AxisConfig ax = axis(1);
  ax.pdo.sample_counter_index = 0x2200;
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  EXPECT_TRUE(is_tpdo1_from_rt(l, frame(0x181, {0, 0, 0, 0, 0, 0, 0, 0})));
  EXPECT_FALSE(is_tpdo1_from_rt(l, frame(0x182, {0, 0, 0, 0, 0, 0, 0, 0})));
  EXPECT_FALSE(is_tpdo1_from_rt(l, frame(0x181, {0, 0, 0, 0, 0, 0, 0})));
  can::CanFrame rtr = frame(0x181, {0, 0, 0, 0, 0, 0, 0, 0});
  rtr.rtr = true;
  EXPECT_FALSE(is_tpdo1_from_rt(l, rtr));
  can::CanFrame err = frame(0x181, {0, 0, 0, 0, 0, 0, 0, 0});
  err.error = true;
  EXPECT_FALSE(is_tpdo1_from_rt(l, err));
  Tpdo1Sample s;
  s.statusword = 0xBEEF;
  EXPECT_FALSE(decode_tpdo1_from_rt(l, frame(0x181, {1, 2, 3}), s));
  EXPECT_EQ(s.statusword, 0xBEEF);  // untouched
  EXPECT_FALSE(is_tpdo2_from_rt(l, frame(0x281, {})));
  EXPECT_TRUE(is_tpdo2_from_rt(l, frame(0x281, {7})));
  // Without a sample counter nothing is a TPDO2, not even a frame on 0x280 + node.
  EXPECT_FALSE(is_tpdo2_from_rt(make_cst_pdo_layout(axis(1)), frame(0x281, {7})));
}

TEST(CstPdoLayout, sample_counter_is_the_first_byte_and_longer_frames_are_read_by_their_mapped_head) {
  AxisConfig ax = axis(4);
  ax.pdo.sample_counter_index = 0x2200;
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  std::uint8_t c = 0;
  ASSERT_TRUE(decode_tpdo2_from_rt(l, frame(0x284, {13}), c));
  EXPECT_EQ(c, 13);
  ASSERT_TRUE(decode_tpdo2_from_rt(l, frame(0x284, {14, 0xAA, 0xBB}), c));
  EXPECT_EQ(c, 14);
}

TEST(CstPdoLayout, rpdo1_packs_controlword_and_target_torque_in_rounded_clamped_permille_of_rated) {
  const CstPdoLayout l = make_cst_pdo_layout(axis(3));
  can::CanFrame r;
  pack_rpdo1_from_rt(l, 0x000F, -1.0, r);  // -1 Nm of 35 Nm = -28.57 ‰ -> -29 = 0xFFE3
  EXPECT_EQ(r.id, 0x203u);
  ASSERT_EQ(r.len, 4);
  EXPECT_EQ(r.data[0], 0x0F);
  EXPECT_EQ(r.data[1], 0x00);
  EXPECT_EQ(r.data[2], 0xE3);
  EXPECT_EQ(r.data[3], 0xFF);
  EXPECT_EQ(target_torque_permille_from_rt(l, 17.5), 500);
  EXPECT_EQ(target_torque_permille_from_rt(l, 0.0175), 1);   // 0.5 ‰ rounds away from zero
  EXPECT_EQ(target_torque_permille_from_rt(l, 1e6), 32767);
  EXPECT_EQ(target_torque_permille_from_rt(l, -1e6), -32768);
  pack_rpdo1_from_rt(l, 0x0106, 1e6, r);
  EXPECT_EQ(r.data[0], 0x06);
  EXPECT_EQ(r.data[1], 0x01);
  EXPECT_EQ(r.data[2], 0xFF);
  EXPECT_EQ(r.data[3], 0x7F);
}

TEST(CstPdoLayout, rt_codecs_allocate_nothing) {
  AxisConfig ax = axis(1);
  ax.pdo.sample_counter_index = 0x2200;
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  const can::CanFrame t1 = frame(0x181, {0x27, 0x06, 0x2E, 0xFB, 0x60, 0x79, 0xFE, 0xFF});
  const can::CanFrame t2 = frame(0x281, {3});
  Tpdo1Sample s;
  std::uint8_t c = 0;
  can::CanFrame r;
  const auto before = hdtorque::test::allocations_so_far();
  for (int i = 0; i < 100; ++i) {
    ASSERT_TRUE(decode_tpdo1_from_rt(l, t1, s));
    ASSERT_TRUE(decode_tpdo2_from_rt(l, t2, c));
    pack_rpdo1_from_rt(l, 0x000F, 0.1 * i, r);
  }
  EXPECT_EQ(hdtorque::test::allocations_so_far(), before);
}
