// <hdtorque/client.h> — C++17 client of hdtorqued's shared-memory torque exchange: stream a torque
// reference per cycle, read back the same cycle's measured torque, motor position and speed.
// A public header (installed as <prefix>/include/hdtorque/client.h; CMake target hdtorque::client,
// pkg-config hdtorque-client); standard library + POSIX/Linux only, nothing to link. The layout is
// the daemon's own (<hdtorque/exchange.h>, itself dependency-free), included, never copied.
//
//   auto c = hdtorque::client::Client::open("axis0", "default");   // throws ClientError
//   if (auto cl = c.claim(); !cl.ok) { std::puts(cl.message.c_str()); return 1; }
//   for (;;) {
//     if (!c.wait_next_cycle(std::chrono::milliseconds(10))) continue;   // no new cycle yet
//     const hdtorque::exchange::State s = c.read_state();
//     c.write_reference(tau, 0.0, false);
//   }
//
// Transport: open() connects to the service's control socket (HDTORQUE_SOCKET, else the first of
// /run/hdtorque, $XDG_RUNTIME_DIR/hdtorque, /tmp/hdtorque-<uid> that answers, file hdtorqued.sock for
// instance "default", <instance>.sock otherwise), asks for the axis' state file ("exchange open")
// and receives its descriptor (SCM_RIGHTS): a sealed memfd, mapped read-only. The service checks
// the peer (SO_PEERCRED) before answering.
// Claim: claim() creates the command file (memfd_create with MFD_ALLOW_SEALING), maps it read-write,
// writes its header, seals it (F_SEAL_SHRINK | F_SEAL_GROW | F_SEAL_FUTURE_WRITE | F_SEAL_SEAL: no
// process, this one included, can then truncate it, punch a hole in it or map it writable again;
// this mapping keeps writing) and passes it with "exchange claim". The answer carries a random
// 64-bit token that every command carries. While a claim is held, every other claim (another
// process, another Client object in this one) is refused naming the holder, until the holder's
// lease expires: no fresh command for reference.lease_ms. release() and the destructor give it back.
// Cycle wait: wait_next_cycle() polls StateBlock::cycle with short sleeps (poll_interval, default
// 50 µs): the RT side never makes a syscall, so it cannot wake a futex. Cost: up to one poll
// interval plus timer slack of delay after the state is published, and ~1/poll_interval wake-ups per
// second of CPU time on the client's core (about 2 % of a core at 50 µs on a desktop x86-64).
// read_state() makes at most kReadAttempts seqlock attempts and never sleeps or spins longer.
#pragma once

#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <new>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "hdtorque/exchange.h"

namespace hdtorque::client {

using exchange::State;

class ClientError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ClaimResult {
  bool ok = false;
  std::uint32_t holder_pid = 0;  // who holds the claim now (ours when ok)
  std::string message;
};

inline std::uint64_t monotonic_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull + static_cast<std::uint64_t>(ts.tv_nsec);
}

// Seqlock attempts read_state() makes before it reports failure (the RT side writes the block in
// well under a microsecond, so two attempts fail only when the writer was preempted mid-write).
inline constexpr int kReadAttempts = 16;

