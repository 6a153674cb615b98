// CanSocket on real SocketCAN (label vcan): run by tools/vcan-run.sh, which provides vcan0..vcan3,
// vcan_txq (a vcan with a one-frame token-bucket queue, so a burst overflows it) and vcan_flap
// (for down/up). Tests that change interfaces need CAP_NET_ADMIN (root in the runner's guest).
//
// Nothing here depends on wall-clock timing: waits are bounded by generous deadlines and only
// the order and content of what arrives is asserted.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <fcntl.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include "drivers/can/can_error_frame.h"
#include "drivers/can/can_format.h"
#include "drivers/can/can_socket.h"

namespace hdtorque::can {
namespace {

using ::testing::HasSubstr;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kWait = 5'000 * kMs;  // generous: user-mode Linux is slow and coarse

std::string env_or(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return (v != nullptr && *v != '\0') ? std::string(v) : std::string(fallback);
}
std::string iface() { return env_or("HDT_VCAN_IFACE", "vcan0"); }

CanFrame make(std::uint32_t id, std::initializer_list<std::uint8_t> bytes, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.len = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return f;
}

// Opens or fails the test with the socket's own message (which says how to get a bus).
CanSocket open_or_fail(const std::string& name, const CanSocketOptions& o = {}) {
  OpenResult r = CanSocket::open(name, o);
  EXPECT_TRUE(r.ok()) << r.error.message;
  return std::move(r.socket);
}

int sh(const std::string& cmd) {
  const int rc = std::system((cmd + " 2>/dev/null").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// A raw descriptor outside CanSocket, to inject what CanSocket itself refuses to send.
int raw_socket_on(const std::string& name) {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return -1;
  sockaddr_can a{};
  a.can_family = AF_CAN;
  a.can_ifindex = static_cast<int>(if_nametoindex(name.c_str()));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

std::int64_t realtime_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

TEST(CanSocketVcan, frame_sent_by_one_socket_arrives_at_another_unchanged) {
  CanSocketOptions only;
  only.filters = {CanFilter::exact(0x701), CanFilter::exact(0x1ABCDEF0, true)};
  CanSocket tx = open_or_fail(iface());
  CanSocket rx = open_or_fail(iface(), only);
  ASSERT_TRUE(tx.is_open() && rx.is_open());
  EXPECT_GT(rx.interface_index(), 0);

  const CanFrame a = make(0x701, {0x05});
  const CanFrame b = make(0x1ABCDEF0, {1, 2, 3, 4, 5, 6, 7, 8}, true);
  ASSERT_TRUE(tx.send_from_any(a).ok());
  ASSERT_TRUE(tx.send_from_any(b).ok());
  CanFrame got;
  ASSERT_EQ(rx.receive_for_from_rt(got, kWait).status, ReceiveStatus::frame);
  EXPECT_EQ(got, a);
  ASSERT_EQ(rx.receive_for_from_rt(got, kWait).status, ReceiveStatus::frame);
  EXPECT_EQ(got, b);
  EXPECT_TRUE(got.extended);
  EXPECT_EQ(tx.stats().tx_frames, 2U);
  EXPECT_EQ(rx.stats().rx_frames, 2U);
}

TEST(CanSocketVcan, kernel_filter_keeps_other_ids_out) {
  CanSocketOptions o;
  o.filters = {CanFilter::exact(0x3A1)};
  CanSocket tx = open_or_fail(iface());
  CanSocket rx = open_or_fail(iface(), o);
  ASSERT_TRUE(tx.send_from_any(make(0x3A2, {0xEE})).ok());            // filtered out
  ASSERT_TRUE(tx.send_from_any(make(0x3A1, {0xEE}, true)).ok());      // same id, 29-bit: filtered out
  ASSERT_TRUE(tx.send_from_any(make(0x3A1, {0x11})).ok());            // passes
  CanFrame got;
  ASSERT_EQ(rx.receive_for_from_rt(got, kWait).status, ReceiveStatus::frame);
  EXPECT_EQ(got, make(0x3A1, {0x11}));
  // Nothing else is queued: the two filtered frames never arrived.
  EXPECT_EQ(rx.receive_for_from_rt(got, 200 * kMs).status, ReceiveStatus::timeout);
  EXPECT_EQ(rx.stats().rx_frames, 1U);
}

TEST(CanSocketVcan, masked_filter_passes_a_function_code_range) {
  CanSocketOptions o;
  o.filters = {CanFilter::masked(0x580, 0x780)};  // SDO responses 0x581..0x5FF
  CanSocket tx = open_or_fail(iface());
  CanSocket rx = open_or_fail(iface(), o);
  for (std::uint32_t id : {0x57FU, 0x581U, 0x600U, 0x5FFU}) ASSERT_TRUE(tx.send_from_any(make(id, {})).ok());
  CanFrame got;
  ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.id, 0x581U);
  ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.id, 0x5FFU);
  EXPECT_EQ(rx.receive_for_from_rt(got, 200 * kMs).status, ReceiveStatus::timeout);
}

TEST(CanSocketVcan, receive_data_frames_false_receives_nothing) {
  CanSocketOptions none;
  none.receive_data_frames = false;
  CanSocket tx = open_or_fail(iface());
  CanSocket rx = open_or_fail(iface(), none);
  ASSERT_TRUE(tx.send_from_any(make(0x123, {1})).ok());
  CanFrame got;
  EXPECT_EQ(rx.receive_for_from_rt(got, 200 * kMs).status, ReceiveStatus::timeout);
}

TEST(CanSocketVcan, own_messages_only_when_asked) {
  CanSocketOptions own;
  own.receive_own_messages = true;
  own.filters = {CanFilter::exact(0x4C1)};
  CanSocketOptions not_own;
  not_own.filters = {CanFilter::exact(0x4C1)};
  CanSocket a = open_or_fail(iface(), own);
  CanSocket b = open_or_fail(iface(), not_own);
  CanFrame got;
  ASSERT_TRUE(a.send_from_any(make(0x4C1, {0xA})).ok());
  ASSERT_TRUE(a.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.data[0], 0xA);
  ASSERT_TRUE(b.send_from_any(make(0x4C1, {0xB})).ok());
  ASSERT_TRUE(b.send_from_any(make(0x4C1, {0xC})).ok());
  // a sees b's frames; b sees a's frame but not its own two.
  ASSERT_TRUE(a.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.data[0], 0xB);
  ASSERT_TRUE(b.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.data[0], 0xA);
  EXPECT_EQ(b.receive_for_from_rt(got, 200 * kMs).status, ReceiveStatus::timeout);
}

TEST(CanSocketVcan, receive_waits_until_the_deadline_when_nothing_arrives) {
  CanSocketOptions o;
  o.filters = {CanFilter::exact(0x6EE)};
  CanSocket rx = open_or_fail(iface(), o);
  CanFrame got;
  got.id = 0x42;
  const std::int64_t deadline = monotonic_ns() + 50 * kMs;
  EXPECT_EQ(rx.receive_from_rt(got, deadline).status, ReceiveStatus::timeout);
  EXPECT_GE(monotonic_ns(), deadline);  // never returns early
  EXPECT_EQ(got.id, 0x42U);                 // untouched on timeout
  // A deadline in the past still takes what is queued.
  CanSocket tx = open_or_fail(iface());
  ASSERT_TRUE(tx.send_from_any(make(0x6EE, {7})).ok());
  ReceiveResult r;
  const std::int64_t give_up = monotonic_ns() + kWait;
  do {
    r = rx.receive_from_rt(got, monotonic_ns() - kMs);
  } while (r.status == ReceiveStatus::timeout && monotonic_ns() < give_up);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(got.data[0], 7);
}

TEST(CanSocketVcan, timestamps_are_monotonic_and_close_to_realtime) {
  for (Timestamping mode : {Timestamping::nanoseconds, Timestamping::microseconds}) {
    CanSocketOptions o;
    o.filters = {CanFilter::exact(0x2D1)};
    o.timestamps = mode;
    CanSocket tx = open_or_fail(iface());
    CanSocket rx = open_or_fail(iface(), o);
    const std::int64_t before = realtime_now_ns();
    for (std::uint8_t i = 0; i < 20; ++i) ASSERT_TRUE(tx.send_from_any(make(0x2D1, {i})).ok());
    std::int64_t last = 0;
    for (std::uint8_t i = 0; i < 20; ++i) {
      CanFrame got;
      ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());
      EXPECT_EQ(got.data[0], i);
      EXPECT_GE(got.timestamp_ns, last) << "frame " << int{i};
      last = got.timestamp_ns;
      // Loose bound: the kernel stamps with CLOCK_REALTIME; user-mode Linux time is coarse.
      EXPECT_GT(got.timestamp_ns, before - 2'000 * kMs);
      EXPECT_LT(got.timestamp_ns, realtime_now_ns() + 2'000 * kMs);
      if (mode == Timestamping::microseconds) {
        EXPECT_EQ(got.timestamp_ns % 1000, 0);
      }
    }
  }
  CanSocketOptions off;
  off.filters = {CanFilter::exact(0x2D2)};
  off.timestamps = Timestamping::none;
  CanSocket tx = open_or_fail(iface());
  CanSocket rx = open_or_fail(iface(), off);
  ASSERT_TRUE(tx.send_from_any(make(0x2D2, {})).ok());
  CanFrame got;
  ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.timestamp_ns, 0);
}

TEST(CanSocketVcan, missing_interface_error_names_it) {
  OpenResult r = CanSocket::open("vcan_nosuch9");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.kind, CanErrorKind::no_such_interface) << r.error.message;
  EXPECT_EQ(r.error.error_number, ENODEV);
  EXPECT_THAT(r.error.message, HasSubstr("'vcan_nosuch9'"));
  EXPECT_THAT(r.error.message, HasSubstr("ENODEV"));
}

TEST(CanSocketVcan, non_can_interface_is_refused) {
  OpenResult r = CanSocket::open("lo");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.kind, CanErrorKind::not_can_interface) << r.error.message;
  EXPECT_THAT(r.error.message, HasSubstr("'lo'"));
}

// vcan's own transmit path never blocks and never fails (measured: 5000 frames in a burst from a
// socket with the minimum SO_SNDBUF, no error). vcan_txq has a token-bucket qdisc holding at most
// two frames, so a burst overflows it and the kernel answers ENOBUFS (or EAGAIN once the socket's
// send buffer is full): the case a real controller's full queue produces.
TEST(CanSocketVcan, nonblocking_send_to_a_full_queue_counts_drops_and_returns) {
  const std::string txq = env_or("HDT_VCAN_TXQ_IFACE", "vcan_txq");
  CanSocketOptions o;
  o.send_buffer_bytes = 1;  // the kernel's minimum
  CanSocket tx = open_or_fail(txq, o);
  ASSERT_TRUE(tx.is_open());
  constexpr int kBurst = 200;
  int sent = 0;
  int dropped = 0;
  std::vector<int> errnos;
  for (int i = 0; i < kBurst; ++i) {
    const SendResult r = tx.send_from_any(make(0x100, {static_cast<std::uint8_t>(i)}));
    if (r.ok()) {
      ++sent;
    } else {
      ASSERT_EQ(r.status, SendStatus::dropped) << tx.describe_non_rt(r);
      EXPECT_TRUE(r.error_number == ENOBUFS || r.error_number == EAGAIN) << r.error_number;
      ++dropped;
    }
  }
  EXPECT_GT(dropped, 0) << "the queue on " << txq << " never filled";
  EXPECT_GT(sent, 0);
  EXPECT_EQ(tx.stats().tx_dropped, static_cast<std::uint64_t>(dropped));
  EXPECT_EQ(tx.stats().tx_frames, static_cast<std::uint64_t>(sent));
  EXPECT_EQ(tx.stats().tx_errors, 0U);
  EXPECT_THAT(tx.describe_non_rt(SendResult{SendStatus::dropped, ENOBUFS}), HasSubstr("frame dropped"));
}

TEST(CanSocketVcan, downed_interface_gives_clear_errors_and_recovers_when_up) {
  const std::string flap = env_or("HDT_VCAN_FLAP_IFACE", "vcan_flap");
  if (sh("ip link set dev " + flap + " up") != 0) GTEST_SKIP() << "needs CAP_NET_ADMIN to change " << flap;
  CanSocketOptions o;
  o.filters = {CanFilter::exact(0x555)};
  CanSocket tx = open_or_fail(flap);
  CanSocket rx = open_or_fail(flap, o);
  ASSERT_TRUE(tx.is_open() && rx.is_open());
  CanFrame got;
  ASSERT_TRUE(tx.send_from_any(make(0x555, {1})).ok());
  ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());

