#include <gtest/gtest.h>

#include "drivers/canopen/frame_log.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::F;

TEST(FrameLog, candump_lines_are_explained) {
  const std::pair<const char*, const char*> rows[] = {
      {"000#8205", "0x000 NMT reset communication -> node 5"},
      {"000#0100", "0x000 NMT start -> all nodes"},
      {"080#", "0x080 SYNC"},
      {"080#03", "0x080 SYNC counter 3"},
      {"705#00", "0x705 boot-up node 5"},
      {"705#7F", "0x705 heartbeat node 5: pre-operational"},
      {"605#2F6060000A000000", "0x605 SDO node 5 request: download 0x6060:00 = 10 (expedited 1 byte)"},
      {"585#6060600000000000", "0x585 SDO node 5 answer: download 0x6060:00 ok"},
      {"605#4000100000000000", "0x605 SDO node 5 request: upload 0x1000:00"},
      {"585#4300100092010200", "0x585 SDO node 5 answer: upload 0x1000:00 = 0x00020192"},
      {"585#8060600030000906",
       "0x585 SDO node 5 answer: abort 0x6060:00 0x06090030 (invalid value for parameter (download only))"},
      {"585#4108100017000000", "0x585 SDO node 5 answer: upload 0x1008:00 segmented, 23 bytes"},
      {"585#0068642D76647269", "0x585 SDO node 5 answer: upload segment toggle 0 [68 64 2D 76 64 72 69]"},
      {"085#1023030000000000",
       "0x085 EMCY node 5: 0x2310 continuous over-current (device output side), register 0x03, mfr 00 00 00 00 00"},
      {"185#3706000000000000", "0x185 TPDO1 node 5 [37 06 00 00 00 00 00 00]"},
      {"205#0F00E803", "0x205 RPDO1 node 5 [0F 00 E8 03]"},
      {"585#4300", "0x585 SDO node 5 answer: malformed (2 bytes: 43 00)"},
      {"7E5#0000", "0x7E5 unknown COB-ID [00 00]"},
      // the lines shown in docs/canopen.md
      {"601#2300140101020080", "0x601 SDO node 1 request: download 0x1400:01 = 0x80000201 (expedited 4 bytes)"},
      {"601#2300140101020000", "0x601 SDO node 1 request: download 0x1400:01 = 513 (expedited 4 bytes)"},
      {"601#2B17100064000000", "0x601 SDO node 1 request: download 0x1017:00 = 100 (expedited 2 bytes)"},
      {"601#23061000E8030000", "0x601 SDO node 1 request: download 0x1006:00 = 1000 (expedited 4 bytes)"},
      {"601#8017100000000405", "0x601 SDO node 1 request: abort 0x1017:00 0x05040000 (SDO protocol timed out)"},
      {"581#4F6160000A000000", "0x581 SDO node 1 answer: upload 0x6061:00 = 10"},
      {"701#05", "0x701 heartbeat node 1: operational"},
      {"000#0101", "0x000 NMT start -> node 1"},
  };
  for (const auto& [in, out] : rows) EXPECT_EQ(describe_frame(F(in)), out) << in;
}

TEST(FrameLog, pdo_layouts_decode_named_fields_with_sign) {
  PdoLogLayout l;
  l.cob_id = 0x205;
  l.name = "RPDO1 node 5";
  l.mapping.add(0x6040, 0, 16);
  l.mapping.add(0x6071, 0, 16);
  l.fields = {"controlword", "target torque [permille]"};
  l.is_signed = {false, true};
  const PdoLogLayout ls[] = {l};
  EXPECT_EQ(describe_frame(F("205#0F0018FC"), ls),
            "0x205 RPDO1 node 5: controlword=15 (0x000F) target torque [permille]=-1000");
  EXPECT_EQ(describe_frame(F("205#0F00"), ls), "0x205 RPDO1 node 5: length 2, expected 4 [0F 00]");
}

TEST(FrameLog, transfer_summaries) {
  const std::uint8_t ten[] = {10};
  EXPECT_EQ(describe_sdo_result(false, 0x6060, 0, ten, {}), "SDO download 0x6060:00 = 10 -> ok");
  const std::uint8_t dt[] = {0x92, 0x01, 0x02, 0x00};
  EXPECT_EQ(describe_sdo_result(true, 0x1000, 0, dt, {}), "SDO upload 0x1000:00 -> 0x00020192");
  SdoError e{5, 0x6060, 0, SdoAbort::value_range, false};
  EXPECT_EQ(describe_sdo_result(false, 0x6060, 0, ten, e),
            "SDO download 0x6060:00 = 10 -> abort 0x06090030 (invalid value for parameter (download only))");
}

TEST(FrameLog, candump_text_round_trip_and_bad_input) {
  can::CanFrame f;
  ASSERT_TRUE(from_candump("12345678#DEADBEEF", f));
  EXPECT_TRUE(f.extended);
  EXPECT_EQ(to_candump(f), "12345678#DEADBEEF");
  ASSERT_TRUE(from_candump("705#R", f));
  EXPECT_TRUE(f.rtr);
  EXPECT_FALSE(from_candump("800#00", f));
  EXPECT_FALSE(from_candump("705#0", f));
  EXPECT_FALSE(from_candump("705#001122334455667788", f));
  EXPECT_FALSE(from_candump("70G#00", f));
  EXPECT_FALSE(from_candump("#00", f));
}

}  // namespace hdtorque::canopen