namespace detail {

inline std::string errno_text(int e) { return std::strerror(e); }

// The control socket paths tried for `instance`, in order (HDTORQUE_SOCKET alone when set).
inline std::vector<std::string> socket_candidates(const std::string& instance) {
  if (const char* env = std::getenv("HDTORQUE_SOCKET"); env != nullptr && *env != '\0') return {env};
  const std::string file = instance == "default" ? "hdtorqued.sock" : instance + ".sock";
  std::vector<std::string> v{"/run/hdtorque/" + file};
  if (const char* x = std::getenv("XDG_RUNTIME_DIR"); x != nullptr && x[0] == '/') v.push_back(std::string(x) + "/hdtorque/" + file);
  v.push_back("/tmp/hdtorque-" + std::to_string(::getuid()) + "/" + file);
  return v;
}

inline int connect_to(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (path.size() >= sizeof a.sun_path) return -1;
  std::memcpy(a.sun_path, path.c_str(), path.size());
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const int e = errno;
    ::close(fd);
    errno = e;
    return -1;
  }
  timeval tv{5, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  return fd;
}

struct Reply {
  std::string status;  // the status line without '\n' ("OK ..." / "ERR kind ...")
  int fd = -1;         // a descriptor passed with the answer, or -1
  bool ok() const { return status.rfind("OK", 0) == 0; }
};

// One request (with `send_fd` attached when >= 0) and its answer, on a new connection to `path`.
inline Reply request(const std::string& path, const std::string& line, int send_fd = -1) {
  Reply r;
  const int s = connect_to(path);
  if (s < 0) {
    r.status = "ERR connect " + path + ": " + errno_text(errno);
    return r;
  }
  const std::string text = line + "\n";
  iovec iov{const_cast<char*>(text.data()), text.size()};
  msghdr m{};
  m.msg_iov = &iov;
  m.msg_iovlen = 1;
  alignas(cmsghdr) char cbuf[CMSG_SPACE(sizeof(int))] = {};
  if (send_fd >= 0) {
    m.msg_control = cbuf;
    m.msg_controllen = sizeof cbuf;
    cmsghdr* c = reinterpret_cast<cmsghdr*>(cbuf);
    c->cmsg_level = SOL_SOCKET;
    c->cmsg_type = SCM_RIGHTS;
    c->cmsg_len = CMSG_LEN(sizeof(int));
    std::memcpy(CMSG_DATA(c), &send_fd, sizeof(int));
  }
  if (::sendmsg(s, &m, MSG_NOSIGNAL) != static_cast<ssize_t>(text.size())) {
    r.status = "ERR send " + path + ": " + errno_text(errno);
    ::close(s);
    return r;
  }
  std::string all;
  for (;;) {
    char buf[512];
    alignas(cmsghdr) char rbuf[CMSG_SPACE(4 * sizeof(int))];
    iovec riov{buf, sizeof buf};
    msghdr rm{};
    rm.msg_iov = &riov;
    rm.msg_iovlen = 1;
    rm.msg_control = rbuf;
    rm.msg_controllen = sizeof rbuf;
    const ssize_t n = ::recvmsg(s, &rm, MSG_CMSG_CLOEXEC);
    if (n < 0 && errno == EINTR) continue;
    if (n >= 0) {
      for (cmsghdr* c = CMSG_FIRSTHDR(&rm); c != nullptr; c = CMSG_NXTHDR(&rm, c)) {
        if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SCM_RIGHTS) continue;
        const std::size_t k = (c->cmsg_len - CMSG_LEN(0)) / sizeof(int);
        for (std::size_t i = 0; i < k; ++i) {
          int f = -1;
          std::memcpy(&f, CMSG_DATA(c) + i * sizeof(int), sizeof f);
          if (r.fd < 0) r.fd = f; else ::close(f);
        }
      }
    }
    if (n <= 0) break;
    all.append(buf, static_cast<std::size_t>(n));
  }
  ::close(s);
  while (!all.empty() && all.back() == '\n') all.pop_back();
  const auto nl = all.rfind('\n');
  r.status = nl == std::string::npos ? all : all.substr(nl + 1);
  if (r.status.empty()) r.status = "ERR no answer from " + path;
  return r;
}

}  // namespace detail

// `nm` clipped to ±min(own_limit_nm, the axis' torque limit the service publishes in
// State::torque_limit_nm); the service's limit alone when own_limit_nm <= 0, own_limit_nm alone
// before the service's first publication (torque_limit_nm 0). Not finite -> 0: a command the
// service would reject as non_finite becomes zero torque, never a limit.
inline double clip_to_limit(double nm, double own_limit_nm, const State& s) noexcept {
  double lim = own_limit_nm > 0.0 ? own_limit_nm : s.torque_limit_nm;
  if (s.torque_limit_nm > 0.0 && s.torque_limit_nm < lim) lim = s.torque_limit_nm;
  if (!std::isfinite(nm) || !(lim > 0.0)) return 0.0;
  return nm > lim ? lim : (nm < -lim ? -lim : nm);
}

// Total rejected commands of a state (all reasons).
inline std::uint64_t rejected_total(const State& s) noexcept {
  std::uint64_t n = 0;
  for (std::size_t i = 0; i < exchange::kRejectCount; ++i) n += s.rejected[i];
  return n;
}