  ASSERT_EQ(sh("ip link set dev " + flap + " down"), 0);
  EXPECT_FALSE(tx.interface_up_non_rt());
  const SendResult s = tx.send_from_any(make(0x555, {2}));
  EXPECT_EQ(s.status, SendStatus::interface_down);
  EXPECT_EQ(s.error_number, ENETDOWN);
  EXPECT_THAT(tx.describe_non_rt(s), HasSubstr("'" + flap + "'"));
  EXPECT_THAT(tx.describe_non_rt(s), HasSubstr("down"));
  const ReceiveResult r = rx.receive_for_from_rt(got, kWait);
  EXPECT_EQ(r.status, ReceiveStatus::interface_down) << rx.describe_non_rt(r);
  // Opening on a down interface: an error naming it, unless allowed.
  OpenResult refused = CanSocket::open(flap);
  EXPECT_EQ(refused.error.kind, CanErrorKind::interface_down) << refused.error.message;
  EXPECT_THAT(refused.error.message, HasSubstr("'" + flap + "'"));
  CanSocketOptions allow = o;
  allow.allow_interface_down = true;
  OpenResult early = CanSocket::open(flap, allow);
  EXPECT_TRUE(early.ok()) << early.error.message;

  ASSERT_EQ(sh("ip link set dev " + flap + " up"), 0);
  EXPECT_TRUE(tx.interface_up_non_rt());
  ASSERT_TRUE(tx.send_from_any(make(0x555, {3})).ok());
  ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.data[0], 3);
  // Opened while down: the kernel reports that once (bind on a down interface sets ENETDOWN),
  // then the socket works.
  EXPECT_EQ(early.socket.receive_for_from_rt(got, kWait).status, ReceiveStatus::interface_down);
  const ReceiveResult late = early.socket.receive_for_from_rt(got, kWait);
  ASSERT_TRUE(late.ok()) << early.socket.describe_non_rt(late);
  EXPECT_EQ(got.data[0], 3);
  EXPECT_EQ(tx.stats().tx_errors, 1U);
}

