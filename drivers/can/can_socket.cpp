#include "drivers/can/can_socket.h"

#include <fcntl.h>
#include <linux/can/raw.h>
#include <net/if_arp.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <utility>

#include "common/rt_annotations.h"

namespace hdtorque::can {
namespace {

constexpr std::int64_t kNsPerSec = 1'000'000'000;

std::string errno_text(int err) {
  const char* name = strerrorname_np(err);
  std::string s = name != nullptr ? name : ("errno " + std::to_string(err));
  s += " (";
  s += std::strerror(err);
  s += ")";
  return s;
}

std::string quoted(std::string_view iface) {
  std::string s = "CAN interface '";
  s += iface;
  s += "'";
  return s;
}

CanError invalid(std::string_view iface, std::string what) {
  return CanError{CanErrorKind::invalid_argument, 0, quoted(iface) + ": " + std::move(what)};
}

// What open() refuses before it creates a socket: the interface name and the option ranges
// (an empty error when they are usable).
CanError check_open_arguments(std::string_view iface, const CanSocketOptions& options) {
  if (iface.empty()) {
    return invalid(iface, "empty interface name");
  }
  if (iface.size() >= IFNAMSIZ) {
    return invalid(iface, "interface name longer than " + std::to_string(IFNAMSIZ - 1) + " characters");
  }
  if (iface.find_first_of("/ \t\n:") != std::string_view::npos) {
    return invalid(iface, "interface name contains '/', ':' or white space");
  }
  if (options.filters.size() > CanSocketOptions::kMaxFilters) {
    return invalid(iface, std::to_string(options.filters.size()) + " receive filters (at most " +
                              std::to_string(CanSocketOptions::kMaxFilters) + ")");
  }
  if (options.receive_buffer_bytes < 0 || options.send_buffer_bytes < 0) {
    return invalid(iface, "negative socket buffer size");
  }
  if ((options.error_mask & ~CAN_ERR_MASK) != 0U) {
    return invalid(iface, "error mask has bits outside CAN_ERR_MASK (0x1FFFFFFF)");
  }
  return {};
}

// The step of apply_socket_options() that failed and its errno (no step: all of them succeeded).
struct OptionFailure {
  std::string_view step;
  int err = 0;
};

// Sets `options` on the CAN_RAW socket `fd`, in this order: receive filters, error filter,
// loopback, own messages, timestamps, drop counter, buffer sizes, O_NONBLOCK; stops at the first
// call that fails.
OptionFailure apply_socket_options(int fd, const CanSocketOptions& options) {
  auto set = [&](int level, int name, const void* value, socklen_t len) {
    return ::setsockopt(fd, level, name, value, len) == 0 ? 0 : errno;
  };
  int err = 0;
  if (!options.receive_data_frames) {
    err = set(SOL_CAN_RAW, CAN_RAW_FILTER, nullptr, 0);
  } else if (!options.filters.empty()) {
    std::vector<struct can_filter> k;
    k.reserve(options.filters.size());
    for (const CanFilter& f : options.filters) k.push_back(to_kernel_filter(f));
    err = set(SOL_CAN_RAW, CAN_RAW_FILTER, k.data(), static_cast<socklen_t>(k.size() * sizeof(struct can_filter)));
  }
  if (err != 0) return OptionFailure{"setsockopt(CAN_RAW_FILTER)", err};

  const can_err_mask_t err_mask = options.error_mask;
  if ((err = set(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask)) != 0) {
    return OptionFailure{"setsockopt(CAN_RAW_ERR_FILTER)", err};
  }
  const int loopback = options.local_loopback ? 1 : 0;
  if ((err = set(SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loopback, sizeof loopback)) != 0) {
    return OptionFailure{"setsockopt(CAN_RAW_LOOPBACK)", err};
  }
  const int own = options.receive_own_messages ? 1 : 0;
  if ((err = set(SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own)) != 0) {
    return OptionFailure{"setsockopt(CAN_RAW_RECV_OWN_MSGS)", err};
  }
  const int one = 1;
  if (options.timestamps == Timestamping::nanoseconds) {
    if ((err = set(SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one)) != 0)
      return OptionFailure{"setsockopt(SO_TIMESTAMPNS)", err};
  } else if (options.timestamps == Timestamping::microseconds) {
    if ((err = set(SOL_SOCKET, SO_TIMESTAMP, &one, sizeof one)) != 0)
      return OptionFailure{"setsockopt(SO_TIMESTAMP)", err};
  }
  if (options.drop_counter) {
    if ((err = set(SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one)) != 0)
      return OptionFailure{"setsockopt(SO_RXQ_OVFL)", err};
  }
  if (options.receive_buffer_bytes > 0) {
    const int v = options.receive_buffer_bytes;
    if ((err = set(SOL_SOCKET, SO_RCVBUF, &v, sizeof v)) != 0) return OptionFailure{"setsockopt(SO_RCVBUF)", err};
  }
  if (options.send_buffer_bytes > 0) {
    const int v = options.send_buffer_bytes;
    if ((err = set(SOL_SOCKET, SO_SNDBUF, &v, sizeof v)) != 0) return OptionFailure{"setsockopt(SO_SNDBUF)", err};
  }
  if (options.non_blocking) {
    const int fl = ::fcntl(fd, F_GETFL);
    if (fl < 0) return OptionFailure{"fcntl(F_GETFL)", errno};
    if (::fcntl(fd, F_SETFL, fl | O_NONBLOCK) < 0) return OptionFailure{"fcntl(F_SETFL, O_NONBLOCK)", errno};
  }
  return {};
}

}  // namespace

// ---- names ------------------------------------------------------------------------------------
std::string_view to_string(CanErrorKind kind) noexcept {
  switch (kind) {
    case CanErrorKind::none: return "ok";
    case CanErrorKind::no_such_interface: return "no such interface";
    case CanErrorKind::not_can_interface: return "not a CAN interface";
    case CanErrorKind::interface_down: return "interface down";
    case CanErrorKind::no_kernel_support: return "no SocketCAN in this kernel";
    case CanErrorKind::permission: return "permission denied";
    case CanErrorKind::invalid_argument: return "invalid argument";
    case CanErrorKind::system: return "system error";
  }
  return "unknown";
}

std::string_view to_string(SendStatus s) noexcept {
  switch (s) {
    case SendStatus::sent: return "sent";
    case SendStatus::dropped: return "dropped (transmit queue full)";
    case SendStatus::interface_down: return "interface down";
    case SendStatus::no_device: return "interface gone";
    case SendStatus::invalid_frame: return "invalid frame";
    case SendStatus::not_open: return "socket not open";
    case SendStatus::error: return "error";
  }
  return "unknown";
}

std::string_view to_string(ReceiveStatus s) noexcept {
  switch (s) {
    case ReceiveStatus::frame: return "frame";
    case ReceiveStatus::timeout: return "timeout";
    case ReceiveStatus::interface_down: return "interface down";
    case ReceiveStatus::no_device: return "interface gone";
    case ReceiveStatus::not_open: return "socket not open";
    case ReceiveStatus::error: return "error";
  }
  return "unknown";
}

CanError make_open_error(std::string_view iface, std::string_view step, int err) {
  CanError e;
  e.error_number = err;
  std::string msg = quoted(iface);
  msg += ": ";
  msg += step;
  msg += ": ";
  msg += errno_text(err);
  switch (err) {
    case EAFNOSUPPORT:
    case EPROTONOSUPPORT:
      e.kind = CanErrorKind::no_kernel_support;
      msg += " - this kernel has no SocketCAN support (CONFIG_CAN / the can and can-raw modules "
             "are missing). On a machine with CAN modules: modprobe can-raw vcan. To run the "
             "vcan tests without kernel CAN use tools/vcan-run.sh, which boots user-mode Linux";
      break;
    case ENODEV:
    case ENXIO:
      e.kind = CanErrorKind::no_such_interface;
      msg += " - no such network interface (check `ip link show`; for a virtual bus: "
             "ip link add dev ";
      msg += iface;
      msg += " type vcan && ip link set up ";
      msg += iface;
      msg += ")";
      break;
    case ENETDOWN:
      e.kind = CanErrorKind::interface_down;
      msg += " - the interface is down (ip link set up ";
      msg += iface;
      msg += ")";
      break;
    case EPERM:
    case EACCES:
      e.kind = CanErrorKind::permission;
      msg += " - not permitted for this user or process (capabilities, seccomp or LSM policy)";
      break;
    case EINVAL:
      e.kind = CanErrorKind::invalid_argument;
      break;
    default:
      e.kind = CanErrorKind::system;
      break;
  }
  e.message = std::move(msg);
  return e;
}

// ---- frames -----------------------------------------------------------------------------------
bool to_kernel_frame(const CanFrame& in, struct can_frame& out) noexcept {
  if (in.error || in.len > CAN_MAX_DLEN) return false;
  if (in.extended ? in.id > CAN_EFF_MASK : in.id > CAN_SFF_MASK) return false;
  std::memset(&out, 0, sizeof out);
  out.can_id = in.id | (in.extended ? CAN_EFF_FLAG : 0U) | (in.rtr ? CAN_RTR_FLAG : 0U);
  out.len = in.len;
  if (!in.rtr) std::memcpy(out.data, in.data.data(), in.len);
  return true;
}

CanFrame from_kernel_frame(const struct can_frame& in) noexcept {
  CanFrame f;
  f.error = (in.can_id & CAN_ERR_FLAG) != 0U;
  f.extended = !f.error && (in.can_id & CAN_EFF_FLAG) != 0U;
  f.rtr = !f.error && (in.can_id & CAN_RTR_FLAG) != 0U;
  if (f.error) {
    f.id = in.can_id & CAN_ERR_MASK;
  } else {
    f.id = in.can_id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  }
  f.len = in.len > CAN_MAX_DLEN ? static_cast<std::uint8_t>(CAN_MAX_DLEN) : in.len;
  std::memcpy(f.data.data(), in.data, f.len);
  return f;
}

// ---- lifetime ---------------------------------------------------------------------------------
CanSocket::~CanSocket() { close(); }

CanSocket::CanSocket(CanSocket&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      ifindex_(std::exchange(other.ifindex_, 0)),
      iface_(std::move(other.iface_)),
      options_(std::move(other.options_)),
      stats_(other.stats_),
      last_kernel_drops_(other.last_kernel_drops_) {}

CanSocket& CanSocket::operator=(CanSocket&& other) noexcept {
  if (this != &other) {
    close();
    fd_ = std::exchange(other.fd_, -1);
    ifindex_ = std::exchange(other.ifindex_, 0);
    iface_ = std::move(other.iface_);
    options_ = std::move(other.options_);
    stats_ = other.stats_;
    last_kernel_drops_ = other.last_kernel_drops_;
  }
  return *this;
}

void CanSocket::close() noexcept {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

OpenResult CanSocket::open(std::string_view iface, const CanSocketOptions& options) {
  OpenResult r;
  r.socket.iface_ = std::string(iface);
  r.socket.options_ = options;

  if (CanError e = check_open_arguments(iface, options)) {
    r.error = std::move(e);
    return r;
  }

  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    r.error = make_open_error(iface, "socket(PF_CAN, SOCK_RAW, CAN_RAW)", errno);
    return r;
  }
  r.socket.fd_ = fd;
  auto fail = [&](std::string_view step, int err) {
    r.error = make_open_error(iface, step, err);
    r.socket.close();
    return std::move(r);
  };

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, iface.data(), iface.size());
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) return fail("interface lookup (SIOCGIFINDEX)", errno);
  r.socket.ifindex_ = ifr.ifr_ifindex;

