// CanSocket: one raw SocketCAN socket (PF_CAN, SOCK_RAW, CAN_RAW) bound to one interface.
//
// Behaviour:
//   open      socket -> interface lookup (name, CAN type, IFF_UP) -> options -> bind. Every failure is
//             a CanError whose message names the interface, the step and the errno text; a kernel
//             without SocketCAN (EAFNOSUPPORT) says so plainly and points to tools/vcan-run.sh.
//   send      never blocks (MSG_DONTWAIT on every call): a full transmit queue or socket buffer
//             (ENOBUFS / EAGAIN) drops the frame, counts it in stats().tx_dropped and says so in the
//             return value.
//   receive   waits for one frame until an absolute CLOCK_MONOTONIC deadline (ppoll, nanosecond
//             resolution, EINTR resumed against the same deadline). Returns the frame with the
//             kernel's receive time (SO_TIMESTAMPNS: CLOCK_REALTIME ns) and updates the cumulative
//             kernel drop count of this socket (SO_RXQ_OVFL) from the control message.
//   down/up   `ip link set down` shows as interface_down / kInterfaceDown on send / receive; the socket stays bound
//             and works again after `ip link set up`. A deleted interface shows as no_device / kNoDevice; then
//             reopen_non_rt() (which fails with no_such_interface until the interface exists again).
//             A socket opened on a down interface (allow_interface_down) reports kInterfaceDown
//             once on its first receive, as the kernel flags it at bind time.
//
// Threads: one socket is used by one thread at a time (its counters are not atomic). Functions
// named *_from_rt are for the RT thread, *_from_any for any thread; those (and the const accessors)
// do not allocate, lock, log or throw; everything else is non-RT (allocates error text).
#pragma once

#include <linux/can.h>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/clock.h"
#include "drivers/can/can_filter.h"
#include "drivers/can/can_frame.h"

namespace hdtorque::can {

// ---- open errors (non-RT) -----------------------------------------------------------------------
enum class CanErrorKind : std::uint8_t {
  none = 0,
  no_such_interface,  // if_nametoindex / ENODEV: no interface of that name
  not_can_interface,  // the interface exists but is not a CAN device (ARPHRD_CAN)
  interface_down,     // IFF_UP not set (or ENETDOWN)
  no_kernel_support,  // EAFNOSUPPORT / EPROTONOSUPPORT: this kernel has no SocketCAN (can, can-raw)
  permission,         // EPERM / EACCES
  invalid_argument,   // bad name, too many filters, option out of range
  system,             // any other errno
};
std::string_view to_string(CanErrorKind kind) noexcept;

struct CanError {
  CanErrorKind kind = CanErrorKind::none;
  int error_number = 0;      // errno of the failing call (0 when not from a syscall)
  std::string message;       // "CAN interface 'vcan0': <step>: <errno text> — <hint>"
  explicit operator bool() const noexcept { return kind != CanErrorKind::none; }
};

// The error for `step` (e.g. "socket(PF_CAN, SOCK_RAW, CAN_RAW)", "bind") failing with `err` on
// `iface`: the kind follows from err, the message names iface, step, errno text and a hint.
CanError make_open_error(std::string_view iface, std::string_view step, int err);

// ---- options ------------------------------------------------------------------------------------
enum class Timestamping : std::uint8_t {
  none,          // timestamp_ns = 0
  microseconds,  // SO_TIMESTAMP (struct timeval)
  nanoseconds,   // SO_TIMESTAMPNS (struct timespec)
};

struct CanSocketOptions {
  // Kernel receive filters (CAN_RAW_FILTER). Empty: every data frame. At most kMaxFilters.
  std::vector<CanFilter> filters;
  // false: no data frames at all (an empty kernel filter list), e.g. a send-only socket.
  bool receive_data_frames = true;
  // CAN_RAW_ERR_FILTER: error classes to receive as error frames (CanFrame::error). 0: none;
  // kAllErrorClasses: all (CAN_ERR_MASK).
  std::uint32_t error_mask = 0;
  // CAN_RAW_LOOPBACK: other sockets on this host see frames sent here (needed on vcan).
  bool local_loopback = true;
  // CAN_RAW_RECV_OWN_MSGS: this socket receives its own frames too.
  bool receive_own_messages = false;
  Timestamping timestamps = Timestamping::nanoseconds;
  // SO_RXQ_OVFL: count frames the kernel dropped because this socket's receive queue was full.
  bool drop_counter = true;
  // O_NONBLOCK on the descriptor (for users of fd() in their own poll/epoll). The calls of this
  // class never block beyond their deadline either way.
  bool non_blocking = true;
  // SO_RCVBUF / SO_SNDBUF in bytes; 0 keeps the kernel default. The kernel doubles the value and
  // applies its minimum.
  int receive_buffer_bytes = 0;
  int send_buffer_bytes = 0;
  // false: open fails with interface_down when the interface is not up. true: open succeeds and
  // the socket works once the interface comes up.
  bool allow_interface_down = false;

