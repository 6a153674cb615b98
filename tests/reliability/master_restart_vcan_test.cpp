// The master dies and is started again with the same command line, as systemd's Restart= does it:
// hd-vdrive (lockstep, 1 ms SYNC, node 1) and hdtorqued run as processes on vcan0; hdtorqued is killed
// with SIGKILL, so it leaves behind what a crash leaves (its control socket file, a half-written
// telemetry file, a drive that still holds its last command or has faulted on the SYNC loss).
// The second process must come back to control without any manual step, and must not send a torque
// other than zero before it has configured and enabled the drive itself. Everything is read from the
// test's own raw-socket capture of the bus (tests/support/bus_capture.h; receive stamps from
// CLOCK_MONOTONIC, settled before every read so that a frame the killed process sent is never counted
// as the new process's) and counted in SYNC cycles; wall-clock times are printed too, but under
// user-mode Linux they are not real.
// Also: the daemon's exit codes on fatal start-up errors against the unit's Restart= policy.
// Table row and numbers: docs/fault-matrix.md; restart behaviour: docs/operations.md.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/clock.h"
#include "tests/support/bus_capture.h"
#include "tests/support/child_process.h"
#include "tests/support/text_util.h"

namespace fs = std::filesystem;
using namespace hdtorque::test;

namespace {

const std::string kIface = "vcan0";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;

// The one clock, that of CapturedFrame::t_ns.
std::int64_t mono_ns() { return hdtorque::monotonic_ns(); }

// The demo daemon configuration with its control socket at `sock`.
std::string demo_config(const std::string& sock) {
  return apply_edits(slurp(kSrc + "/config/hdtorqued-demo.yaml"), {{"/tmp/hdtorqued-demo.sock", sock}},
                     "the demo config");
}

// is_sync (tests/support/bus_capture.h): SYNC, with or without a counter byte (cycle.sync_counter_overflow).
bool is_rpdo(const CapturedFrame& f) { return f.id == 0x201 && f.len == 4; }
bool is_tpdo(const CapturedFrame& f) { return f.id == 0x181 && f.len == 8; }
bool is_nmt(const CapturedFrame& f, std::uint8_t cs) { return f.id == 0 && f.len == 2 && f.data[0] == cs && f.data[1] == 1; }
bool is_emcy(const CapturedFrame& f, std::uint16_t code) { return f.id == 0x081 && f.len == 8 && f.u16(0) == code; }
std::int16_t rpdo_torque(const CapturedFrame& f) { return static_cast<std::int16_t>(f.u16(2)); }
bool operation_enabled(std::uint16_t sw) { return (sw & 0x6F) == 0x27; }

// What a new master process did on the bus, from the first frame after it was started.
struct Restart {
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
  std::size_t reset_comm = npos, first_sdo = npos, nmt_start = npos, first_sync = npos;
  std::size_t fault_reset_cw = npos, enable_cw = npos, oe_tpdo = npos, first_torque = npos;
  std::size_t rpdos_before_torque = 0, nonzero_before_enabled = 0, syncs_to_torque = 0;
  std::size_t rpdos_before_reset_comm = 0;
};

Restart trace_restart(const std::vector<CapturedFrame>& fs, std::size_t from) {
  Restart r;
  auto first = [](std::size_t& slot, std::size_t i) {
    if (slot == Restart::npos) slot = i;
  };
  bool enabled = false;  // this process sent enable operation and the drive then reported it
  for (std::size_t i = from; i < fs.size() && r.first_torque == Restart::npos; ++i) {
    const CapturedFrame& f = fs[i];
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
    bus_ = std::make_unique<BusCapture>(kIface);
    ASSERT_TRUE(bus_->ok()) << bus_->error();
  }
  void TearDown() override {
    daemon_.reset();
    drive_.reset();
    bus_.reset();
    if (HasFailure()) {
      for (const char* l : {"hdtorqued-1.log", "hdtorqued-2.log", "vdrive.log"})
        std::fprintf(stderr, "---- %s ----\n%s\n", l, slurp(at(l)).substr(0, 6000).c_str());
    } else {
      fs::remove_all(dir_);
    }
  }
  std::string at(const std::string& f) const { return (dir_ / f).string(); }

  // The demo configuration with the control socket in the test's directory.
  // edits: on top of the socket path (e.g. the drive's heartbeat consumer time and reaction).
  std::string write_daemon_config(const std::vector<std::pair<std::string, std::string>>& edits = {}) {
    EXPECT_TRUE(write_file(at("hdtorqued.yaml"), apply_edits(demo_config(sock_), edits, "the demo config")))
        << at("hdtorqued.yaml");
    return at("hdtorqued.yaml");
  }
  void start_drive(const std::string& sync_timeout_min_s) {
    const std::string s = apply_edits(slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml"),
                                      {{"plant_start: first_sync", "plant_start: enable"},
                                       {"sync_timeout_min_s: 10", "sync_timeout_min_s: " + sync_timeout_min_s}},
                                      "the vdrive config");
    ASSERT_FALSE(HasFailure()) << "test bug: the vdrive config template changed";
    ASSERT_TRUE(write_file(at("vdrive.yaml"), s)) << at("vdrive.yaml");
    drive_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", at("vdrive.yaml"), "--iface", kIface,
                                 "--scenario", kSrc + "/config/scenarios/quasi_constant.yaml",
                                 "--control-socket", at("vdrive.sock")},
        at("vdrive.log"));
    ASSERT_TRUE(wait_for([&] { return fs::exists(at("vdrive.sock")) || !drive_->alive(); }, 30));
    ASSERT_TRUE(drive_->alive()) << slurp(at("vdrive.log"));
  }
  // The same command line every time, as the unit's ExecStart= is.
  std::vector<std::string> daemon_argv() const {
    return {kBin + "/hdtorqued", "--config", at("hdtorqued.yaml"), "--telemetry", at("telemetry.csv")};
  }
  void start_daemon(int run) {
    daemon_ = std::make_unique<ChildProcess>(daemon_argv(), at("hdtorqued-" + std::to_string(run) + ".log"));
    ASSERT_TRUE(daemon_->started());
  }
  std::string status_json() {
    run_to_exit({kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "10000", "status", "--json"},
                at("status.json"), 30);
    return slurp(at("status.json"));
  }
  // Non-zero torque in RPDOs after `from`, at least n of them (the daemon is controlling).
  bool torque_rpdos_after(std::size_t from, std::size_t n) {
    const auto fs = bus_->frames();
    std::size_t k = 0;
    for (std::size_t i = from; i < fs.size(); ++i) k += is_rpdo(fs[i]) && rpdo_torque(fs[i]) != 0;
    return k >= n;
  }
  void under_control(std::size_t from) {
    ASSERT_TRUE(wait_for([&] { return torque_rpdos_after(from, 300) || !daemon_->alive(); }, 180))
        << "no control (300 RPDOs with a torque other than zero)";
    ASSERT_TRUE(daemon_->alive());
  }
  void record(const std::string& key, double v) {
    RecordProperty(key, std::to_string(v));
    std::printf("[measured] %s = %.1f\n", key.c_str(), v);
  }
  // Kills the running daemon like a crash does; returns the capture position after its death
  // (size() settles: what the dead process sent is before it).
  std::size_t crash_daemon() {
    daemon_->kill_and_reap();
    return bus_->size();
  }
  // Starts the second process and waits until it controls; returns its trace on the bus.
  Restart restart_and_trace(std::size_t from, std::int64_t& t_spawn) {
    t_spawn = mono_ns();
    start_daemon(2);
    EXPECT_TRUE(wait_for([&] { return torque_rpdos_after(from, 300) || !daemon_->alive(); }, 180))
        << "the restarted daemon did not come back to control";
    EXPECT_TRUE(daemon_->alive()) << "the restarted daemon exited";
    return trace_restart(bus_->frames(), from);
  }
  // What every restart must show: the new process configured and enabled the drive itself before it
  // sent torque, the control socket and the telemetry came back, the old run's recording is kept.
  void check_restart(const Restart& r, const std::vector<CapturedFrame>& fs, std::int64_t t_spawn) {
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
    const std::string log2 = slurp(at("hdtorqued-2.log"));
    EXPECT_EQ(log2.find("continuing without the control socket"), std::string::npos) << log2;
    ASSERT_TRUE(wait_for([&] { return status_json().find("\"daemon_state\":\"running\"") != std::string::npos; }, 60))
        << "status --json: " << slurp(at("status.json"));
    // The recording of the killed run was kept for the post-mortem; the new run records afresh.
    const std::string old_rec = slurp(at("telemetry.csv.1"));
    EXPECT_NE(old_rec.find("t_s,"), std::string::npos) << "the killed run's telemetry was not kept as telemetry.csv.1";
    // Rows of the killed run (it controlled for > 300 cycles; the writer's last unflushed rows die
    // with the process, so not all of them): a recording, not just a header.
    EXPECT_GT(std::count(old_rec.begin(), old_rec.end(), '\n'), 100) << "the kept recording is short";
    EXPECT_NE(log2.find("kept as " + at("telemetry.csv.1")), std::string::npos) << log2;
    EXPECT_TRUE(wait_for([&] { return slurp(at("telemetry.csv")).size() > 1000; }, 30))
        << "the new run does not record";
  }

  fs::path dir_;
  std::string sock_;
  std::unique_ptr<BusCapture> bus_;
  std::unique_ptr<ChildProcess> drive_, daemon_;
};