  if (::ioctl(fd, SIOCGIFHWADDR, &ifr) < 0) return fail("interface type (SIOCGIFHWADDR)", errno);
  if (ifr.ifr_hwaddr.sa_family != ARPHRD_CAN) {
    r.error = CanError{CanErrorKind::not_can_interface, 0,
                       quoted(iface) + ": not a CAN interface (link type " +
                           std::to_string(ifr.ifr_hwaddr.sa_family) + ", CAN is " +
                           std::to_string(ARPHRD_CAN) + ")"};
    r.socket.close();
    return r;
  }

  if (const OptionFailure f = apply_socket_options(fd, options); !f.step.empty()) return fail(f.step, f.err);

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = r.socket.ifindex_;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) return fail("bind", errno);

  if (!options.allow_interface_down) {
    CanError why;
    if (!r.socket.interface_up_non_rt(&why)) {
      if (!why) why = make_open_error(iface, "interface state (IFF_UP)", ENETDOWN);
      r.error = std::move(why);
      r.socket.close();
      return r;
    }
  }
  return r;
}

CanError CanSocket::reopen_non_rt() {
  close();
  OpenResult r = open(iface_, options_);
  if (!r.ok()) return std::move(r.error);
  const CanSocketStats kept = stats_;
  fd_ = std::exchange(r.socket.fd_, -1);
  ifindex_ = r.socket.ifindex_;
  stats_ = kept;
  last_kernel_drops_ = 0;  // a new descriptor counts from zero
  return {};
}

