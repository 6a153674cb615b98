// The master dies and is started again with the same command line, as systemd's Restart= does it:
// hd-vdrive (lockstep, 1 ms SYNC, node 1) and hdtorqued run as processes on vcan0; hdtorqued is killed
// with SIGKILL, so it leaves behind what a crash leaves (its control socket file, a half-written
// telemetry file, a drive that still holds its last command or has faulted on the SYNC loss).
// The second process must come back to control without any manual step, and must not send a torque
// other than zero before it has configured and enabled the drive itself. Everything is read from the
// test's own raw-socket capture of the bus (receive stamps from CLOCK_MONOTONIC) and counted in SYNC
// cycles; wall-clock times are printed too, but under user-mode Linux they are not real.
// Also: the daemon's exit codes on fatal start-up errors against the unit's Restart= policy.
// Table row and numbers: docs/fault-matrix.md; restart behaviour: docs/operations.md.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;

namespace {

const std::string kIface = "vcan0";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

bool eventually(const std::function<bool()>& pred, int timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return pred();
}

// A child process with stdout+stderr in a file; killed (SIGKILL) when it goes out of scope.
class Child {
 public:
  Child(const std::vector<std::string>& argv, const std::string& log) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    if (posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid_ > 0) kill_and_reap();
  }
  pid_t pid() const { return pid_; }
  bool running() {
    if (pid_ <= 0) return false;
    int st = 0;
    if (waitpid(pid_, &st, WNOHANG) != pid_) return true;
    pid_ = -1;
    status_ = st;
    return false;
  }
  void kill_and_reap() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int st = 0;
    waitpid(pid_, &st, 0);
    status_ = st;
    pid_ = -1;
  }
  // Exit code when it exits within timeout_s (-1: killed by a signal or still running, then killed).
  int wait_exit(int timeout_s) {
    eventually([&] { return !running(); }, timeout_s);
    if (pid_ > 0) {
      kill_and_reap();
      return -1;
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
};

struct Frame {
  std::int64_t t_ns = 0;
  std::uint32_t id = 0;
  std::uint8_t len = 0;
  std::uint8_t data[8] = {};
  std::uint16_t u16(std::size_t at) const {
    return static_cast<std::uint16_t>(data[at] | (data[at + 1] << 8));
  }
};

// Every frame on the bus, stamped on receipt, from a raw socket read by a thread of its own.
class BusRecorder {
 public:
  BusRecorder() {
    fd_ = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd_ < 0) return;
    const int rcvbuf = 8 << 20;
    if (setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) != 0)
      setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    timeval tv{0, 100000};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(if_nametoindex(kIface.c_str()));
    if (bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      close(fd_);
      fd_ = -1;
      return;
    }
    reader_ = std::thread([this] {
      while (!quit_) {
        can_frame cf{};
        if (read(fd_, &cf, sizeof cf) != static_cast<ssize_t>(sizeof cf)) continue;
        ++in_flight_;
        Frame f;
        f.t_ns = mono_ns();
        f.id = cf.can_id & CAN_SFF_MASK;
        f.len = cf.can_dlc;
        std::memcpy(f.data, cf.data, sizeof f.data);
        {
          std::lock_guard<std::mutex> lk(mu_);
          frames_.push_back(f);
        }
        --in_flight_;
      }
    });
  }
  BusRecorder(const BusRecorder&) = delete;
  BusRecorder& operator=(const BusRecorder&) = delete;
  ~BusRecorder() {
    quit_ = true;
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  // snapshot() and count() first wait (at most 2 s) until the reader has taken everything the
  // kernel queued for the socket: under load the reader lags behind the bus, and a frame the old
  // process sent before SIGKILL must not be counted as the new process's.
  void settle() {
    int quiet = 0;
    for (int waited = 0; fd_ >= 0 && waited < 2000 && quiet < 2; ++waited) {
      pollfd p{fd_, POLLIN, 0};
      const bool queued = poll(&p, 1, 0) > 0 && (p.revents & POLLIN) != 0;
      quiet = (!queued && in_flight_.load() == 0) ? quiet + 1 : 0;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  std::vector<Frame> snapshot() {
    settle();
    std::lock_guard<std::mutex> lk(mu_);
    return frames_;
  }
  std::size_t count() {
    settle();
    std::lock_guard<std::mutex> lk(mu_);
    return frames_.size();
  }

 private:
  int fd_ = -1;
  std::atomic<bool> quit_{false};
  std::atomic<int> in_flight_{0};  // a frame read from the socket, not yet in frames_
  std::thread reader_;
  std::mutex mu_;
  std::vector<Frame> frames_;
};

// SYNC, with or without a counter byte (cycle.sync_counter_overflow).
bool is_sync(const Frame& f) { return f.id == 0x080 && f.len <= 1; }
bool is_rpdo(const Frame& f) { return f.id == 0x201 && f.len == 4; }
bool is_tpdo(const Frame& f) { return f.id == 0x181 && f.len == 8; }
bool is_nmt(const Frame& f, std::uint8_t cs) { return f.id == 0 && f.len == 2 && f.data[0] == cs && f.data[1] == 1; }
bool is_emcy(const Frame& f, std::uint16_t code) { return f.id == 0x081 && f.len == 8 && f.u16(0) == code; }
std::int16_t rpdo_torque(const Frame& f) { return static_cast<std::int16_t>(f.u16(2)); }
bool operation_enabled(std::uint16_t sw) { return (sw & 0x6F) == 0x27; }

// What a new master process did on the bus, from the first frame after it was started.
struct Restart {
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
  std::size_t reset_comm = npos, first_sdo = npos, nmt_start = npos, first_sync = npos;
  std::size_t fault_reset_cw = npos, enable_cw = npos, oe_tpdo = npos, first_torque = npos;
  std::size_t rpdos_before_torque = 0, nonzero_before_enabled = 0, syncs_to_torque = 0;
  std::size_t rpdos_before_reset_comm = 0;
};

Restart trace_restart(const std::vector<Frame>& fs, std::size_t from) {
  Restart r;
  auto first = [](std::size_t& slot, std::size_t i) {
    if (slot == Restart::npos) slot = i;
  };
  bool enabled = false;  // this process sent enable operation and the drive then reported it
  for (std::size_t i = from; i < fs.size() && r.first_torque == Restart::npos; ++i) {
    const Frame& f = fs[i];
    if (is_nmt(f, 0x82)) first(r.reset_comm, i);
    if (f.id == 0x601 && r.reset_comm != Restart::npos) first(r.first_sdo, i);
    if (is_nmt(f, 0x01)) first(r.nmt_start, i);
    if (is_sync(f) && r.nmt_start != Restart::npos) {
      first(r.first_sync, i);
      ++r.syncs_to_torque;
    }
    if (is_tpdo(f) && r.enable_cw != Restart::npos && operation_enabled(f.u16(0))) {
      first(r.oe_tpdo, i);
      enabled = true;
    }
    if (!is_rpdo(f)) continue;
    if (r.reset_comm == Restart::npos) ++r.rpdos_before_reset_comm;
    if ((f.u16(0) & 0x80) != 0) first(r.fault_reset_cw, i);
    if ((f.u16(0) & 0x8F) == 0x0F) first(r.enable_cw, i);
    if (rpdo_torque(f) != 0) {
      if (!enabled) ++r.nonzero_before_enabled;
      r.first_torque = i;
    } else {
      ++r.rpdos_before_torque;
    }
  }
  return r;
}

class MasterRestart : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface))
      GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    static int n = 0;
    dir_ = fs::temp_directory_path() / ("hdmr-" + std::to_string(getpid()) + "-" + std::to_string(++n));
    fs::create_directories(dir_);
    sock_ = at("ctl.sock");
    bus_ = std::make_unique<BusRecorder>();
    ASSERT_TRUE(bus_->ok()) << "raw CAN socket on " << kIface << ": " << std::strerror(errno);
  }
  void TearDown() override {
    daemon_.reset();
    drive_.reset();
    bus_.reset();
    if (HasFailure()) {
      for (const char* l : {"hdtorqued-1.log", "hdtorqued-2.log", "vdrive.log"})
        std::fprintf(stderr, "---- %s ----\n%s\n", l, read_text(at(l)).substr(0, 6000).c_str());
    } else {
      fs::remove_all(dir_);
    }
  }
  std::string at(const std::string& f) const { return (dir_ / f).string(); }

  // The demo configuration with the control socket in the test's directory.
  std::string write_daemon_config() {
    std::string s = read_text(kSrc + "/config/hdtorqued-demo.yaml");
    const std::string demo_sock = "/tmp/hdtorqued-demo.sock";
    const auto p = s.find(demo_sock);
    EXPECT_NE(p, std::string::npos) << "test bug: the demo config has no " << demo_sock;
    if (p != std::string::npos) s.replace(p, demo_sock.size(), sock_);
    std::ofstream(at("hdtorqued.yaml")) << s;
    return at("hdtorqued.yaml");
  }
  void start_drive(const std::string& sync_timeout_min_s) {
    std::string s = read_text(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    for (const auto& [a, b] : {std::pair<std::string, std::string>{"plant_start: first_sync", "plant_start: enable"},
                               {"sync_timeout_min_s: 10", "sync_timeout_min_s: " + sync_timeout_min_s}}) {
      const auto p = s.find(a);
      ASSERT_NE(p, std::string::npos) << "test bug: '" << a << "' not in the vdrive config";
      s.replace(p, a.size(), b);
    }
    std::ofstream(at("vdrive.yaml")) << s;
    drive_ = std::make_unique<Child>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", at("vdrive.yaml"), "--iface", kIface,
                                 "--scenario", kSrc + "/config/scenarios/quasi_constant.yaml",
                                 "--control-socket", at("vdrive.sock")},
        at("vdrive.log"));
    ASSERT_TRUE(eventually([&] { return fs::exists(at("vdrive.sock")) || !drive_->running(); }, 30));
    ASSERT_TRUE(drive_->running()) << read_text(at("vdrive.log"));
  }
  // The same command line every time, as the unit's ExecStart= is.
  std::vector<std::string> daemon_argv() const {
    return {kBin + "/hdtorqued", "--config", at("hdtorqued.yaml"), "--telemetry", at("telemetry.csv")};
  }
  void start_daemon(int run) {
    daemon_ = std::make_unique<Child>(daemon_argv(), at("hdtorqued-" + std::to_string(run) + ".log"));
    ASSERT_GT(daemon_->pid(), 0);
  }
  std::string status_json() {
    Child c({kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "10000", "status", "--json"}, at("status.json"));
    c.wait_exit(30);
    return read_text(at("status.json"));
  }
  // Non-zero torque in RPDOs after `from`, at least n of them (the daemon is controlling).
  bool torque_rpdos_after(std::size_t from, std::size_t n) {
    const auto fs = bus_->snapshot();
    std::size_t k = 0;
    for (std::size_t i = from; i < fs.size(); ++i) k += is_rpdo(fs[i]) && rpdo_torque(fs[i]) != 0;
    return k >= n;
  }
  void under_control(std::size_t from) {
    ASSERT_TRUE(eventually([&] { return torque_rpdos_after(from, 300) || !daemon_->running(); }, 180))
        << "no control (300 RPDOs with a torque other than zero)";
    ASSERT_TRUE(daemon_->running());
  }
  void record(const std::string& key, double v) {
    RecordProperty(key, std::to_string(v));
    std::printf("[measured] %s = %.1f\n", key.c_str(), v);
  }
  // Kills the running daemon like a crash does; returns the capture position after its death.
  std::size_t crash_daemon() {
    daemon_->kill_and_reap();
    return bus_->count();
  }
  // Starts the second process and waits until it controls; returns its trace on the bus.
  Restart restart_and_trace(std::size_t from, std::int64_t& t_spawn) {
    t_spawn = mono_ns();
    start_daemon(2);
    EXPECT_TRUE(eventually([&] { return torque_rpdos_after(from, 300) || !daemon_->running(); }, 180))
        << "the restarted daemon did not come back to control";
    EXPECT_TRUE(daemon_->running()) << "the restarted daemon exited";
    return trace_restart(bus_->snapshot(), from);
  }
  // What every restart must show: the new process configured and enabled the drive itself before it
  // sent torque, the control socket and the telemetry came back, the old run's recording is kept.
  void check_restart(const Restart& r, const std::vector<Frame>& fs, std::int64_t t_spawn) {
    ASSERT_NE(r.first_torque, Restart::npos) << "no RPDO with torque after the restart";
    EXPECT_EQ(r.rpdos_before_reset_comm, 0u) << "RPDOs before the new process reset the drive's communication";
    ASSERT_NE(r.reset_comm, Restart::npos) << "no NMT reset communication from the new process";
    ASSERT_NE(r.first_sdo, Restart::npos) << "no SDO configuration from the new process";
    ASSERT_NE(r.nmt_start, Restart::npos) << "no NMT start from the new process";
    ASSERT_NE(r.enable_cw, Restart::npos) << "no enable operation (controlword 0x0F) from the new process";
    ASSERT_NE(r.oe_tpdo, Restart::npos) << "the drive never reported operation enabled to the new process";
    EXPECT_LT(r.reset_comm, r.first_sdo);
    EXPECT_LT(r.first_sdo, r.nmt_start);
    EXPECT_LT(r.nmt_start, r.enable_cw);
    EXPECT_LT(r.enable_cw, r.oe_tpdo);
    EXPECT_LT(r.oe_tpdo, r.first_torque);
    EXPECT_EQ(r.nonzero_before_enabled, 0u) << "torque sent before the new process had enabled the drive";
    record("syncs_first_sync_to_first_torque_rpdo", static_cast<double>(r.syncs_to_torque));
    record("rpdos_at_zero_torque_before_the_first_torque", static_cast<double>(r.rpdos_before_torque));
    record("ms_start_to_nmt_reset_communication", static_cast<double>(fs[r.reset_comm].t_ns - t_spawn) * 1e-6);
    record("ms_start_to_first_torque_rpdo", static_cast<double>(fs[r.first_torque].t_ns - t_spawn) * 1e-6);
    record("ms_nmt_start_to_first_torque_rpdo",
           static_cast<double>(fs[r.first_torque].t_ns - fs[r.nmt_start].t_ns) * 1e-6);

    // The control socket the killed process left behind did not stop the new one.
    const std::string log2 = read_text(at("hdtorqued-2.log"));
    EXPECT_EQ(log2.find("continuing without the control socket"), std::string::npos) << log2;
    ASSERT_TRUE(eventually([&] { return status_json().find("\"daemon_state\":\"running\"") != std::string::npos; }, 60))
        << "status --json: " << read_text(at("status.json"));
    // The recording of the killed run was kept for the post-mortem; the new run records afresh.
    const std::string old_rec = read_text(at("telemetry.csv.1"));
    EXPECT_NE(old_rec.find("t_s,"), std::string::npos) << "the killed run's telemetry was not kept as telemetry.csv.1";
    // Rows of the killed run (it controlled for > 300 cycles; the writer's last unflushed rows die
    // with the process, so not all of them): a recording, not just a header.
    EXPECT_GT(std::count(old_rec.begin(), old_rec.end(), '\n'), 100) << "the kept recording is short";
    EXPECT_NE(log2.find("kept as " + at("telemetry.csv.1")), std::string::npos) << log2;
    EXPECT_TRUE(eventually([&] { return read_text(at("telemetry.csv")).size() > 1000; }, 30))
        << "the new run does not record";
  }

  fs::path dir_;
  std::string sock_;
  std::unique_ptr<BusRecorder> bus_;
  std::unique_ptr<Child> drive_, daemon_;
};