std::optional<std::size_t> find_after(const std::vector<CapturedFrame>& fs, std::size_t from,
                                      const std::function<bool(const CapturedFrame&)>& pred) {
  for (std::size_t i = from; i < fs.size(); ++i)
    if (pred(fs[i])) return i;
  return std::nullopt;
}

}  // namespace

TEST_F(MasterRestart, sigkill_then_restart_after_the_heartbeat_loss_fault_clears_it_and_resumes_control) {
  start_drive("10");
  // The drive's heartbeat consumer: 1 s without the master's heartbeat -> Fault (0x6007 = 1).
  write_daemon_config({{"drive_consumer_ms: 10000", "drive_consumer_ms: 1000"},
                       {"abort_connection_option: quick_stop", "abort_connection_option: fault"}});
  start_daemon(1);
  under_control(0);
  const std::size_t alive = bus_->size();  // a capture position while the daemon still controls
  const std::size_t dead = crash_daemon();
  ASSERT_TRUE(fs::exists(sock_)) << "test premise: a killed daemon leaves its control socket file";
  // The drive's 1 s runs from the last heartbeat; the mark `dead` comes after the process's end and the
  // capture's settling, which under load can take longer: the EMCY is looked for from `alive` on.
  std::optional<std::size_t> emcy;
  ASSERT_TRUE(wait_for([&] {
    emcy = find_after(bus_->frames(), alive, [](const CapturedFrame& f) { return is_emcy(f, 0x8130); });
    return emcy.has_value();
  }, 60)) << "the drive did not fault on the master's heartbeat loss (EMCY 0x8130)";
  std::printf("EMCY 0x8130 %s the capture mark taken after the kill\n", *emcy < dead ? "before" : "after");
  // Restart only once the drive has faulted, as systemd's RestartSec=2s would with this bound.
  std::int64_t t_spawn = 0;
  const std::size_t from = bus_->size();
  const Restart r = restart_and_trace(from, t_spawn);
  const auto fs = bus_->frames();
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
  const std::string log2 = slurp(at("hdtorqued-2.log"));
  EXPECT_NE(log2.find("0x8130"), std::string::npos) << "the inherited fault's code is not logged";
}