TEST(CanSocketVcan, deleted_interface_is_reported_and_reopen_works_once_it_is_back) {
  const std::string name = "vcan_gone" + std::to_string(::getpid() % 100);
  if (sh("ip link add dev " + name + " type vcan") != 0) GTEST_SKIP() << "needs CAP_NET_ADMIN to create " << name;
  ASSERT_EQ(sh("ip link set dev " + name + " up"), 0);
  CanSocket s = open_or_fail(name);
  ASSERT_TRUE(s.is_open());
  ASSERT_EQ(sh("ip link del dev " + name), 0);
  CanFrame got;
  const ReceiveResult r = s.receive_for_from_rt(got, kWait);
  EXPECT_EQ(r.status, ReceiveStatus::no_device) << s.describe_non_rt(r);
  const SendResult w = s.send_from_any(make(0x1, {}));
  EXPECT_NE(w.status, SendStatus::sent);
  CanError e = s.reopen_non_rt();
  EXPECT_EQ(e.kind, CanErrorKind::no_such_interface) << e.message;
  EXPECT_FALSE(s.is_open());
  ASSERT_EQ(sh("ip link add dev " + name + " type vcan"), 0);
  ASSERT_EQ(sh("ip link set dev " + name + " up"), 0);
  e = s.reopen_non_rt();
  EXPECT_FALSE(e) << e.message;
  CanSocket peer = open_or_fail(name);
  ASSERT_TRUE(peer.send_from_any(make(0x77, {9})).ok());
  EXPECT_TRUE(s.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.id, 0x77U);
  sh("ip link del dev " + name);
}