bool CanSocket::interface_up_non_rt(CanError* error) const {
  if (fd_ < 0) {
    if (error != nullptr) *error = invalid(iface_, "socket not open");
    return false;
  }
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, iface_.data(), std::min(iface_.size(), sizeof ifr.ifr_name - 1));
  if (::ioctl(fd_, SIOCGIFFLAGS, &ifr) < 0) {
    if (error != nullptr) *error = make_open_error(iface_, "interface state (SIOCGIFFLAGS)", errno);
    return false;
  }
  const bool up = (ifr.ifr_flags & IFF_UP) != 0;
  if (!up && error != nullptr) *error = make_open_error(iface_, "interface state (IFF_UP)", ENETDOWN);
  return up;
}

// ---- RT path ----------------------------------------------------------------------------------
SendResult CanSocket::send_from_any(const CanFrame& frame) noexcept {
  HDT_RT_INTENDED_SYSCALL();  // the RT cycle's frame transmission (send)
  if (fd_ < 0) {
    ++stats_.tx_errors;
    return {SendStatus::not_open, EBADF};
  }
  struct can_frame k;
  if (!to_kernel_frame(frame, k)) {
    ++stats_.tx_errors;
    return {SendStatus::invalid_frame, EINVAL};
  }
  for (;;) {
    const ssize_t n = ::send(fd_, &k, sizeof k, MSG_DONTWAIT);
    if (n == static_cast<ssize_t>(sizeof k)) {
      ++stats_.tx_frames;
      return {SendStatus::sent, 0};
    }
    if (n >= 0) {  // a raw CAN socket sends whole frames or nothing
      ++stats_.tx_errors;
      return {SendStatus::error, EIO};
    }
    const int err = errno;
    switch (err) {
      case EINTR: continue;
      case ENOBUFS:
      case EAGAIN:
        ++stats_.tx_dropped;
        return {SendStatus::dropped, err};
      case ENETDOWN:
        ++stats_.tx_errors;
        return {SendStatus::interface_down, err};
      case ENODEV:
      case ENXIO:
        ++stats_.tx_errors;
        return {SendStatus::no_device, err};
      default:
        ++stats_.tx_errors;
        return {SendStatus::error, err};
    }
  }
}