TEST_F(MasterRestart, sigkill_and_immediate_restart_sends_zero_torque_until_reconfigured_and_enabled) {
  start_drive("10");  // the drive's heartbeat consumer (demo: 10 s) has not timed out: it is still enabled
  write_daemon_config();
  start_daemon(1);
  under_control(0);
  // The command the drive holds from the dead process.
  const auto before = bus_->frames();
  std::int16_t held = 0;
  for (const auto& f : before)
    if (is_rpdo(f)) held = rpdo_torque(f);
  ASSERT_NE(held, 0) << "test premise: the drive holds a torque other than zero";
  const std::size_t dead = crash_daemon();
  std::int64_t t_spawn = 0;
  const Restart r = restart_and_trace(dead, t_spawn);
  const auto fs = bus_->frames();
  check_restart(r, fs, t_spawn);
  if (HasFatalFailure()) return;
  // Still before the drive's heartbeat consumer time: no EMCY 0x8130 before the new process reset it.
  EXPECT_FALSE(find_after(fs, dead, [](const CapturedFrame& f) { return is_emcy(f, 0x8130); }).value_or(fs.size()) < r.reset_comm)
      << "the drive's heartbeat consumer timed out before the restart: the case is not the one meant";
  record("held_command_per_mille_at_the_kill", held);
  // A drive may keep its held command through the NMT reset communication (0x6007 = 0): the new
  // process steps it down first, target torque 0 then controlword 0x0000 (disable voltage) over SDO,
  // before it touches the PDO mapping.
  const auto torque0 = find_after(fs, r.reset_comm, [](const CapturedFrame& f) {
    return f.id == 0x601 && f.len == 8 && f.data[0] == 0x2B && f.u16(1) == 0x6071 && f.u16(4) == 0;
  });
  const auto cw0 = find_after(fs, r.reset_comm, [](const CapturedFrame& f) {
    return f.id == 0x601 && f.len == 8 && f.data[0] == 0x2B && f.u16(1) == 0x6040 && f.u16(4) == 0;
  });
  const auto mapping = find_after(fs, r.reset_comm, [](const CapturedFrame& f) {
    return f.id == 0x601 && f.len == 8 && (f.u16(1) == 0x1400 || f.u16(1) == 0x1600);
  });
  ASSERT_TRUE(torque0 && cw0 && mapping) << "no step down (0x6071 = 0, 0x6040 = 0) after the reset";
  EXPECT_LT(*torque0, *cw0);
  EXPECT_LT(*cw0, *mapping);
}

