// CanSocket without a bus: conversions, error texts, and a real open() that must fail with a
// message naming the interface on any kernel (with or without SocketCAN).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <string>

#include "drivers/can/can_socket.h"

namespace hdtorque::can {
namespace {

using ::testing::HasSubstr;

// Probed independently of the code under test.
bool kernel_has_socketcan() {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

TEST(CanFrameConversion, round_trip_standard_extended_remote) {
  CanFrame a;
  a.id = 0x701;
  a.len = 1;
  a.data[0] = 0x05;
  struct can_frame k;
  ASSERT_TRUE(to_kernel_frame(a, k));
  EXPECT_EQ(k.can_id, 0x701U);
  EXPECT_EQ(k.len, 1);
  EXPECT_EQ(from_kernel_frame(k), a);

  CanFrame b;
  b.id = 0x1ABCDEF0;
  b.extended = true;
  b.len = 8;
  for (std::uint8_t i = 0; i < 8; ++i) b.data[i] = static_cast<std::uint8_t>(0xA0 + i);
  ASSERT_TRUE(to_kernel_frame(b, k));
  EXPECT_EQ(k.can_id, 0x1ABCDEF0U | CAN_EFF_FLAG);
  EXPECT_EQ(from_kernel_frame(k), b);

  CanFrame r;
  r.id = 0x705;
  r.rtr = true;
  r.len = 1;
  ASSERT_TRUE(to_kernel_frame(r, k));
  EXPECT_EQ(k.can_id, 0x705U | CAN_RTR_FLAG);
  const CanFrame back = from_kernel_frame(k);
  EXPECT_TRUE(back.rtr);
  EXPECT_EQ(back.id, 0x705U);
}

TEST(CanFrameConversion, unsendable_frames_are_rejected) {
  struct can_frame k;
  CanFrame f;
  f.len = 9;
  EXPECT_FALSE(to_kernel_frame(f, k));
  f.len = 0;
  f.id = 0x800;
  EXPECT_FALSE(to_kernel_frame(f, k));
  f.extended = true;
  EXPECT_TRUE(to_kernel_frame(f, k));
  f.id = 0x20000000;
  EXPECT_FALSE(to_kernel_frame(f, k));
  f.id = 0x40;
  f.extended = false;
  f.error = true;
  EXPECT_FALSE(to_kernel_frame(f, k));
}

TEST(CanFrameConversion, kernel_error_frame_becomes_error_class) {
  struct can_frame k {};
  k.can_id = CAN_ERR_FLAG | 0x40;
  k.len = 8;
  const CanFrame f = from_kernel_frame(k);
  EXPECT_TRUE(f.error);
  EXPECT_FALSE(f.extended);
  EXPECT_EQ(f.id, 0x40U);
  k.can_id = 0x123;
  k.len = 15;  // a corrupt length is clamped, never read beyond data[8]
  EXPECT_EQ(from_kernel_frame(k).len, 8);
}

TEST(CanOpenError, no_kernel_support_says_so_and_points_to_the_runner) {
  const CanError e = make_open_error("vcan0", "socket(PF_CAN, SOCK_RAW, CAN_RAW)", EAFNOSUPPORT);
  EXPECT_EQ(e.kind, CanErrorKind::no_kernel_support);
  EXPECT_EQ(e.error_number, EAFNOSUPPORT);
  EXPECT_THAT(e.message, HasSubstr("'vcan0'"));
  EXPECT_THAT(e.message, HasSubstr("EAFNOSUPPORT"));
  EXPECT_THAT(e.message, HasSubstr("no SocketCAN support"));
  EXPECT_THAT(e.message, HasSubstr("tools/vcan-run.sh"));
}

TEST(CanOpenError, missing_interface_names_it_and_how_to_create_it) {
  const CanError e = make_open_error("can7", "interface lookup (SIOCGIFINDEX)", ENODEV);
  EXPECT_EQ(e.kind, CanErrorKind::no_such_interface);
  EXPECT_THAT(e.message, HasSubstr("CAN interface 'can7': interface lookup (SIOCGIFINDEX): ENODEV (No such device)"));
  EXPECT_THAT(e.message, HasSubstr("ip link add dev can7 type vcan"));
}

TEST(CanOpenError, down_permission_and_other_errno) {
  EXPECT_EQ(make_open_error("can0", "bind", ENETDOWN).kind, CanErrorKind::interface_down);
  EXPECT_THAT(make_open_error("can0", "bind", ENETDOWN).message, HasSubstr("ip link set up can0"));
  EXPECT_EQ(make_open_error("can0", "socket", EPERM).kind, CanErrorKind::permission);
  EXPECT_EQ(make_open_error("can0", "socket", EACCES).kind, CanErrorKind::permission);
  const CanError other = make_open_error("can0", "bind", EADDRINUSE);
  EXPECT_EQ(other.kind, CanErrorKind::system);
  EXPECT_THAT(other.message, HasSubstr("EADDRINUSE"));
}

TEST(CanSocketOpen, missing_interface_fails_naming_it_on_this_kernel) {
  OpenResult r = CanSocket::open("hdtnosuch0");
  ASSERT_FALSE(r.ok());
  EXPECT_FALSE(r.socket.is_open());
  EXPECT_THAT(r.error.message, HasSubstr("'hdtnosuch0'"));
  if (kernel_has_socketcan()) {
    EXPECT_EQ(r.error.kind, CanErrorKind::no_such_interface) << r.error.message;
    EXPECT_EQ(r.error.error_number, ENODEV);
  } else {
    EXPECT_EQ(r.error.kind, CanErrorKind::no_kernel_support) << r.error.message;
    EXPECT_EQ(r.error.error_number, EAFNOSUPPORT);
    EXPECT_THAT(r.error.message, HasSubstr("tools/vcan-run.sh"));
  }
}

TEST(CanSocketOpen, invalid_arguments_rejected_before_any_syscall) {
  EXPECT_EQ(CanSocket::open("").error.kind, CanErrorKind::invalid_argument);
  const OpenResult longname = CanSocket::open("a_much_too_long_name0");
  EXPECT_EQ(longname.error.kind, CanErrorKind::invalid_argument);
  EXPECT_THAT(longname.error.message, HasSubstr("longer than 15"));
  EXPECT_EQ(CanSocket::open("can/0").error.kind, CanErrorKind::invalid_argument);
  CanSocketOptions many;
  many.filters.assign(CanSocketOptions::kMaxFilters + 1, CanFilter::exact(0x100));
  const OpenResult r = CanSocket::open("vcan0", many);
  EXPECT_EQ(r.error.kind, CanErrorKind::invalid_argument);
  EXPECT_THAT(r.error.message, HasSubstr("513 receive filters"));
  CanSocketOptions bad_mask;
  bad_mask.error_mask = 0x20000000;
  EXPECT_EQ(CanSocket::open("vcan0", bad_mask).error.kind, CanErrorKind::invalid_argument);
}

TEST(CanSocketClosed, send_and_receive_on_a_closed_socket_fail_cleanly) {
  CanSocket s;
  CanFrame f;
  EXPECT_EQ(s.send_from_any(f).status, SendStatus::not_open);
  EXPECT_EQ(s.receive_for_from_rt(f, 1'000'000).status, ReceiveStatus::not_open);
  EXPECT_EQ(s.stats().tx_errors, 1U);
  EXPECT_FALSE(s.interface_up_non_rt());
  EXPECT_THAT(s.describe_non_rt(SendResult{SendStatus::dropped, ENOBUFS}), HasSubstr("ENOBUFS"));
}

TEST(CanSocketClosed, moved_from_socket_is_closed) {
  CanSocket a;
  CanSocket b(std::move(a));
  EXPECT_FALSE(a.is_open());  // NOLINT(bugprone-use-after-move): the state after a move is specified
  EXPECT_FALSE(b.is_open());
}

}  // namespace
}  // namespace hdtorque::can