class Client {
 public:
  // Connects to the control socket (see above; `socket_path` overrides the search), receives the
  // axis' state file and checks its header; throws ClientError naming the socket and the reason.
  static Client open(const std::string& axis_name, const std::string& instance = "default",
                     const std::string& socket_path = "") {
    if (exchange::segment_name(instance, axis_name).empty())
      throw ClientError("hdtorque client: instance '" + instance + "' / axis '" + axis_name +
                        "': names are 1..31 characters of A-Z a-z 0-9 _ -");
    std::vector<std::string> paths = socket_path.empty() ? detail::socket_candidates(instance)
                                                         : std::vector<std::string>{socket_path};
    std::string tried;
    for (const std::string& path : paths) {
      detail::Reply r = detail::request(path, "exchange open axis=" + axis_name);
      if (r.status.rfind("ERR connect", 0) == 0) {
        tried += (tried.empty() ? "" : "; ") + r.status.substr(4);
        continue;
      }
      if (!r.ok() || r.fd < 0) {
        if (r.fd >= 0) ::close(r.fd);
        throw ClientError("hdtorque client: " + path + ": exchange open axis=" + axis_name + ": " +
                          (r.ok() ? std::string("no descriptor in the answer") : r.status));
      }
      void* p = ::mmap(nullptr, sizeof(exchange::Segment), PROT_READ, MAP_SHARED, r.fd, 0);
      const int e = errno;
      ::close(r.fd);
      if (p == MAP_FAILED) throw ClientError("hdtorque client: mmap(state file of " + axis_name + "): " + detail::errno_text(e));
      auto* seg = static_cast<exchange::Segment*>(p);
      if (const char* why = exchange::check_header(seg->header, axis_name)) {
        ::munmap(p, sizeof(exchange::Segment));
        throw ClientError("hdtorque client: state file of " + axis_name + ": " + why);
      }
      Client c;
      c.seg_ = seg;
      c.socket_ = path;
      c.axis_ = axis_name;
      c.instance_ = instance;
      c.pid_ = static_cast<std::uint32_t>(::getpid());
      c.last_cycle_ = seg->state.cycle.load(std::memory_order_acquire);
      return c;
    }
    throw ClientError("hdtorque client: no control socket answers (is hdtorqued running with instance '" + instance +
                      "'? set HDTORQUE_SOCKET to its control_socket.path): " + tried);
  }