std::optional<std::size_t> find_after(const std::vector<Frame>& fs, std::size_t from,
                                      const std::function<bool(const Frame&)>& pred) {
  for (std::size_t i = from; i < fs.size(); ++i)
    if (pred(fs[i])) return i;
  return std::nullopt;
}

}  // namespace

TEST_F(MasterRestart, sigkill_then_restart_after_the_sync_loss_fault_clears_it_and_resumes_control) {
  start_drive("1");  // SYNC-loss bound max(10 x 1 ms, 1 s): the drive faults 1 s after the last SYNC
  write_daemon_config();
  start_daemon(1);
  under_control(0);
  const std::size_t dead = crash_daemon();
  ASSERT_TRUE(fs::exists(sock_)) << "test premise: a killed daemon leaves its control socket file";
  ASSERT_TRUE(eventually([&] { return find_after(bus_->snapshot(), dead, [](const Frame& f) { return is_emcy(f, 0x8700); }).has_value(); }, 60))
      << "the drive did not fault on the SYNC loss (EMCY 0x8700)";
  // Restart only once the drive has faulted, as systemd's RestartSec=2s would with this bound.
  std::int64_t t_spawn = 0;
  const std::size_t from = bus_->count();
  const Restart r = restart_and_trace(from, t_spawn);
  const auto fs = bus_->snapshot();
  check_restart(r, fs, t_spawn);
  if (HasFatalFailure()) return;
  // The drive was in Fault when the new process met it: the start-up sequence reset the fault
  // (rising edge of controlword bit 7) before it enabled.
  ASSERT_NE(r.fault_reset_cw, Restart::npos) << "no fault reset from the new process";
  EXPECT_LT(r.fault_reset_cw, r.enable_cw);
  bool fault_seen = false;
  for (std::size_t i = r.first_sync; i < r.fault_reset_cw; ++i)
    fault_seen = fault_seen || (is_tpdo(fs[i]) && (fs[i].u16(0) & 0x08) != 0);
  EXPECT_TRUE(fault_seen) << "the new process did not see the drive in Fault";
  record("syncs_first_sync_to_fault_reset", [&] {
    std::size_t n = 0;
    for (std::size_t i = r.first_sync; i <= r.fault_reset_cw; ++i) n += is_sync(fs[i]);
    return static_cast<double>(n);
  }());
  const std::string log2 = read_text(at("hdtorqued-2.log"));
  EXPECT_NE(log2.find("0x8700"), std::string::npos) << "the inherited fault's code is not logged";
}

