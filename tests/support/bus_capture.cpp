#include "tests/support/bus_capture.h"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>

#include "common/clock.h"

namespace hdtorque::test {

BusCapture::BusCapture(const std::string& iface, int receive_buffer_bytes)
    : iface_(iface), receive_buffer_bytes_(receive_buffer_bytes) {
  if (!open_socket()) {
    error_ += " on " + iface_ + ": " + std::strerror(errno);
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
    return;
  }
  frames_.reserve(1u << 18);
  thread_ = std::thread([this] { receive_loop(); });
}

bool BusCapture::open_socket() {
  fd_ = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd_ < 0) {
    error_ = "socket(PF_CAN, SOCK_RAW, CAN_RAW)";
    return false;
  }
  const int size = receive_buffer_bytes_;
  if (setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &size, sizeof size) != 0)
    setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
  const int on = 1;
  if (setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) {
    error_ = "setsockopt(SO_RXQ_OVFL)";
    return false;
  }
  if (setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0) {
    error_ = "setsockopt(SO_TIMESTAMPNS)";
    return false;
  }
  timeval tv{0, 100000};  // the thread looks at stop_ at least every 100 ms
  setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  const unsigned index = if_nametoindex(iface_.c_str());
  if (index == 0) {
    error_ = "if_nametoindex";
    return false;
  }
  sockaddr_can a{};
  a.can_family = AF_CAN;
  a.can_ifindex = static_cast<int>(index);
  if (bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    error_ = "bind";
    return false;
  }
  return true;
}

BusCapture::~BusCapture() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) close(fd_);
}

void BusCapture::settle(int timeout_ms) const {
  if (fd_ < 0) return;
  int quiet = 0;
  for (int waited = 0; waited < timeout_ms && quiet < 2; ++waited) {
    pollfd p{fd_, POLLIN, 0};
    const bool queued = poll(&p, 1, 0) > 0 && (p.revents & POLLIN) != 0;
    quiet = (!queued && in_flight_.load() == 0) ? quiet + 1 : 0;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

std::vector<CapturedFrame> BusCapture::frames() const {
  settle();
  std::lock_guard<std::mutex> lk(mu_);
  return frames_;
}

std::size_t BusCapture::size() const {
  settle();
  std::lock_guard<std::mutex> lk(mu_);
  return frames_.size();
}

std::uint32_t BusCapture::drops() const {
  std::lock_guard<std::mutex> lk(mu_);
  return frames_.empty() ? 0 : frames_.back().drops;
}

bool BusCapture::send(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  if (fd_ < 0 || bytes.size() > 8) return false;
  can_frame f{};
  f.can_id = id;
  f.can_dlc = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return write(fd_, &f, sizeof f) == static_cast<ssize_t>(sizeof f);
}

void BusCapture::receive_loop() {
  std::uint32_t drops = 0;
  while (!stop_) {
    can_frame f{};
    iovec iov{&f, sizeof f};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(std::uint32_t)) + CMSG_SPACE(sizeof(timespec))] = {};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = recvmsg(fd_, &msg, 0);
    if (n != static_cast<ssize_t>(sizeof f)) continue;  // timeout, or the interface is down
    ++in_flight_;
    CapturedFrame c;
    c.t_ns = monotonic_ns();
    // The kernel attaches the drop count only once it is non-zero; it never goes back.
    for (cmsghdr* h = CMSG_FIRSTHDR(&msg); h != nullptr; h = CMSG_NXTHDR(&msg, h)) {
      if (h->cmsg_level != SOL_SOCKET) continue;
      if (h->cmsg_type == SO_RXQ_OVFL) {
        std::memcpy(&drops, CMSG_DATA(h), sizeof drops);
      } else if (h->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts{};
        std::memcpy(&ts, CMSG_DATA(h), sizeof ts);
        c.kernel_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      }
    }
    c.drops = drops;
    c.extended = (f.can_id & CAN_EFF_FLAG) != 0;
    c.rtr = (f.can_id & CAN_RTR_FLAG) != 0;
    c.id = f.can_id & (c.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
    c.len = f.can_dlc;
    std::memcpy(c.data, f.data, sizeof c.data);
    {
      std::lock_guard<std::mutex> lk(mu_);
      frames_.push_back(c);
    }
    --in_flight_;
  }
}

bool is_sync(const CapturedFrame& f) { return f.id == 0x080 && !f.extended && !f.rtr && f.len <= 1; }

std::vector<SyncWindow> sync_windows(const std::vector<CapturedFrame>& frames, std::size_t from) {
  std::vector<SyncWindow> out;
  for (std::size_t i = from; i < frames.size(); ++i) {
    if (!is_sync(frames[i])) continue;
    if (!out.empty()) {
      out.back().end = i;
      out.back().complete = frames[out.back().sync].drops == frames[i].drops;
    }
    out.push_back({i, frames.size(), false});
  }
  return out;
}

}  // namespace hdtorque::test