  Client(Client&& o) noexcept { *this = std::move(o); }
  Client& operator=(Client&& o) noexcept {
    if (this != &o) {
      close();
      seg_ = std::exchange(o.seg_, nullptr);
      cmd_ = std::exchange(o.cmd_, nullptr);
      socket_ = std::move(o.socket_);
      axis_ = std::move(o.axis_);
      instance_ = std::move(o.instance_);
      pid_ = o.pid_;
      seq_ = o.seq_;
      token_ = std::exchange(o.token_, 0);
      last_cycle_ = o.last_cycle_;
      poll_interval_ = o.poll_interval_;
    }
    return *this;
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  ~Client() { close(); }

  ClaimResult claim() {
    ClaimResult r;
    if (cmd_ != nullptr) {
      r.ok = true;
      r.holder_pid = pid_;
      r.message = "claimed by this client (pid " + std::to_string(pid_) + ")";
      return r;
    }
    const std::string name = "hdtorque." + instance_ + "." + axis_ + ".command";
    const int fd = ::memfd_create(name.c_str(), MFD_CLOEXEC | MFD_ALLOW_SEALING);
    if (fd < 0) {
      r.message = "memfd_create: " + detail::errno_text(errno);
      return r;
    }
    void* p = MAP_FAILED;
    if (::ftruncate(fd, static_cast<off_t>(sizeof(exchange::CommandFileV4))) == 0)
      p = ::mmap(nullptr, sizeof(exchange::CommandFileV4), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (p == MAP_FAILED) {
      r.message = "command file: " + detail::errno_text(errno);
      ::close(fd);
      return r;
    }
    // Layout version 4: the command file carries the preview block (CommandFileV4).
    auto* cf = new (p) exchange::CommandFileV4{};  // the mapping is zero-filled: every word is 0 already
    exchange::Segment* cs = &cf->segment;
    cs->header.version.store(exchange::kLayoutVersion, std::memory_order_relaxed);
    cs->header.size = static_cast<std::uint32_t>(sizeof(exchange::CommandFileV4));
    cs->header.period_ns = seg_->header.period_ns;
    cs->header.creator_pid = pid_;
    std::memcpy(cs->header.axis_name, axis_.data(), std::min(axis_.size(), exchange::kAxisNameBytes - 1));
    cs->header.magic.store(exchange::kMagic, std::memory_order_release);
    if (::fcntl(fd, F_ADD_SEALS, static_cast<int>(exchange::kRequiredSeals)) != 0) {
      r.message = "F_ADD_SEALS on the command file: " + detail::errno_text(errno) + " (needs Linux 5.1 or later)";
      ::munmap(p, sizeof(exchange::CommandFileV4));
      ::close(fd);
      return r;
    }
    const detail::Reply rep = detail::request(socket_, "exchange claim axis=" + axis_, fd);
    ::close(fd);
    if (rep.fd >= 0) ::close(rep.fd);
    const auto tk = rep.status.find("token=");
    if (!rep.ok() || tk == std::string::npos) {
      ::munmap(p, sizeof(exchange::CommandFileV4));
      r.message = rep.status;
      const auto by = rep.status.find("claimed by pid ");
      if (by != std::string::npos) r.holder_pid = static_cast<std::uint32_t>(std::strtoul(rep.status.c_str() + by + 15, nullptr, 10));
      return r;
    }
    token_ = std::strtoull(rep.status.c_str() + tk + 6, nullptr, 16);
    cmd_ = cs;
    seq_ = 0;
    r.ok = true;
    r.holder_pid = pid_;
    r.message = rep.status.substr(3);
    return r;
  }

  // Gives the claim back (no-op when not held).
  void release() noexcept {
    if (cmd_ == nullptr) return;
    char tok[24];
    std::snprintf(tok, sizeof tok, "%016llx", static_cast<unsigned long long>(token_));
    try {
      (void)detail::request(socket_, "exchange release axis=" + axis_ + " token=" + tok);
    } catch (...) {
    }
    ::munmap(cmd_, sizeof(exchange::CommandFileV4));
    cmd_ = nullptr;
    token_ = 0;
  }

  // True while this client holds a claim it was given (the service may take it back when its
  // lease expires: the state's writer_pid then names another process).
  bool holds_claim() const noexcept { return cmd_ != nullptr; }
  std::uint64_t token() const noexcept { return token_; }

  // True once the RT side has published a cycle newer than the last one seen (by this call,
  // wait_next_cycle() or read_state()), and marks it seen; never waits, reads no clock, makes no
  // syscall: for a client that polls the axes of several buses in one loop.
  bool poll_next_cycle() noexcept {
    const std::uint64_t c = seg_->state.cycle.load(std::memory_order_acquire);
    if (c == last_cycle_) return false;
    last_cycle_ = c;
    return true;
  }

  // Waits until the RT side publishes a cycle newer than the last one seen (by this call,
  // poll_next_cycle() or read_state()); false on timeout.
  bool wait_next_cycle(std::chrono::nanoseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (poll_next_cycle()) return true;
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) return false;
      std::this_thread::sleep_for(std::min<std::chrono::nanoseconds>(poll_interval_, deadline - now));
    }
  }

  // One whole copy of the newest state block in `out`: at most kReadAttempts seqlock attempts, no
  // sleep, no unbounded spin; false when every attempt met a publication in progress.
  bool try_read_state(State& out) noexcept {
    for (int i = 0; i < kReadAttempts; ++i) {
      if (exchange::try_read_state(seg_->state, out)) {
        // A state newer than the cycle wait_next_cycle() saw counts as seen (no second wake-up for it).
        if (out.cycle > last_cycle_) last_cycle_ = out.cycle;
        return true;
      }
    }
    return false;
  }

  // try_read_state() that throws ClientError when no whole copy was obtained.
  State read_state() {
    State s;
    if (!try_read_state(s))
      throw ClientError("hdtorque client: state block in mid-write for " + std::to_string(kReadAttempts) +
                        " attempts (RT writer preempted, or the service gone)");
    return s;
  }

  // Streams one command (client_seq + 1, stamped with CLOCK_MONOTONIC, the claim's token). False
  // when no claim is held (nothing written). ff_nm is sent with the feedforward flag; NaN/inf or
  // values beyond the daemon's torque limit (State::torque_limit_nm) are rejected there (counted in
  // State::rejected): last_rejection() tells whether this command was.
  bool write_reference(double nm, double ff_nm = 0.0, bool afc_on = false) noexcept {
    return write(nm, ff_nm, afc_on, false, 0.0);
  }

