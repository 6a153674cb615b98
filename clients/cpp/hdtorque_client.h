// hdtorque_client.h — C++17 client of hdtorqued's shared-memory torque exchange: stream a torque
// reference per cycle, read back the same cycle's measured torque, motor position and speed.
// Single header; standard library + POSIX only. The layout is the daemon's own
// (../../daemon/exchange/exchange_layout.h, itself dependency-free), included, never copied.
//
//   auto c = hdtorque::client::Client::open("axis0", "default");   // throws ClientError
//   if (auto cl = c.claim(); !cl.ok) { std::puts(cl.message.c_str()); return 1; }
//   for (;;) {
//     if (!c.wait_next_cycle(std::chrono::milliseconds(10))) continue;   // no new cycle yet
//     const hdtorque::exchange::State s = c.read_state();
//     c.write_reference(tau, 0.0, false);
//   }
//
// Claim: one client at a time writes the command block. claim() takes the claim when it is free or
// its holder's pid no longer exists (kill(pid, 0) == ESRCH; a zombie still counts as alive), and
// refuses, naming the holder, when another live process holds it. The daemon rejects commands whose
// client_pid is not the holder (counted as not_owner). The claim is released by release() and by
// the destructor; a killed client's claim is taken over by the next claim().
// Cycle wait: wait_next_cycle() polls StateBlock::cycle with short sleeps (poll_interval, default
// 50 µs): the RT side never makes a syscall, so it cannot wake a futex. Cost: up to one poll
// interval plus timer slack of delay after the state is published, and ~1/poll_interval wake-ups per
// second of CPU time on the client's core (about 2 % of a core at 50 µs on a desktop x86-64).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "../../daemon/exchange/exchange_layout.h"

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

class Client {
 public:
  // Maps /dev/shm/hdtorque.<instance>.<axis_name> and checks its header; throws ClientError with
  // the path and the reason.
  static Client open(const std::string& axis_name, const std::string& instance = "default") {
    const std::string name = exchange::segment_name(instance, axis_name);
    if (name.empty())
      throw ClientError("hdtorque client: instance '" + instance + "' / axis '" + axis_name +
                        "': names are 1..31 characters of A-Z a-z 0-9 _ -");
    const std::string path = "/dev/shm" + name;
    const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
    if (fd < 0) {
      const int e = errno;
      throw ClientError("hdtorque client: shm_open(" + path + "): " + std::strerror(e) +
                        (e == ENOENT ? " (is hdtorqued serving this axis?)"
                                     : e == EACCES ? " (join the segment's group)" : ""));
    }
    struct stat st {};
    if (::fstat(fd, &st) != 0 || static_cast<std::size_t>(st.st_size) < sizeof(exchange::Segment)) {
      ::close(fd);
      throw ClientError("hdtorque client: " + path + " is smaller than the layout (" +
                        std::to_string(sizeof(exchange::Segment)) + " bytes)");
    }
    void* p = ::mmap(nullptr, sizeof(exchange::Segment), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    const int e = errno;
    ::close(fd);
    if (p == MAP_FAILED) throw ClientError("hdtorque client: mmap(" + path + "): " + std::strerror(e));
    auto* seg = static_cast<exchange::Segment*>(p);
    if (const char* why = exchange::check_header(seg->header, axis_name)) {
      ::munmap(p, sizeof(exchange::Segment));
      throw ClientError("hdtorque client: " + path + ": " + why);
    }
    Client c;
    c.seg_ = seg;
    c.pid_ = static_cast<std::uint32_t>(::getpid());
    c.last_cycle_ = seg->state.cycle.load(std::memory_order_acquire);
    return c;
  }

  Client(Client&& o) noexcept { *this = std::move(o); }
  Client& operator=(Client&& o) noexcept {
    if (this != &o) {
      close();
      seg_ = std::exchange(o.seg_, nullptr);
      pid_ = o.pid_;
      seq_ = o.seq_;
      claimed_ = std::exchange(o.claimed_, false);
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
    std::atomic<std::uint32_t>& owner = seg_->command.owner_pid;
    std::uint32_t cur = owner.load(std::memory_order_acquire);
    for (int attempt = 0; attempt < 8; ++attempt) {
      if (cur == pid_) {
        claimed_ = true;
        r.ok = true;
        r.holder_pid = pid_;
        r.message = "claimed by this process (pid " + std::to_string(pid_) + ")";
        return r;
      }
      if (cur != 0 && alive(cur)) {
        r.holder_pid = cur;
        r.message = "command side held by live pid " + std::to_string(cur);
        return r;
      }
      // Free, or its holder is gone: take it (only one of several racing claimers succeeds).
      if (owner.compare_exchange_strong(cur, pid_, std::memory_order_acq_rel, std::memory_order_acquire)) cur = pid_;
    }
    r.holder_pid = cur;
    r.message = "claim contended, holder now pid " + std::to_string(cur);
    return r;
  }

  // Gives the claim back (no-op when not held).
  void release() noexcept {
    if (seg_ == nullptr || !claimed_) return;
    std::uint32_t me = pid_;
    seg_->command.owner_pid.compare_exchange_strong(me, 0, std::memory_order_acq_rel);
    claimed_ = false;
  }

  // True when the claim is ours (it is lost only if someone else takes it while we are alive,
  // which claim() never does).
  bool holds_claim() const noexcept {
    return claimed_ && seg_->command.owner_pid.load(std::memory_order_acquire) == pid_;
  }

  // Waits until the RT side publishes a cycle newer than the last one seen (by this call or by
  // read_state()); false on timeout.
  bool wait_next_cycle(std::chrono::nanoseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const std::uint64_t c = seg_->state.cycle.load(std::memory_order_acquire);
      if (c != last_cycle_) {
        last_cycle_ = c;
        return true;
      }
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) return false;
      std::this_thread::sleep_for(std::min<std::chrono::nanoseconds>(poll_interval_, deadline - now));
    }
  }