// vcan does not generate error frames, but the kernel delivers an error-class frame written by
// user space to the sockets whose error mask selects it, exactly as it delivers a driver's. So
// the receive path (error mask, flag, decoding) is tested for real; what is not tested is a
// controller producing them.
TEST(CanSocketVcan, injected_error_frame_reaches_only_sockets_with_a_matching_error_mask) {
  CanSocketOptions all;
  all.error_mask = CanSocketOptions::kAllErrorClasses;
  all.receive_data_frames = false;
  CanSocketOptions busoff_only;
  busoff_only.error_mask = CAN_ERR_BUSOFF;
  busoff_only.receive_data_frames = false;
  CanSocketOptions data_only;
  data_only.filters = {CanFilter::exact(0x0E1)};
  CanSocket rx_all = open_or_fail(iface(), all);
  CanSocket rx_busoff = open_or_fail(iface(), busoff_only);
  CanSocket rx_data = open_or_fail(iface(), data_only);
  const int inj = raw_socket_on(iface());
  ASSERT_GE(inj, 0) << std::strerror(errno);

  struct can_frame k {};
  k.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_CNT;
  k.len = CAN_ERR_DLC;
  k.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  k.data[6] = 135;
  k.data[7] = 3;
  ASSERT_EQ(::write(inj, &k, sizeof k), static_cast<ssize_t>(sizeof k)) << std::strerror(errno);
  k = {};
  k.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  k.len = CAN_ERR_DLC;
  ASSERT_EQ(::write(inj, &k, sizeof k), static_cast<ssize_t>(sizeof k));
  k = {};
  k.can_id = 0x0E1;
  k.len = 1;
  ASSERT_EQ(::write(inj, &k, sizeof k), static_cast<ssize_t>(sizeof k));
  ::close(inj);

  CanFrame got;
  CanErrorFrame e;
  ASSERT_TRUE(rx_all.receive_for_from_rt(got, kWait).ok());
  ASSERT_TRUE(got.error);
  ASSERT_TRUE(decode_error_frame(got, e));
  EXPECT_EQ(e.bus_state(), CanBusState::error_passive);
  EXPECT_EQ(e.tx_error_counter, 135);
  EXPECT_EQ(describe_error_frame(e), "controller problem: tx error-passive; error counters tx 135 rx 3");
  ASSERT_TRUE(rx_all.receive_for_from_rt(got, kWait).ok());
  ASSERT_TRUE(decode_error_frame(got, e));
  EXPECT_EQ(e.bus_state(), CanBusState::bus_off);
  EXPECT_EQ(rx_all.stats().rx_error_frames, 2U);
  EXPECT_EQ(rx_all.receive_for_from_rt(got, 200 * kMs).status, ReceiveStatus::timeout);  // no data frame

  ASSERT_TRUE(rx_busoff.receive_for_from_rt(got, kWait).ok());
  ASSERT_TRUE(decode_error_frame(got, e));
  EXPECT_TRUE(e.bus_off);  // the error-passive frame was not selected
  EXPECT_EQ(rx_busoff.receive_for_from_rt(got, 200 * kMs).status, ReceiveStatus::timeout);

  ASSERT_TRUE(rx_data.receive_for_from_rt(got, kWait).ok());
  EXPECT_FALSE(got.error);  // no error frames without an error mask
  EXPECT_EQ(got.id, 0x0E1U);
}