  static constexpr std::size_t kMaxFilters = 512;  // CAN_RAW_FILTER_MAX
  static constexpr std::uint32_t kAllErrorClasses = CAN_ERR_MASK;
};

// ---- RT results -----------------------------------------------------------------------------
enum class SendStatus : std::uint8_t {
  sent = 0,
  dropped,         // ENOBUFS / EAGAIN: queue or socket buffer full, frame not sent (tx_dropped)
  interface_down,  // ENETDOWN
  no_device,       // ENODEV / ENXIO: the interface is gone; reopen_non_rt()
  invalid_frame,   // len > 8, id out of range, error flag set: nothing was sent
  not_open,
  error,           // any other errno (error_number)
};
struct SendResult {
  SendStatus status = SendStatus::sent;
  int error_number = 0;
  bool ok() const noexcept { return status == SendStatus::sent; }
};

enum class ReceiveStatus : std::uint8_t {
  frame = 0,
  timeout,         // the deadline passed without a frame
  interface_down,  // ENETDOWN (reported once when the interface goes down)
  no_device,       // ENODEV: the interface was deleted; reopen_non_rt()
  not_open,
  error,           // any other errno, or a frame of unexpected size (EPROTO)
};
struct ReceiveResult {
  ReceiveStatus status = ReceiveStatus::timeout;
  int error_number = 0;
  bool ok() const noexcept { return status == ReceiveStatus::frame; }
};

std::string_view to_string(SendStatus s) noexcept;
std::string_view to_string(ReceiveStatus s) noexcept;

struct CanSocketStats {
  std::uint64_t tx_frames = 0;        // frames the kernel accepted
  std::uint64_t tx_dropped = 0;       // ENOBUFS / EAGAIN
  std::uint64_t tx_errors = 0;        // every other failed send (down, no device, invalid, errno)
  std::uint64_t rx_frames = 0;        // data and error frames received
  std::uint64_t rx_error_frames = 0;  // of which error frames
  std::uint64_t rx_errors = 0;        // failed receives (not timeouts)
  std::uint64_t rx_dropped = 0;       // cumulative kernel drops (SO_RXQ_OVFL), across reopen
};

// The clock of every deadline here is the one clock, hdtorque::monotonic_ns() (common/clock.h).
// monotonic_now_ns is its former name here, kept for the callers that still spell it so.
inline std::int64_t monotonic_now_ns() noexcept { return monotonic_ns(); }

// Conversions between CanFrame and the kernel's struct can_frame. to_kernel_frame returns false
// (and leaves `out` unspecified) for a frame that cannot be sent: len > 8, an 11-bit id > 0x7FF,
// a 29-bit id > 0x1FFFFFFF, or error = true.
bool to_kernel_frame(const CanFrame& in, struct can_frame& out) noexcept;
CanFrame from_kernel_frame(const struct can_frame& in) noexcept;

struct OpenResult;

class CanSocket {
 public:
  // Opens and binds a socket on `iface` (non-RT). On failure the result's socket is closed and
  // its error says why.
  static OpenResult open(std::string_view iface, const CanSocketOptions& options = {});

  CanSocket() = default;  // closed
  ~CanSocket();
  CanSocket(const CanSocket&) = delete;
  CanSocket& operator=(const CanSocket&) = delete;
  CanSocket(CanSocket&& other) noexcept;
  CanSocket& operator=(CanSocket&& other) noexcept;

  bool is_open() const noexcept { return fd_ >= 0; }
  int fd() const noexcept { return fd_; }
  const std::string& interface_name() const noexcept { return iface_; }
  int interface_index() const noexcept { return ifindex_; }
  const CanSocketOptions& options() const noexcept { return options_; }

  // Sends one frame without blocking. Any thread: the RT cycle's socket and the non-RT ones.
  SendResult send_from_any(const CanFrame& frame) noexcept;

  // Waits for one frame until CLOCK_MONOTONIC reaches deadline_ns (a deadline in the past still
  // takes a frame that is already queued). out is written only on kFrame.
  ReceiveResult receive_from_rt(CanFrame& out, std::int64_t deadline_ns) noexcept;
  // The same with a relative timeout (0: only what is already queued).
  ReceiveResult receive_for_from_rt(CanFrame& out, std::int64_t timeout_ns) noexcept;

  const CanSocketStats& stats() const noexcept { return stats_; }
  // Cumulative count of frames the kernel dropped for this socket (SO_RXQ_OVFL). Updated by every
  // received frame, so it shows drops once the next frame after them has been read.
  std::uint64_t rx_dropped() const noexcept { return stats_.rx_dropped; }

  // Non-RT: is the interface up (IFF_UP)? Sets *error when it cannot tell.
  bool interface_up_non_rt(CanError* error = nullptr) const;
  // Non-RT: closes and opens again on the same interface with the same options (after kNoDevice,
  // for example). Counters are kept. On failure the socket is closed.
  CanError reopen_non_rt();
  // Non-RT: "send on 'vcan0': frame dropped: ENOBUFS (No buffer space available) ..." etc.
  std::string describe_non_rt(SendResult result) const;
  std::string describe_non_rt(ReceiveResult result) const;

  void close() noexcept;

 private:
  ReceiveResult read_one_from_rt(CanFrame& out) noexcept;

  int fd_ = -1;
  int ifindex_ = 0;
  std::string iface_;
  CanSocketOptions options_;
  CanSocketStats stats_;
  std::uint32_t last_kernel_drops_ = 0;  // last SO_RXQ_OVFL value of the current descriptor
};

struct OpenResult {
  CanSocket socket;
  CanError error;
  bool ok() const noexcept { return !error && socket.is_open(); }
  explicit operator bool() const noexcept { return ok(); }
};

}  // namespace hdtorque::can