  // A whole copy of the newest state block (retries while a publication is in progress; the RT
  // side writes it in well under a microsecond). Throws ClientError when no whole copy is obtained
  // within 1 ms (a writer that died mid-publication).
  State read_state() {
    State s;
    const std::uint64_t t0 = monotonic_ns();
    while (!exchange::try_read_state(seg_->state, s)) {
      if (monotonic_ns() - t0 > 1'000'000) throw ClientError("hdtorque client: state block stays in mid-write (daemon gone?)");
      std::this_thread::yield();
    }
    // A state newer than the cycle wait_next_cycle() saw counts as seen (no second wake-up for it).
    if (s.cycle > last_cycle_) last_cycle_ = s.cycle;
    return s;
  }

  // Streams one command (client_seq + 1, stamped with CLOCK_MONOTONIC). False when the claim is not
  // ours (nothing written). ff_nm is sent with the feedforward flag; NaN/inf or values beyond the
  // daemon's torque limit are rejected there (counted in State::rejected).
  bool write_reference(double nm, double ff_nm = 0.0, bool afc_on = false) noexcept {
    if (!holds_claim()) return false;
    exchange::Command c;
    c.reference_nm = nm;
    c.feedforward_nm = ff_nm;
    c.flags = exchange::kFlagFeedforward | (afc_on ? exchange::kFlagAfcOn : 0u);
    c.client_pid = pid_;
    c.client_seq = seq_++;
    c.client_time_ns = monotonic_ns();
    exchange::write_command(seg_->command, c);
    return true;
  }

  std::uint64_t period_ns() const noexcept { return seg_->header.period_ns; }
  std::uint32_t pid() const noexcept { return pid_; }
  void set_poll_interval(std::chrono::nanoseconds d) noexcept { poll_interval_ = d; }
  exchange::Segment* segment() const noexcept { return seg_; }

 private:
  Client() = default;
  static bool alive(std::uint32_t pid) noexcept {
    return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
  }
  void close() noexcept {
    if (seg_ == nullptr) return;
    release();
    ::munmap(seg_, sizeof(exchange::Segment));
    seg_ = nullptr;
  }

  exchange::Segment* seg_ = nullptr;
  std::uint32_t pid_ = 0;
  std::uint64_t seq_ = 0;
  bool claimed_ = false;
  std::uint64_t last_cycle_ = 0;
  std::chrono::nanoseconds poll_interval_ = std::chrono::microseconds(50);
};

}  // namespace hdtorque::client