TEST(CanSocketVcan, refuses_to_send_error_or_malformed_frames) {
  CanSocket tx = open_or_fail(iface());
  CanFrame f = make(0x40, {});
  f.error = true;
  EXPECT_EQ(tx.send_from_any(f).status, SendStatus::invalid_frame);
  f = make(0x800, {});
  EXPECT_EQ(tx.send_from_any(f).status, SendStatus::invalid_frame);
  EXPECT_EQ(tx.stats().tx_frames, 0U);
  EXPECT_EQ(tx.stats().tx_errors, 2U);
}

// A socket with the smallest receive buffer that nobody reads overflows; the kernel counts what
// it dropped and reports the count with each later frame (SO_RXQ_OVFL).
TEST(CanSocketVcan, unread_socket_overflows_and_the_drop_counter_rises) {
  const std::string bus = env_or("HDT_VCAN_OVFL_IFACE", "vcan1");
  CanSocketOptions small;
  small.filters = {CanFilter::exact(0x5A5)};
  small.receive_buffer_bytes = 1;  // the kernel's minimum
  CanSocket rx = open_or_fail(bus, small);
  CanSocket tx = open_or_fail(bus);
  ASSERT_TRUE(rx.is_open() && tx.is_open());
  constexpr int kFlood = 2000;
  for (int i = 0; i < kFlood; ++i) tx.send_from_any(make(0x5A5, {static_cast<std::uint8_t>(i)}));
  CanFrame got;
  std::uint64_t drained = 0;
  while (rx.receive_for_from_rt(got, 0).ok()) ++drained;
  ASSERT_GT(drained, 0U);
  ASSERT_LT(drained, static_cast<std::uint64_t>(kFlood)) << "the receive queue never overflowed";
  // The frames still queued carried the count from before the overflow; the next one tells.
  ASSERT_TRUE(tx.send_from_any(make(0x5A5, {0xFF})).ok());
  ASSERT_TRUE(rx.receive_for_from_rt(got, kWait).ok());
  EXPECT_EQ(got.data[0], 0xFF);
  EXPECT_GT(rx.rx_dropped(), 0U);
  // Every frame the kernel accepted was either received or counted as dropped.
  EXPECT_EQ(rx.stats().rx_frames + rx.rx_dropped(), tx.stats().tx_frames);
}