ReceiveResult CanSocket::read_one_from_rt(CanFrame& out) noexcept {
  struct can_frame k;
  iovec iov{&k, sizeof k};
  // Room for one timestamp (timespec or timeval) and the drop counter.
  alignas(cmsghdr) unsigned char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  ssize_t n;
  do {
    n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
  } while (n < 0 && errno == EINTR);
  if (n < 0) {
    const int err = errno;
    if (err == EAGAIN || err == EWOULDBLOCK) return {ReceiveStatus::timeout, err};
    ++stats_.rx_errors;
    if (err == ENETDOWN) return {ReceiveStatus::interface_down, err};
    if (err == ENODEV || err == ENXIO) return {ReceiveStatus::no_device, err};
    return {ReceiveStatus::error, err};
  }
  if (n != static_cast<ssize_t>(sizeof k)) {
    ++stats_.rx_errors;
    return {ReceiveStatus::error, EPROTO};
  }
  CanFrame f = from_kernel_frame(k);
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(timespec))) {
      timespec ts;
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      f.timestamp_ns = static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + ts.tv_nsec;
    } else if (c->cmsg_type == SCM_TIMESTAMP && c->cmsg_len >= CMSG_LEN(sizeof(timeval))) {
      timeval tv;
      std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
      f.timestamp_ns = static_cast<std::int64_t>(tv.tv_sec) * kNsPerSec + static_cast<std::int64_t>(tv.tv_usec) * 1000;
    } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
      std::uint32_t drops;
      std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
      stats_.rx_dropped += static_cast<std::uint32_t>(drops - last_kernel_drops_);  // wraps like the kernel's
      last_kernel_drops_ = drops;
    }
  }
  ++stats_.rx_frames;
  if (f.error) ++stats_.rx_error_frames;
  out = f;
  return {ReceiveStatus::frame, 0};
}

