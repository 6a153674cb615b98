// The expected lines were printed by candump (can-utils 2023.03, Debian 12) for frames sent with
// cansend on vcan0; the vcan test CandumpFormat also compares against a live candump.
#include <gtest/gtest.h>

#include <cstring>

#include "drivers/can/can_format.h"

namespace hdtorque::can {
namespace {

CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.len = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return f;
}

TEST(CandumpFormat, standard_frame_matches_candump) {
  EXPECT_EQ(format_candump("vcan0", frame(0x701, {0x05})), "  vcan0  701   [1]  05");
}

TEST(CandumpFormat, eight_bytes_upper_case_hex) {
  EXPECT_EQ(format_candump("vcan0", frame(0x701, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88})),
            "  vcan0  701   [8]  11 22 33 44 55 66 77 88");
  EXPECT_EQ(format_candump("can0", frame(0x18a, {0xab, 0xcd})), "  can0  18A   [2]  AB CD");
}

TEST(CandumpFormat, extended_frame_has_eight_digit_id) {
  EXPECT_EQ(format_candump("vcan0", frame(0x12345678, {0x01, 0x02}, true)), "  vcan0  12345678   [2]  01 02");
  EXPECT_EQ(format_candump("vcan0", frame(0x1, {}, true)), "  vcan0  00000001   [0] ");
}

TEST(CandumpFormat, standard_frame_indented_after_extended_frames) {
  EXPECT_EQ(format_candump("vcan0", frame(0x701, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88}), {0, true}),
            "  vcan0       701   [8]  11 22 33 44 55 66 77 88");
}

TEST(CandumpFormat, empty_frame_keeps_candumps_trailing_space) {
  EXPECT_EQ(format_candump("vcan0", frame(0x001, {}), {0, true}), "  vcan0       001   [0] ");
  EXPECT_EQ(format_candump("vcan0", frame(0x080, {})), "  vcan0  080   [0] ");
}

TEST(CandumpFormat, remote_frame_says_remote_request) {
  CanFrame f = frame(0x123, {});
  f.rtr = true;
  EXPECT_EQ(format_candump("vcan0", f), "  vcan0  123   [0]  remote request");
  f.len = 3;
  EXPECT_EQ(format_candump("vcan0", f, {0, true}), "  vcan0       123   [3]  remote request");
}

TEST(CandumpFormat, interface_name_right_aligned_to_width) {
  EXPECT_EQ(format_candump("vcan0", frame(0x701, {0x05}), {13, false}), "          vcan0  701   [1]  05");
  EXPECT_EQ(format_candump("vcanlongname1", frame(0x7FF, {}), {13, false}), "  vcanlongname1  7FF   [0] ");
}

TEST(CandumpFormat, error_frame_shows_flag_and_marker) {
  CanFrame f = frame(0x44, {0x00, 0x10, 0x00, 0x00, 0x00, 0x00, 0x80, 0x05});
  f.error = true;
  EXPECT_EQ(format_candump("vcan0", f), "  vcan0  20000044   [8]  00 10 00 00 00 00 80 05   ERRORFRAME");
}

TEST(CandumpFormat, bounded_buffer_is_truncated_and_terminated) {
  char buf[12];
  std::memset(buf, 'X', sizeof buf);
  const std::size_t n = format_candump_to(buf, sizeof buf, "vcan0", frame(0x701, {1, 2, 3, 4, 5, 6, 7, 8}));
  EXPECT_EQ(n, sizeof buf - 1);
  EXPECT_EQ(std::string(buf), "  vcan0  70");
  char full[kCandumpMaxLine];
  CanFrame longest = frame(0x1FFFFFFF, {1, 2, 3, 4, 5, 6, 7, 8}, true);
  const std::size_t m = format_candump_to(full, sizeof full, "abcdefghijklmno", longest);
  EXPECT_EQ(std::strlen(full), m);
  EXPECT_EQ(std::string(full), "  abcdefghijklmno  1FFFFFFF   [8]  01 02 03 04 05 06 07 08");
  EXPECT_EQ(format_candump_to(full, 0, "vcan0", longest), 0U);
}

TEST(CandumpFormat, length_above_eight_is_clamped) {
  CanFrame f = frame(0x100, {1, 2, 3, 4, 5, 6, 7, 8});
  f.len = 15;
  EXPECT_EQ(format_candump("vcan0", f), "  vcan0  100   [8]  01 02 03 04 05 06 07 08");
}

}  // namespace
}  // namespace hdtorque::can
