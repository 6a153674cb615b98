// Helpers for the operations tests: temp dirs, a recording fake ControlHandler, running programs.
#pragma once

#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "daemon/ctl/control_server.h"

namespace hdtorque::ctl::test {

class TempDir {
 public:
  TempDir() {
    std::string tmpl = "/tmp/hdt-ops-XXXXXX";
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Records every call; answers with `next_result` (success by default).
class FakeHandler : public ControlHandler {
 public:
  StatusReport status_non_rt() override {
    std::lock_guard lock(m);
    ++calls;
    ++status_calls;
    return status;
  }
  StatsReport stats_non_rt() override {
    std::lock_guard lock(m);
    ++calls;
    ++stats_calls;
    return stats;
  }
  CommandResult afc_non_rt(const AfcCommand& c) override {
    std::lock_guard lock(m);
    ++calls;
    afc = c;
    return next_result;
  }
  CommandResult reference_non_rt(const ReferenceCommand& c) override {
    std::lock_guard lock(m);
    ++calls;
    reference = c;
    return next_result;
  }
  CommandResult gain_non_rt(const GainCommand& c) override {
    std::lock_guard lock(m);
    ++calls;
    gain = c;
    if (throw_on_gain) throw std::runtime_error("boom");
    return next_result;
  }
  CommandResult record_non_rt(const RecordCommand& c) override {
    std::lock_guard lock(m);
    ++calls;
    record = c;
    return next_result;
  }
  CommandResult fault_reset_non_rt(const FaultResetCommand& c) override {
    std::lock_guard lock(m);
    ++calls;
    fault_reset = c;
    return next_result;
  }
  CommandResult identify_non_rt(const IdentifyCommand& c) override {
    std::lock_guard lock(m);
    ++calls;
    identify = c;
    return next_result;
  }

  int call_count() {
    std::lock_guard lock(m);
    return calls;
  }

  std::mutex m;
  int calls = 0, status_calls = 0, stats_calls = 0;
  bool throw_on_gain = false;
  CommandResult next_result = CommandResult::success();
  StatusReport status = sample_status();
  StatsReport stats = sample_stats();
  std::optional<AfcCommand> afc;
  std::optional<ReferenceCommand> reference;
  std::optional<GainCommand> gain;
  std::optional<RecordCommand> record;
  std::optional<FaultResetCommand> fault_reset;
  std::optional<IdentifyCommand> identify;

  static StatusReport sample_status() {
    StatusReport r;
    r.daemon_state = "running";
    r.version = "0.1.0";
    r.interface = "vcan0";
    r.uptime_s = 12.5;
    r.cycle.period_us = 1000;
    r.cycle.cycles = 12500;
    r.cycle.missed_tpdos = 3;
    r.cycle.wakeup = {1.0, 4.5, 30.0, 120.0};
    AxisStatus a;
    a.index = 0;
    a.node_id = 5;
    a.name = "joint \"1\"";
    a.nmt_state = "operational";
    a.cia402_state = "operation enabled";
    a.statusword = 0x0237;
    a.afc_kind = "dob";
    a.afc_state = "adapting";
    a.harmonics = {{2, 100.0, 0.75, 0.6, 0.45, false}, {4, 50.0, 0.125, 0.1, 0.075, true}};
    a.reference_kind = "constant";
    a.reference_nm = 3.25;
    a.torque_nm = 3.2;
    a.command_nm = 3.4;
    r.axes.push_back(a);
    AxisStatus b = a;
    b.index = 1;
    b.node_id = 6;
    b.name.clear();
    b.fault = true;
    b.fault_code = 0x2310;
    b.fault_text = "overcurrent";
    b.cia402_state = "fault";
    r.axes.push_back(b);
    r.faults_total = 1;
    r.recent_faults.push_back({7.25, 1, "emcy", 0x2310, "overcurrent"});
    return r;
  }
  static StatsReport sample_stats() {
    StatsReport s;
    s.cycle.cycles = 99;
    s.histograms.push_back({"wakeup_lateness", "us", {10, 20, 50}, {70, 20, 8, 1}});
    s.counters.push_back({"axis0.emcy", 2});
    return s;
  }
};

struct ProgramResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline std::string read_all_fd(int fd) {
  std::string s;
  char buf[4096];
  for (;;) {
    ssize_t n = ::read(fd, buf, sizeof buf);
    if (n > 0) {
      s.append(buf, static_cast<std::size_t>(n));
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      break;
    }
  }
  return s;
}

// Runs argv[0] with argv, stdin from `input`; optionally as another uid/gid (needs root).
// Only async-signal-safe calls happen between fork and exec.
inline ProgramResult run_program(const std::vector<std::string>& argv, std::optional<uid_t> uid = std::nullopt,
                                 std::optional<gid_t> gid = std::nullopt, const std::string& input = {}) {
  std::vector<char*> cargv;
  for (const auto& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  int out[2], err[2], in[2];
  if (::pipe2(out, O_CLOEXEC) != 0 || ::pipe2(err, O_CLOEXEC) != 0 || ::pipe2(in, O_CLOEXEC) != 0) {
    throw std::runtime_error("pipe failed");
  }
  pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(in[0], 0);
    ::dup2(out[1], 1);
    ::dup2(err[1], 2);
    if (gid) {
      gid_t g = *gid;
      if (::setgroups(1, &g) != 0 || ::setgid(g) != 0) ::_exit(126);
    }
    if (uid && ::setuid(*uid) != 0) ::_exit(126);
    ::execv(cargv[0], cargv.data());
    ::_exit(127);
  }
  ::close(out[1]);
  ::close(err[1]);
  ::close(in[0]);
  if (!input.empty()) {
    ssize_t n = ::write(in[1], input.data(), input.size());
    (void)n;
  }
  ::close(in[1]);
  ProgramResult r;
  // Read both pipes without deadlocking on a full one.
  pollfd p[2] = {{out[0], POLLIN, 0}, {err[0], POLLIN, 0}};
  int open_count = 2;
  while (open_count > 0) {
    if (::poll(p, 2, 20000) <= 0) break;
    for (int k = 0; k < 2; ++k) {
      if (p[k].fd < 0 || p[k].revents == 0) continue;
      char buf[4096];
      ssize_t n = ::read(p[k].fd, buf, sizeof buf);
      if (n > 0) {
        (k == 0 ? r.out : r.err).append(buf, static_cast<std::size_t>(n));
      } else {
        ::close(p[k].fd);
        p[k].fd = -1;
        --open_count;
      }
    }
  }
  for (auto& q : p) {
    if (q.fd >= 0) ::close(q.fd);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

// A raw client: connect, send exactly `bytes` (maybe without newline), optionally half-close,
// read the whole answer.
inline std::string raw_exchange(const std::string& path, const std::string& bytes, bool shutdown_write = true,
                                int timeout_ms = 5000) {
  int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size());
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return "connect failed: " + std::string(std::strerror(errno));
  }
  std::size_t off = 0;
  while (off < bytes.size()) {
    ssize_t n = ::send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server may stop reading early (too long)
    off += static_cast<std::size_t>(n);
  }
  if (shutdown_write) ::shutdown(fd, SHUT_WR);
  std::string resp;
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) break;
    char buf[4096];
    ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    resp.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return resp;
}

}  // namespace hdtorque::ctl::test