ReceiveResult CanSocket::receive_from_rt(CanFrame& out, std::int64_t deadline_ns) noexcept {
  HDT_RT_INTENDED_SYSCALL();  // the RT cycle's frame reception (recvmsg, poll until the deadline)
  if (fd_ < 0) return {ReceiveStatus::not_open, EBADF};
  for (;;) {
    ReceiveResult r = read_one_from_rt(out);
    if (r.status != ReceiveStatus::timeout) return r;
    const std::int64_t left = deadline_ns - monotonic_ns();
    if (left <= 0) return {ReceiveStatus::timeout, 0};
    pollfd p{fd_, POLLIN, 0};
    const timespec ts{static_cast<time_t>(left / kNsPerSec), static_cast<long>(left % kNsPerSec)};
    const int rc = ::ppoll(&p, 1, &ts, nullptr);
    if (rc < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      ++stats_.rx_errors;
      return {ReceiveStatus::error, err};
    }
    if (rc == 0) return {ReceiveStatus::timeout, 0};
    if ((p.revents & POLLNVAL) != 0) {
      ++stats_.rx_errors;
      return {ReceiveStatus::error, EBADF};
    }
    // POLLIN: a frame; POLLERR: a pending socket error (ENETDOWN, ENODEV) that recvmsg reports.
  }
}

ReceiveResult CanSocket::receive_for_from_rt(CanFrame& out, std::int64_t timeout_ns) noexcept {
  return receive_from_rt(out, monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0));
}

// ---- text -------------------------------------------------------------------------------------
std::string CanSocket::describe_non_rt(SendResult result) const {
  std::string s = "send on '" + iface_ + "': ";
  switch (result.status) {
    case SendStatus::sent: return s + "sent";
    case SendStatus::dropped:
      s += "frame dropped, transmit queue or socket buffer full";
      break;
    case SendStatus::interface_down:
      s += "interface is down (ip link set up " + iface_ + ")";
      break;
    case SendStatus::no_device:
      s += "interface no longer exists; reopen the socket when it is back";
      break;
    case SendStatus::invalid_frame:
      return s + "invalid frame (len > 8, identifier out of range or error flag set); nothing sent";
    case SendStatus::not_open: return s + "socket is not open";
    case SendStatus::error: break;
  }
  if (result.error_number != 0) s += (result.status == SendStatus::error ? "" : ": ") + errno_text(result.error_number);
  return s;
}

std::string CanSocket::describe_non_rt(ReceiveResult result) const {
  std::string s = "receive on '" + iface_ + "': ";
  switch (result.status) {
    case ReceiveStatus::frame: return s + "frame";
    case ReceiveStatus::timeout: return s + "no frame before the deadline";
    case ReceiveStatus::interface_down:
      s += "interface went down (ip link set up " + iface_ + ")";
      break;
    case ReceiveStatus::no_device:
      s += "interface no longer exists; reopen the socket when it is back";
      break;
    case ReceiveStatus::not_open: return s + "socket is not open";
    case ReceiveStatus::error:
      if (result.error_number == EPROTO) return s + "received a frame of unexpected size (not classic CAN)";
      break;
  }
  if (result.error_number != 0)
    s += (result.status == ReceiveStatus::error ? "" : ": ") + errno_text(result.error_number);
  return s;
}

}  // namespace hdtorque::can