TEST_F(MasterRestart, sigkill_and_immediate_restart_sends_zero_torque_until_reconfigured_and_enabled) {
  start_drive("10");  // the drive would fault only 10 s after the last SYNC: it is still enabled
  write_daemon_config();
  start_daemon(1);
  under_control(0);
  // The command the drive holds from the dead process.
  const auto before = bus_->snapshot();
  std::int16_t held = 0;
  for (const auto& f : before)
    if (is_rpdo(f)) held = rpdo_torque(f);
  ASSERT_NE(held, 0) << "test premise: the drive holds a torque other than zero";
  const std::size_t dead = crash_daemon();
  std::int64_t t_spawn = 0;
  const Restart r = restart_and_trace(dead, t_spawn);
  const auto fs = bus_->snapshot();
  check_restart(r, fs, t_spawn);
  if (HasFatalFailure()) return;
  // Still before the drive's own SYNC-loss bound: no EMCY 0x8700 before the new process reset it.
  EXPECT_FALSE(find_after(fs, dead, [](const Frame& f) { return is_emcy(f, 0x8700); }).value_or(fs.size()) < r.reset_comm)
      << "the drive faulted on the SYNC loss before the restart: the case is not the one meant";
  record("held_command_per_mille_at_the_kill", held);
  // What the drive did with its held command when the new master reset its communication: this
  // drive (hd-vdrive) faults (EMCY 0x8100) and removes torque; the new process then resets that fault.
  const bool comm_fault = find_after(fs, r.reset_comm, [](const Frame& f) { return is_emcy(f, 0x8100); }).has_value();
  std::printf("drive reaction to the NMT reset communication while enabled: %s\n",
              comm_fault ? "EMCY 0x8100, fault (reset by the new process)" : "no EMCY");
  EXPECT_TRUE(comm_fault) << "hd-vdrive is expected to fault when its communication is reset while enabled";
}