TEST_F(MasterRestart, a_second_daemon_next_to_a_running_one_exits_1_before_touching_the_bus) {
  start_drive("10");
  write_daemon_config();
  start_daemon(1);
  under_control(0);
  const std::size_t mark = bus_->size();
  const std::string rec_before = slurp(at("telemetry.csv")).substr(0, 200);
  EXPECT_EQ(run_to_exit(daemon_argv(), at("hdtorqued-2.log"), 120), 1) << slurp(at("hdtorqued-2.log"));
  EXPECT_NE(slurp(at("hdtorqued-2.log")).find("another hdtorqued is running"), std::string::npos)
      << slurp(at("hdtorqued-2.log"));
  // The first one still controls, and the second sent nothing: no NMT, no SDO.
  ASSERT_TRUE(wait_for([&] { return torque_rpdos_after(mark, 200) || !daemon_->alive(); }, 120));
  EXPECT_TRUE(daemon_->alive());
  const auto fs = bus_->frames();
  for (std::size_t i = mark; i < fs.size(); ++i) {
    EXPECT_NE(fs[i].id, 0u) << "NMT frame after the second daemon started";
    EXPECT_NE(fs[i].id, 0x601u) << "SDO request after the second daemon started";
  }
  // Its telemetry file was not rotated away under the running daemon.
  EXPECT_FALSE(fs::exists(at("telemetry.csv.1")));
  EXPECT_EQ(slurp(at("telemetry.csv")).substr(0, 200), rec_before);
  EXPECT_NE(status_json().find("\"daemon_state\":\"running\""), std::string::npos) << slurp(at("status.json"));
}

// A fatal start-up error exits 1 (systemd restarts: Restart=on-failure), an invalid configuration
// exits 2 (RestartPreventExitStatus=2: restarting cannot help) — checked against the shipped unit.
TEST(MasterRestartPolicy, fatal_startup_error_exits_1_and_invalid_config_exits_2_as_the_unit_expects) {
  const std::string unit = slurp(kSrc + "/systemd/hdtorqued.service");
  ASSERT_NE(unit.find("\nRestart=on-failure\n"), std::string::npos);
  ASSERT_NE(unit.find("\nRestartPreventExitStatus=2\n"), std::string::npos);
  const fs::path dir = fs::temp_directory_path() / ("hdmr-exit-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const auto at = [&](const std::string& f) { return (dir / f).string(); };
  const std::string cfg = demo_config(at("ctl.sock"));
  ASSERT_TRUE(write_file(at("ok.yaml"), cfg));
  // No such CAN interface: the service cannot start, a restart may help (the interface may appear).
  EXPECT_EQ(run_to_exit({kBin + "/hdtorqued", "--config", at("ok.yaml"), "--iface", "hdtnone0"}, at("noiface.log"), 60), 1)
      << slurp(at("noiface.log"));
  EXPECT_NE(slurp(at("noiface.log")).find("hdtnone0"), std::string::npos) << "the interface is not named";
  // An invalid configuration: exit 2 from the daemon itself (and from ExecStartPre's --check-config).
  ASSERT_TRUE(write_file(at("bad.yaml"), apply_edits(cfg, {{"period_us: 1000", "period_us: -5"}}, "the demo config")));
  EXPECT_EQ(run_to_exit({kBin + "/hdtorqued", "--config", at("bad.yaml")}, at("bad.log"), 60), 2) << slurp(at("bad.log"));
  EXPECT_EQ(run_to_exit({kBin + "/hdtorqued", "--check-config", at("bad.yaml")}, at("check.log"), 60), 2)
      << slurp(at("check.log"));
  EXPECT_NE(slurp(at("bad.log")).find("cycle.period_us"), std::string::npos) << slurp(at("bad.log"));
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