  // As write_reference, with the reference's slope dr/dt [Nm/s] (layout version 4): the service
  // then lets the IMC follow r + (dr/dt) n T, n its reference delay in cycles (about 21 at 1 ms),
  // so that the torque is not late by the closed loop's delay (docs/client-interface.md). A
  // non-finite slope is rejected (non_finite) like a non-finite reference.
  bool write_reference_with_rate(double nm, double rate_nm_s, double ff_nm = 0.0, bool afc_on = false) noexcept {
    return write(nm, ff_nm, afc_on, true, rate_nm_s);
  }

 private:
  bool write(double nm, double ff_nm, bool afc_on, bool with_rate, double rate_nm_s) noexcept {
    if (cmd_ == nullptr) return false;
    // The rejection counters as they stand before this command: a counter that grows after the
    // write counts this command (the service counts a rejected command once).
    State before;
    bool got = false;  // not try_read_state(): a write does not count as having seen a cycle
    for (int i = 0; i < kReadAttempts && !got; ++i) got = exchange::try_read_state(seg_->state, before);
    if (got) {
      for (std::size_t i = 0; i < exchange::kRejectCount; ++i) rejected_at_write_[i] = before.rejected[i];
      have_rejected_at_write_ = true;
    } else {
      have_rejected_at_write_ = false;
    }
    exchange::Command c;
    c.reference_nm = nm;
    c.feedforward_nm = ff_nm;
    c.flags = exchange::kFlagFeedforward | (afc_on ? exchange::kFlagAfcOn : 0u) |
              (with_rate ? exchange::kFlagReferenceRate : 0u);
    c.client_pid = pid_;
    c.client_seq = seq_++;
    c.client_time_ns = monotonic_ns();
    c.token = token_;
    // The slope first, tied to the command by client_seq: the service uses it only with that command.
    exchange::Preview pv;
    pv.client_seq = c.client_seq;
    pv.reference_rate_nm_s = with_rate ? rate_nm_s : 0.0;
    exchange::write_preview(reinterpret_cast<exchange::CommandFileV4*>(cmd_)->preview, pv);
    exchange::write_command(cmd_->command, c);
    return true;
  }

 public:

  // Whether the service rejected the last command written (once it has read it, one cycle after the
  // write): the reason (exchange::reject_name() names it), or Reject::count when it was not rejected,
  // not yet read, or the state could not be read.
  exchange::Reject last_rejection() noexcept {
    State s;
    if (!have_rejected_at_write_ || !try_read_state(s)) return exchange::Reject::count;
    for (std::size_t i = 0; i < exchange::kRejectCount; ++i)
      if (s.rejected[i] > rejected_at_write_[i]) return static_cast<exchange::Reject>(i);
    return exchange::Reject::count;
  }

  std::uint64_t period_ns() const noexcept { return seg_->header.period_ns; }
  std::uint32_t pid() const noexcept { return pid_; }
  void set_poll_interval(std::chrono::nanoseconds d) noexcept { poll_interval_ = d; }
  // The state file (read-only mapping) and this client's command file (nullptr without a claim).
  const exchange::Segment* segment() const noexcept { return seg_; }
  exchange::Segment* command_segment() const noexcept { return cmd_; }
  const std::string& socket_path() const noexcept { return socket_; }

 private:
  Client() = default;
  void close() noexcept {
    if (seg_ == nullptr) return;
    release();
    ::munmap(const_cast<exchange::Segment*>(seg_), sizeof(exchange::Segment));
    seg_ = nullptr;
  }

  const exchange::Segment* seg_ = nullptr;
  exchange::Segment* cmd_ = nullptr;
  std::string socket_, axis_, instance_;
  std::uint32_t pid_ = 0;
  std::uint64_t seq_ = 0;
  std::uint64_t token_ = 0;
  std::uint64_t last_cycle_ = 0;
  std::uint64_t rejected_at_write_[exchange::kRejectCount] = {};
  bool have_rejected_at_write_ = false;
  std::chrono::nanoseconds poll_interval_ = std::chrono::microseconds(50);
};

}  // namespace hdtorque::client