TEST_F(MasterRestart, a_second_daemon_next_to_a_running_one_exits_1_before_touching_the_bus) {
  start_drive("10");
  write_daemon_config();
  start_daemon(1);
  under_control(0);
  const std::size_t mark = bus_->count();
  const std::string rec_before = read_text(at("telemetry.csv")).substr(0, 200);
  Child second(daemon_argv(), at("hdtorqued-2.log"));
  EXPECT_EQ(second.wait_exit(120), 1) << read_text(at("hdtorqued-2.log"));
  EXPECT_NE(read_text(at("hdtorqued-2.log")).find("another hdtorqued is running"), std::string::npos)
      << read_text(at("hdtorqued-2.log"));
  // The first one still controls, and the second sent nothing: no NMT, no SDO.
  ASSERT_TRUE(eventually([&] { return torque_rpdos_after(mark, 200) || !daemon_->running(); }, 120));
  EXPECT_TRUE(daemon_->running());
  const auto fs = bus_->snapshot();
  for (std::size_t i = mark; i < fs.size(); ++i) {
    EXPECT_NE(fs[i].id, 0u) << "NMT frame after the second daemon started";
    EXPECT_NE(fs[i].id, 0x601u) << "SDO request after the second daemon started";
  }
  // Its telemetry file was not rotated away under the running daemon.
  EXPECT_FALSE(fs::exists(at("telemetry.csv.1")));
  EXPECT_EQ(read_text(at("telemetry.csv")).substr(0, 200), rec_before);
  EXPECT_NE(status_json().find("\"daemon_state\":\"running\""), std::string::npos) << read_text(at("status.json"));
}