// The formatter against the real candump: same frames, same lines.
TEST(CandumpFormatVcan, lines_equal_candumps_output) {
  const std::string bus = env_or("HDT_VCAN_CANDUMP_IFACE", "vcan3");
  int out[2];
  ASSERT_EQ(::pipe2(out, O_CLOEXEC), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::execlp("candump", "candump", bus.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  ::close(out[1]);
  CanSocket tx = open_or_fail(bus);
  std::string text;
  auto read_for = [&](std::int64_t ns) {
    pollfd p{out[0], POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(ns / kMs)) > 0) {
      char buf[4096];
      const ssize_t n = ::read(out[0], buf, sizeof buf);
      if (n > 0) text.append(buf, static_cast<std::size_t>(n));
    }
  };
  // candump is listening once it prints our marker frame.
  const CanFrame marker = make(0x7A5, {0xA5});
  const std::int64_t give_up = monotonic_ns() + 20'000 * kMs;
  while (text.find("7A5") == std::string::npos && monotonic_ns() < give_up) {
    tx.send_from_any(marker);
    read_for(100 * kMs);
  }
  ASSERT_NE(text.find("7A5"), std::string::npos) << "candump printed nothing (is can-utils installed?)";
  text.clear();
  CanFrame remote = make(0x123, {});
  remote.rtr = true;
  remote.len = 2;
  const std::vector<CanFrame> frames = {make(0x701, {0x05}), make(0x080, {}), remote,
                                        make(0x18FF1234, {0xDE, 0xAD, 0xBE, 0xEF}, true),
                                        make(0x181, {1, 2, 3, 4, 5, 6, 7, 8})};
  std::string expected;
  CandumpStyle style;
  for (const CanFrame& f : frames) {
    ASSERT_TRUE(tx.send_from_any(f).ok());
    if (f.extended) style.indent_sff = true;  // candump indents 11-bit ids after a 29-bit one
    expected += format_candump(bus, f, style) + "\n";
  }
  while (text.size() < expected.size() && monotonic_ns() < give_up) read_for(100 * kMs);
  ::kill(pid, SIGTERM);
  ::waitpid(pid, nullptr, 0);
  ::close(out[0]);
  // Drop marker lines that may still have been in flight.
  std::string filtered;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size() - 1;
    const std::string line = text.substr(pos, nl + 1 - pos);
    if (line.find(" 7A5 ") == std::string::npos) filtered += line;
    pos = nl + 1;
  }
  EXPECT_EQ(filtered, expected);
}

}  // namespace
}  // namespace hdtorque::can