// A fatal start-up error exits 1 (systemd restarts: Restart=on-failure), an invalid configuration
// exits 2 (RestartPreventExitStatus=2: restarting cannot help) — checked against the shipped unit.
TEST(MasterRestartPolicy, fatal_startup_error_exits_1_and_invalid_config_exits_2_as_the_unit_expects) {
  const std::string unit = read_text(kSrc + "/systemd/hdtorqued.service");
  ASSERT_NE(unit.find("\nRestart=on-failure\n"), std::string::npos);
  ASSERT_NE(unit.find("\nRestartPreventExitStatus=2\n"), std::string::npos);
  const fs::path dir = fs::temp_directory_path() / ("hdmr-exit-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::string cfg = read_text(kSrc + "/config/hdtorqued-demo.yaml");
  const std::string demo_sock = "/tmp/hdtorqued-demo.sock";
  cfg.replace(cfg.find(demo_sock), demo_sock.size(), (dir / "ctl.sock").string());
  std::ofstream((dir / "ok.yaml").string()) << cfg;
  // No such CAN interface: the service cannot start, a restart may help (the interface may appear).
  Child no_iface({kBin + "/hdtorqued", "--config", (dir / "ok.yaml").string(), "--iface", "hdtnone0"},
                 (dir / "noiface.log").string());
  EXPECT_EQ(no_iface.wait_exit(60), 1) << read_text((dir / "noiface.log").string());
  EXPECT_NE(read_text((dir / "noiface.log").string()).find("hdtnone0"), std::string::npos)
      << "the interface is not named";
  // An invalid configuration: exit 2 from the daemon itself (and from ExecStartPre's --check-config).
  std::string bad = cfg;
  bad.replace(bad.find("period_us: 1000"), 15, "period_us: -5");
  std::ofstream((dir / "bad.yaml").string()) << bad;
  Child invalid({kBin + "/hdtorqued", "--config", (dir / "bad.yaml").string()}, (dir / "bad.log").string());
  EXPECT_EQ(invalid.wait_exit(60), 2) << read_text((dir / "bad.log").string());
  Child check({kBin + "/hdtorqued", "--check-config", (dir / "bad.yaml").string()}, (dir / "check.log").string());
  EXPECT_EQ(check.wait_exit(60), 2) << read_text((dir / "check.log").string());
  EXPECT_NE(read_text((dir / "bad.log").string()).find("cycle.period_us"), std::string::npos)
      << read_text((dir / "bad.log").string());
  fs::remove_all(dir);
}

// The shipped unit under a real systemd (PID 1 of its own namespaces in the user-mode Linux guest):
// SIGKILL of the main process, systemd restarts it, control comes back; an invalid configuration
// and `systemctl stop`. The steps and what each asserts: tests/reliability/systemd_restart_vcan.sh.
TEST(MasterRestartSystemd, sigkill_of_the_main_process_is_restarted_by_systemd_and_control_comes_back) {
  const std::string cmd = "/bin/bash " + kSrc + "/tests/reliability/systemd_restart_vcan.sh " + kSrc + " " + kBin + " 2>&1";
  std::FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr) << cmd;
  std::string out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  const int st = pclose(p);
  const int rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::printf("%s\n", out.c_str());
  if (rc == 77) GTEST_SKIP() << out.substr(0, 300);
  EXPECT_EQ(rc, 0) << "see the output above";
}
