// The fault matrix over a real SocketCAN bus (vcan0): hdtorqued and hd-vdrive (lockstep, 1 ms SYNC) run
// as processes; faults come from signals (SIGKILL/SIGSTOP/SIGCONT), the drive's control socket, a raw
// CAN socket opened by the test, cangen and `ip link`. Every reaction is measured in SYNC cycles from
// the test's own capture of the bus (a raw socket, tests/support/bus_capture.h; intervals from the
// kernel's receive time stamps) and printed and recorded as a GoogleTest property. Time under
// user-mode Linux is not real, so bounds are in cycles where the daemon counts cycles, and generous
// where the drive counts wall time.
// Table of faults, reactions and commands: docs/fault-matrix.md.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/bus_capture.h"
#include "tests/support/child_process.h"
#include "tests/support/telemetry_csv.h"
#include "tests/support/text_util.h"
#include "tests/support/vdrive_control.h"

namespace fs = std::filesystem;
using namespace hdtorque::test;

namespace {

const std::string kIface = "vcan0";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;
constexpr int kMaxMissed = 3;  // cycle.max_missed_tpdos of config/hdtorqued-demo.yaml

// Per SYNC cycle (from one SYNC to the next): TPDO of node 1 seen, and the RPDO's target torque.
// The demo configuration sends the SYNC with a counter (1 byte) and maps the drive's sample counter
// (the counter of the SYNC on which TPDO1's values were taken) into TPDO2 0x281: a TPDO1 is fresh
// when a TPDO2 of the cycle carries this SYNC's counter (the daemon pairs each TPDO2 with the TPDO1
// before it, skips late pairs and keeps waiting for the fresh one).
struct Cycle {
  std::size_t sync_index = 0;  // into the frame vector
  std::int64_t t_ns = 0;
  bool tpdo = false;
  bool rpdo = false;
  std::int16_t torque = 0;
  int sync_counter = -1;       // -1: SYNC without counter
  int lateness_min = -1;       // over the cycle's TPDO2s: SYNCs between the sample's SYNC and this one
  // A TPDO whose values were sampled on this cycle's SYNC (without counter: any TPDO1).
  bool fresh() const { return tpdo && (sync_counter < 0 || lateness_min == 0); }
  // The age of the newest sample of the cycle in SYNCs (0 = fresh, -1 = no sample counter).
  int lateness() const { return tpdo ? lateness_min : -1; }
};

std::vector<Cycle> cycles(const std::vector<CapturedFrame>& fs, std::size_t from = 0) {
  std::vector<Cycle> out;
  for (std::size_t i = from; i < fs.size(); ++i) {
    const CapturedFrame& f = fs[i];
    if (is_sync(f)) {
      Cycle c;
      c.sync_index = i;
      c.t_ns = f.kernel_ns;
      if (f.len == 1) c.sync_counter = f.data[0];
      out.push_back(c);
    } else if (!out.empty() && f.id == 0x181 && f.len == 8) {
      out.back().tpdo = true;
    } else if (!out.empty() && f.id == 0x281 && f.len == 1 && out.back().sync_counter > 0 && f.data[0] > 0) {
      const int l = (out.back().sync_counter - f.data[0] + 240) % 240;  // demo: overflow 240
      if (out.back().lateness_min < 0 || l < out.back().lateness_min) out.back().lateness_min = l;
    } else if (!out.empty() && f.id == 0x201 && f.len == 4) {
      out.back().rpdo = true;
      out.back().torque = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8));
    }
  }
  return out;
}

// Torque was being applied before cycle k: one of the 5 commands before it is not 0 per mille (a
// single 0 is a legitimate command, the command passes through zero about once a second).
bool applying_torque_before(const std::vector<Cycle>& cs, std::size_t k) {
  for (std::size_t j = k >= 5 ? k - 5 : 0; j < k && j < cs.size(); ++j)
    if (cs[j].rpdo && cs[j].torque != 0) return true;
  return false;
}

// The invariant of every test: after more than max_missed_tpdos cycles without a fresh TPDO (none, or
// one sampled on an earlier SYNC), no RPDO carries a torque other than zero. Returns the number of
// violations (and prints the first).
int stale_command_violations(const std::vector<Cycle>& cs) {
  int missed = 0, bad = 0;
  for (std::size_t k = 0; k < cs.size(); ++k) {
    missed = cs[k].fresh() ? 0 : missed + 1;
    if (missed > kMaxMissed && cs[k].rpdo && cs[k].torque != 0) {
      if (bad++ == 0)
        std::printf("stale command: cycle %zu, %d cycles without a fresh TPDO, target torque %d per mille\n", k,
                    missed, cs[k].torque);
    }
  }
  return bad;
}

class FaultMatrix : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface))
      GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    static int n = 0;
    dir_ = fs::temp_directory_path() / ("hdfm-" + std::to_string(getpid()) + "-" + std::to_string(++n));
    fs::create_directories(dir_);
    sock_ = (dir_ / "ctl.sock").string();
    cap_ = std::make_unique<BusCapture>(kIface);
    ASSERT_TRUE(cap_->ok()) << cap_->error();
  }
  void TearDown() override {
    daemon_.reset();
    drive_.reset();
    cap_.reset();
    if (::testing::Test::HasFailure()) {
      std::fprintf(stderr, "---- hdtorqued log ----\n%s\n---- hd-vdrive log ----\n%s\n",
                   slurp(log("hdtorqued")).substr(0, 8000).c_str(), slurp(log("vdrive")).substr(0, 3000).c_str());
    } else {
      fs::remove_all(dir_);
    }
  }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }
  std::string log(const std::string& name) const { return path(name + ".log"); }

  std::string daemon_config(const std::vector<std::pair<std::string, std::string>>& edits) {
    std::string s = slurp(kSrc + "/config/hdtorqued-demo.yaml");
    replace_all(s, "/tmp/hdtorqued-demo.sock", sock_);
    const std::string p = path("hdtorqued.yaml");
    EXPECT_TRUE(write_file(p, apply_edits(s, edits, "the demo config"))) << p;
    return p;
  }
  void start_drive(const std::vector<std::pair<std::string, std::string>>& edits = {}) {
    std::string s = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    replace_all(s, "plant_start: first_sync", "plant_start: enable");
    EXPECT_TRUE(write_file(path("vdrive.yaml"), apply_edits(s, edits, "the vdrive config")));
    drive_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--iface", kIface,
                                 "--scenario", kSrc + "/config/scenarios/quasi_constant.yaml",
                                 "--control-socket", path("vdrive.sock")},
        log("vdrive"));
    ASSERT_TRUE(wait_for([&] { return fs::exists(path("vdrive.sock")) || !drive_->alive(); }, 30));
    ASSERT_TRUE(drive_->alive()) << slurp(log("vdrive"));
  }
  void start_daemon(const std::string& cfg) {
    daemon_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--config", cfg, "--telemetry", path("telemetry.csv")},
        log("hdtorqued"));
  }
  bool daemon_log_has(const std::string& text) const {
    return slurp(log("hdtorqued")).find(text) != std::string::npos;
  }
  // Cycles in which the daemon applied a torque command (telemetry column `controlling`).
  std::size_t controlling_rows() const { return read_telemetry_csv(path("telemetry.csv")).controlling_rows(); }
  // From the daemon's own telemetry (one row per cycle): the longest run of cycles with tpdo_missed = 1,
  // the cycles from its start to the first row with u_nm = 0 (0 if none), and the rows where more than
  // max_missed_tpdos consecutive misses still carry a command (stale). Skips rows not under way yet.
  struct TelemetryLoss {
    std::size_t longest = 0, to_zero = 0, stale_rows = 0;
  };
  TelemetryLoss telemetry_loss() const {
    const TelemetryCsv c = read_telemetry_csv(path("telemetry.csv"));
    TelemetryLoss r;
    if (!c.has("u_nm") || !c.has("tpdo_missed")) return r;
    std::size_t run = 0;
    bool zero_seen = false;
    for (std::size_t i = 0; i < c.rows.size(); ++i) {
      const bool missed = c.at(i, "tpdo_missed") > 0.5;
      const bool zero = c.at(i, "u_nm") == 0.0;
      if (!missed) { run = 0; zero_seen = false; continue; }
      ++run;
      if (run > static_cast<std::size_t>(kMaxMissed) && !zero) ++r.stale_rows;
      if (zero && !zero_seen) {
        zero_seen = true;
        if (run > r.longest || r.to_zero == 0) r.to_zero = run;
      }
      r.longest = std::max(r.longest, run);
    }
    return r;
  }
  void under_control(std::size_t rows = 300) {
    ASSERT_TRUE(wait_for([&] { return controlling_rows() > rows || !daemon_->alive(); }, 180))
        << "never under control";
    ASSERT_TRUE(daemon_->alive());
  }
  // A capture mark followed by `n` whole cycles (SYNC, TPDO and RPDO seen after it). A fault injected
  // after this returns cannot reach back into those cycles, so they show the state before it. The
  // capture runs behind the bus (under user-mode Linux by several cycles): with a mark taken just
  // before the injection, the first cycle after the mark can already be hit, and a run of missed
  // cycles starting there has no cycle before it to compare with (one CI run failed that way).
  std::size_t mark_with_cycles_before_a_fault(std::size_t n = 5) {
    const std::size_t mark = cap_->size();
    EXPECT_TRUE(wait_for([&] {
      const auto cs = cycles(cap_->frames(), mark);
      if (cs.size() <= n) return false;
      for (std::size_t k = 0; k < n; ++k)
        if (!cs[k].tpdo || !cs[k].rpdo) return false;
      return true;
    }, 60)) << "no " << n << " whole cycles on the bus after the mark";
    return mark;
  }
  void resumes_control(int timeout_s = 120) {
    const std::size_t before = controlling_rows();
    ASSERT_TRUE(wait_for([&] { return controlling_rows() > before + 200 || !daemon_->alive(); }, timeout_s))
        << "control not resumed";
    ASSERT_TRUE(daemon_->alive());
  }
  std::string vdrive_command(const std::string& cmd) {
    const std::string answer = hdtorque::test::vdrive_command(path("vdrive.sock"), cmd);
    EXPECT_EQ(answer.rfind("ok", 0), 0u) << "vdrive '" << cmd << "': " << answer;
    return answer;
  }
  std::string status_json() {
    const std::string out = path("status.json");
    run_to_exit({kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "10000", "status", "--json"}, out);
    return slurp(out);
  }
  std::string stats_json() {
    const std::string out = path("stats.json");
    run_to_exit({kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "10000", "stats", "--json"}, out);
    return slurp(out);
  }
  void record(const std::string& key, double value) {
    RecordProperty(key, std::to_string(value));
    std::printf("[measured] %s = %.1f\n", key.c_str(), value);
  }

  fs::path dir_;
  std::string sock_;
  std::unique_ptr<BusCapture> cap_;
  std::unique_ptr<ChildProcess> daemon_, drive_;
};

// SDO traffic of node 1 for one object, from the capture: the master's requests (initiate upload or
// download) and aborts, and the drive's answers.
struct SdoEvent {
  enum Kind { request, master_abort, answer } kind = request;
  std::int64_t t_ns = 0;
  std::uint32_t code = 0;  // abort code
};
std::vector<SdoEvent> sdo_events(const std::vector<CapturedFrame>& fs, std::uint16_t index, std::uint8_t sub) {
  std::vector<SdoEvent> out;
  for (const auto& f : fs) {
    if ((f.id != 0x601 && f.id != 0x581) || f.len != 8) continue;
    if ((f.data[1] | (f.data[2] << 8)) != index || f.data[3] != sub) continue;
    SdoEvent e;
    e.t_ns = f.kernel_ns;
    if (f.id == 0x581) {
      e.kind = SdoEvent::answer;
    } else if (f.data[0] == 0x80) {
      e.kind = SdoEvent::master_abort;
      e.code = static_cast<std::uint32_t>(f.data[4] | (f.data[5] << 8) | (f.data[6] << 16)) |
               (static_cast<std::uint32_t>(f.data[7]) << 24);
    } else if ((f.data[0] & 0xE0) == 0x20 || (f.data[0] & 0xE0) == 0x40) {
      e.kind = SdoEvent::request;
    } else {
      continue;
    }
    out.push_back(e);
  }
  return out;
}
std::size_t count_frames(const std::vector<CapturedFrame>& fs, const std::function<bool(const CapturedFrame&)>& pred) {
  std::size_t n = 0;
  for (const auto& f : fs) n += pred(f);
  return n;
}
bool is_nmt_reset_comm(const CapturedFrame& f) { return f.id == 0 && f.len == 2 && f.data[0] == 0x82 && f.data[1] == 1; }
bool is_nmt_start(const CapturedFrame& f) { return f.id == 0 && f.len == 2 && f.data[0] == 0x01 && f.data[1] == 1; }
bool is_enable_operation(const CapturedFrame& f) { return f.id == 0x201 && f.len == 4 && (f.data[0] & 0x0F) == 0x0F; }
constexpr double kSdoTimeoutMs = 1000.0;  // canopen.sdo_timeout_ms of config/hdtorqued-demo.yaml
// Lower bounds on SDO timeouts are 0.9 x: under user-mode Linux the kernel's CLOCK_REALTIME frame
// stamps and the daemon's CLOCK_MONOTONIC timers disagree by a few per cent (964 ms measured once).

// Lockstep waits at most this long for a TPDO per cycle; short, so that missing TPDOs cost little time.
const std::pair<std::string, std::string> kShortTpdoWait{"lockstep_tpdo_timeout_ms: 2000",
                                                         "lockstep_tpdo_timeout_ms: 200"};

}  // namespace

namespace {
constexpr double kConsumerMs = 400.0;     // canopen.drive_consumer_ms set below (the drive's 0x1016:01)
constexpr double kMasterHbMs = 100.0;     // canopen.master_heartbeat_ms of the demo configuration
bool is_master_heartbeat(const CapturedFrame& f) { return f.id == 0x77F && f.len == 1 && f.data[0] == 0x05; }
bool is_heartbeat_emcy(const CapturedFrame& f) {
  return f.id == 0x081 && f.len == 8 && f.data[0] == 0x30 && f.data[1] == 0x81;
}
}  // namespace

TEST_F(FaultMatrix, master_killed_or_stalled_drive_heartbeat_consumer_zeroes_torque_within_consumer_time_plus_two_periods) {
  // hd-vdrive in its default (no SYNC/RPDO timeout of its own, 0x6007 = 0 until the master writes it);
  // the daemon writes 0x1016:01 = 127 << 16 | 400 ms and 0x6007 = 3 (quick stop) and holds 20 Nm.
  start_drive();
  start_daemon(daemon_config({{"drive_consumer_ms: 10000", "drive_consumer_ms: 400"},
                              {"type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50",
                               "type: constant\n      value_nm: 20"}}));
  under_control();
  const auto check_reaction = [&](const char* what) {
    const std::size_t mark = cap_->size();
    std::optional<std::size_t> emcy;
    EXPECT_TRUE(wait_for([&] {
      const auto fs = cap_->frames();
      for (std::size_t i = mark; i < fs.size(); ++i)
        if (is_heartbeat_emcy(fs[i])) emcy = i;
      return emcy.has_value();
    }, 30)) << what << ": no EMCY 0x8130 (heartbeat consumer) from the drive";
    if (!emcy) return;
    const auto fs = cap_->frames();
    std::size_t last_hb = fs.size();
    for (std::size_t i = 0; i < *emcy; ++i)
      if (is_master_heartbeat(fs[i])) last_hb = i;
    ASSERT_LT(last_hb, *emcy);
    const double ms = static_cast<double>(fs[*emcy].kernel_ns - fs[last_hb].kernel_ns) / 1e6;
    record(std::string(what) + "_ms_last_master_heartbeat_to_emcy_8130", ms);
    EXPECT_GE(ms, 0.9 * kConsumerMs) << what << ": before the consumer time";
    EXPECT_LE(ms, kConsumerMs + 2 * kMasterHbMs) << what << ": later than consumer time + 2 heartbeat periods";
    // What the drive applies now: its torque actual value 0x6077 and statusword 0x6041, asked over SDO.
    const auto upload = [&](std::uint16_t index) -> std::optional<std::uint16_t> {
      const std::size_t from = cap_->size();
      if (!cap_->send(0x601, {0x40, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), 0, 0,
                              0, 0, 0}))
        return std::nullopt;
      std::optional<std::uint16_t> v;
      wait_for([&] {
        const auto f2 = cap_->frames();
        for (std::size_t i = from; i < f2.size(); ++i)
          if (f2[i].id == 0x581 && f2[i].len == 8 && f2[i].u16(1) == index && (f2[i].data[0] & 0xE0) == 0x40)
            v = f2[i].u16(4);
        return v.has_value();
      }, 10);
      return v;
    };
    const auto torque = upload(0x6077);
    const auto sw = upload(0x6041);
    ASSERT_TRUE(torque && sw) << what << ": the drive did not answer the SDO uploads";
    EXPECT_EQ(static_cast<std::int16_t>(*torque), 0) << what << ": torque actual value (per mille)";
    EXPECT_NE(*sw & 0x6F, 0x27) << what << ": still operation enabled, statusword " << *sw;
  };
  // The torque held when the signal comes: about 20 Nm = 571 per mille of 35 Nm (last RPDO1).
  const auto held_per_mille = [&] {
    const auto fs = cap_->frames();
    for (std::size_t i = fs.size(); i-- > 0;)
      if (fs[i].id == 0x201 && fs[i].len == 4) return static_cast<int>(static_cast<std::int16_t>(fs[i].u16(2)));
    return 0;
  };
  EXPECT_NEAR(held_per_mille(), 571, 60) << "test premise: about 20 Nm before SIGSTOP";
  // (b) A stall: SIGSTOP. The RT loop stops, so does the master heartbeat.
  ASSERT_TRUE(daemon_->signal(SIGSTOP));
  check_reaction("sigstop");
  ASSERT_TRUE(daemon_->signal(SIGCONT));
  if (HasFatalFailure()) return;
  // The heartbeat resumes with the loop (the drive's consumer starts again on it); then a kill.
  ASSERT_TRUE(wait_for([&] {
    const auto fs = cap_->frames();
    return !fs.empty() && std::any_of(fs.end() - std::min<std::ptrdiff_t>(50, static_cast<std::ptrdiff_t>(fs.size())),
                                      fs.end(), is_master_heartbeat);
  }, 30)) << "no master heartbeat after SIGCONT";
  // The quick-stopped drive is enabled again by the resumed daemon: the kill meets it at 20 Nm.
  resumes_control(90);
  if (HasFatalFailure()) return;
  // (a) SIGKILL.
  EXPECT_NEAR(held_per_mille(), 571, 60) << "test premise: about 20 Nm before SIGKILL";
  ASSERT_TRUE(daemon_->signal(SIGKILL));
  check_reaction("sigkill");
}

TEST_F(FaultMatrix, drive_heartbeat_lost_last_rpdos_before_silence_are_zero_torque_and_quick_stop_then_nmt_pre_operational) {
  // A real CiA 402 drive in CST keeps the last 0x6040/0x6071 it received when RPDOs merely stop: the
  // service's last RPDOs before it falls silent must carry torque 0 and the stop controlword.
  start_drive();
  start_daemon(daemon_config({{"heartbeat_timeout_ms: 10000", "heartbeat_timeout_ms: 1500"}}));
  under_control();
  const std::size_t mark = mark_with_cycles_before_a_fault();
  vdrive_command("heartbeat off");
  ASSERT_TRUE(wait_for([&] { return daemon_log_has("heartbeat lost") || !daemon_->alive(); }, 120))
      << "heartbeat loss not detected";
  ASSERT_TRUE(daemon_->alive());
  auto is_preop = [](const CapturedFrame& f) { return f.id == 0 && f.len == 2 && f.data[0] == 0x80 && f.data[1] == 1; };
  auto preop_on_bus = [&] {
    const auto fs = cap_->frames();
    for (std::size_t i = mark; i < fs.size(); ++i)
      if (is_preop(fs[i])) return true;
    return false;
  };
  const bool preop_seen = wait_for(preop_on_bus, 20);
  std::this_thread::sleep_for(std::chrono::seconds(2));  // the silence after it
  const auto fs = cap_->frames();
  std::vector<std::size_t> rpdo;  // indices of node 1's RPDOs after the mark
  for (std::size_t i = mark; i < fs.size(); ++i)
    if (fs[i].id == 0x201 && fs[i].len == 4) rpdo.push_back(i);
  ASSERT_GE(rpdo.size(), 20u);
  {
    const CapturedFrame& f = fs[rpdo.back()];
    std::printf("last RPDO before silence: controlword 0x%04X, target torque %d per mille\n", f.u16(0),
                static_cast<int>(static_cast<std::int16_t>(f.u16(2))));
  }
  EXPECT_TRUE(preop_seen) << "NMT enter pre-operational not on the bus";
  std::size_t preop = mark;
  while (preop < fs.size() && !is_preop(fs[preop])) ++preop;
  // Silence: no RPDO after the NMT frame.
  EXPECT_LT(rpdo.back(), preop) << "RPDO after NMT enter pre-operational";
  // The off sequence: the last 10 RPDOs (safety.off_cycles) torque 0 + quick stop 0x0002, each after a SYNC.
  std::size_t off = 0;
  for (std::size_t k = rpdo.size(); k-- > 0;) {
    const CapturedFrame& f = fs[rpdo[k]];
    if (f.u16(0) != 0x0002 || f.u16(2) != 0) break;
    ++off;
  }
  EXPECT_EQ(off, 10u) << "RPDOs with torque 0 and quick stop before the silence";
  const CapturedFrame& last = fs[rpdo.back()];
  EXPECT_EQ(last.u16(0), 0x0002) << "last controlword";
  EXPECT_EQ(static_cast<std::int16_t>(last.u16(2)), 0) << "last target torque";
  ASSERT_GT(off, 0u);
  ASSERT_LT(off, rpdo.size());
  std::size_t syncs = 0;
  for (std::size_t i = rpdo[rpdo.size() - off]; i <= rpdo.back(); ++i) syncs += is_sync(fs[i]);
  EXPECT_GE(syncs, off - 1) << "SYNC not sent during the off sequence";
  // Before it, the axis was under control and applying torque.
  const CapturedFrame& before = fs[rpdo[rpdo.size() - off - 1]];
  EXPECT_EQ(before.u16(0) & 0x0F, 0x0F) << "enable operation before the off sequence";
  bool torque_before = false;
  for (std::size_t k = 0; k + off < rpdo.size(); ++k) torque_before = torque_before || fs[rpdo[k]].u16(2) != 0;
  EXPECT_TRUE(torque_before) << "no torque applied before the loss: nothing was proven";
  record("off_sequence_rpdos", static_cast<double>(off));
  if (preop < fs.size())
    record("off_sequence_ms_last_rpdo_to_nmt_pre_operational",
           static_cast<double>(fs[preop].kernel_ns - last.kernel_ns) / 1e6);
  EXPECT_TRUE(daemon_log_has("zero torque and stop sent, RPDOs stopped: NMT enter pre-operational"));
  EXPECT_EQ(daemon_->stop(SIGTERM, 60), 0);
}

TEST_F(FaultMatrix, frozen_drive_torque_zero_after_max_missed_tpdos_and_control_resumes_after_sigcont) {
  start_drive();
  start_daemon(daemon_config({kShortTpdoWait}));
  under_control();
  const std::size_t mark = cap_->size();
  ASSERT_TRUE(drive_->signal(SIGSTOP));
  std::this_thread::sleep_for(std::chrono::seconds(3));
  ASSERT_TRUE(drive_->signal(SIGCONT));
  resumes_control();
  const auto cs = cycles(cap_->frames(), mark);
  std::size_t k = 0;
  while (k < cs.size() && cs[k].tpdo) ++k;
  ASSERT_LT(k, cs.size()) << "no cycle without a TPDO during the freeze";
  std::size_t z = k;
  while (z < cs.size() && !(cs[z].rpdo && cs[z].torque == 0)) ++z;
  ASSERT_LT(z, cs.size()) << "torque never went to zero";
  const double n = static_cast<double>(z - k + 1);
  record("cycles_first_missing_tpdo_to_zero_torque", n);
  EXPECT_LE(n, kMaxMissed + 2.0);
  EXPECT_EQ(stale_command_violations(cs), 0);
  EXPECT_TRUE(daemon_log_has("TPDOs missing") || daemon_log_has("heartbeat lost") ||
              daemon_log_has("drive fault"))
      << "the freeze was not logged";
}

TEST_F(FaultMatrix, tpdos_missing_for_two_cycles_hold_the_command_and_for_twelve_give_zero_torque) {
  start_drive();
  start_daemon(daemon_config({kShortTpdoWait}));
  under_control();
  const std::size_t mark = mark_with_cycles_before_a_fault();
  vdrive_command("tpdo drop 2");
  // The second drop only once the first is over on the bus: 2 cycles without a fresh sample, then
  // a fresh one. (A fixed sleep here let a slow guest apply `drop 12` while one of the 2 drops was
  // still pending: one run of 13, no run of 2.)
  const auto short_drop_done = [&] {
    const auto cs = cycles(cap_->frames(), mark);
    for (std::size_t k = 0; k + 1 < cs.size(); ++k) {
      if (cs[k].fresh()) continue;
      std::size_t e = k;
      while (e + 1 < cs.size() && !cs[e].fresh()) ++e;
      if (e - k >= 2 && cs[e].fresh()) return true;
      k = e;
    }
    return false;
  };
  ASSERT_TRUE(wait_for([&] { return short_drop_done() || !daemon_->alive(); }, 120))
      << "tpdo drop 2 never showed on the bus";
  ASSERT_TRUE(daemon_->alive());
  const std::size_t mark12 = cap_->size();
  vdrive_command("tpdo drop 12");
  ASSERT_TRUE(wait_for([&] { return daemon_log_has("TPDOs missing"); }, 60)) << "loss not logged";
  resumes_control();
  const auto frames = cap_->frames();
  auto cs = cycles(frames, mark);
  if (!cs.empty()) cs.pop_back();  // the newest cycle may still be under way (TPDO, RPDO not seen yet)
  std::size_t first12 = 0;  // index in cs of the first cycle after the `tpdo drop 12` command
  for (std::size_t i = mark; i < mark12 && i < frames.size(); ++i) first12 += is_sync(frames[i]);
  // Runs of cycles without a fresh sample: what the daemon counts as missed. Besides the two
  // injected drops, a loaded machine may add runs of its own (a TPDO later than the lockstep
  // timeout, or sampled on an earlier SYNC) or lengthen the injected ones; the rules below hold for
  // every run, whatever caused it: up to max_missed_tpdos cycles the command is held, the next one
  // carries zero torque.
  struct Run {
    std::size_t start, len;
  };
  std::vector<Run> runs;
  for (std::size_t k = 0; k < cs.size();) {
    if (cs[k].fresh()) { ++k; continue; }
    std::size_t e = k;
    while (e < cs.size() && !cs[e].fresh()) ++e;
    runs.push_back({k, e - k});
    k = e;
  }
  const auto max_missed = static_cast<std::size_t>(kMaxMissed);
  std::size_t short_runs = 0, long_runs = 0, no_rpdo = 0;
  bool first_short_checked = false;
  for (const auto& r : runs) {
    if (r.start == 0 || !cs[r.start - 1].rpdo) continue;
    const std::int16_t before = cs[r.start - 1].torque;
    if (r.len >= 2 && r.len <= max_missed) {
      ++short_runs;
      if (!first_short_checked) {
        first_short_checked = true;
        record("first_short_run_start_cycle_after_the_mark", static_cast<double>(r.start));
        EXPECT_TRUE(applying_torque_before(cs, r.start)) << "not applying torque before the short loss";
      }
    }
    // Held: the RPDOs of the first max_missed_tpdos cycles repeat the last command.
    for (std::size_t j = r.start; j < r.start + std::min(r.len, max_missed); ++j) {
      if (!cs[j].rpdo) { ++no_rpdo; continue; }
      EXPECT_EQ(cs[j].torque, before) << "cycle " << j << ", " << (j - r.start + 1) << " of a run of " << r.len;
    }
    if (r.len > max_missed) {
      const std::size_t j = r.start + max_missed;
      if (!cs[j].rpdo) { ++no_rpdo; continue; }
      EXPECT_EQ(cs[j].torque, 0) << "zero torque on the " << (kMaxMissed + 1) << "th missed cycle (run of " << r.len
                                 << " at cycle " << r.start << ")";
      if (r.len >= 10 && r.start + r.len > first12 && long_runs++ == 0) {
        std::size_t z = r.start;
        while (z < r.start + r.len && !(cs[z].rpdo && cs[z].torque == 0)) ++z;
        record("cycles_first_missing_tpdo_to_zero_torque", static_cast<double>(z - r.start + 1));
      }
    }
  }
  record("runs_without_a_fresh_tpdo", static_cast<double>(runs.size()));
  if (short_runs == 0 || long_runs == 0 || no_rpdo != 0 || ::testing::Test::HasFailure()) {
    for (const auto& r : runs) std::printf("run of cycles without a fresh TPDO: start %zu, %zu cycles\n", r.start, r.len);
    std::printf("capture: %u frames dropped by the socket, %zu cycles without an RPDO in the runs\n", cap_->drops(),
                no_rpdo);
  }
  EXPECT_GE(short_runs, 1u) << "no run of 2..max_missed_tpdos missing TPDOs seen (tpdo drop 2)";
  EXPECT_GE(long_runs, 1u) << "no run of >= 10 missing TPDOs seen after tpdo drop 12";
  EXPECT_EQ(stale_command_violations(cs), 0);
  // The daemon's own view, row by row (telemetry: sample_age_cycles = cycles since the last fresh
  // sample): held up to max_missed_tpdos, zero beyond, and the drop of 12 seen as such.
  const TelemetryCsv c = read_telemetry_csv(path("telemetry.csv"));
  ASSERT_TRUE(c.has("sample_age_cycles")) << "telemetry without sample_age_cycles";
  std::size_t max_age = 0, zero_violations = 0;
  for (std::size_t i = 0; i < c.rows.size(); ++i) {
    const double age = c.at(i, "sample_age_cycles");
    if (age > kMaxMissed && c.at(i, "u_nm") != 0.0 && zero_violations++ == 0)
      std::printf("telemetry row %zu: sample %g cycles old, u_nm %g\n", i, age, c.at(i, "u_nm"));
    if (age > 0) max_age = std::max(max_age, static_cast<std::size_t>(age));
  }
  record("telemetry_max_sample_age_cycles", static_cast<double>(max_age));
  EXPECT_EQ(zero_violations, 0u) << "a command carried with a sample older than max_missed_tpdos cycles";
  EXPECT_GE(max_age, 12u) << "the drop of 12 TPDOs is not in the telemetry's sample_age_cycles";
}

TEST_F(FaultMatrix, startup_sdo_abort_on_mode_10_and_a_silent_drive_are_reported_and_retried) {
  start_drive();
  vdrive_command("sdo abort 0x6060 0 0x06090030");
  start_daemon(daemon_config({{"boot_timeout_ms: 10000", "boot_timeout_ms: 1500"}}));
  ASSERT_TRUE(wait_for([&] { return daemon_log_has("06090030") || !daemon_->alive(); }, 120))
      << "mode 10 refusal not reported";
  ASSERT_TRUE(daemon_->alive());
  const std::string l = slurp(log("hdtorqued"));
  EXPECT_NE(l.find("0x6060"), std::string::npos) << "the refused object is not named";
  EXPECT_NE(l.find("node 1"), std::string::npos);
  const std::string st = status_json();
  EXPECT_GE(json_int(st, "faults_total"), 1) << st;
  EXPECT_NE(st.find("\"boot\""), std::string::npos) << st;
  // No torque while refused: no NMT start, no enable operation.
  for (const auto& f : cap_->frames()) {
    EXPECT_FALSE(f.id == 0 && f.len == 2 && f.data[0] == 0x01 && f.data[1] == 1) << "NMT start sent";
    EXPECT_FALSE(f.id == 0x201 && f.len == 4 && (f.data[0] & 0x0F) == 0x0F) << "enable sent";
  }
  // A drive that says nothing at all: the boot-up wait (then SDO) times out, reported, retried.
  vdrive_command("silent on");
  vdrive_command("sdo abort clear");
  const std::size_t mark = slurp(log("hdtorqued")).size();
  ASSERT_TRUE(wait_for([&] {
    const std::string s = slurp(log("hdtorqued"));
    return s.size() > mark && (s.find("wait for boot-up': no boot-up", mark) != std::string::npos);
  }, 120)) << "silent drive not reported";
  vdrive_command("silent off");
  std::size_t resets = 0;
  for (const auto& f : cap_->frames()) resets += f.id == 0 && f.len == 2 && f.data[0] == 0x82 && f.data[1] == 1;
  record("boot_attempts_before_clear", static_cast<double>(resets));
  EXPECT_GE(resets, 2u) << "start-up not retried";
  under_control(100);
}

TEST_F(FaultMatrix, garbage_frames_are_ignored_and_control_continues_without_a_fault) {
  start_drive();
  start_daemon(daemon_config({}));
  under_control();
  const long faults_before = json_int(status_json(), "faults_total");
  const std::size_t mark = cap_->size(), rows_before = controlling_rows();
  const std::size_t row_mark = read_telemetry_csv(path("telemetry.csv")).rows.size();
  for (int r = 0; r < 200; ++r) {
    cap_->send(0x181, {0x37, 0x02, 0x00});                          // TPDO1 id, DLC 3
    cap_->send(0x181, {});                                          // TPDO1 id, DLC 0
    cap_->send(0x701, {});                                          // heartbeat id, DLC 0
    cap_->send(0x701, {0x00, 0x00});                                // heartbeat id, DLC 2 ("boot-up"+1)
    cap_->send(0x123, {1, 2, 3, 4, 5, 6, 7, 8});                    // unknown COB-IDs
    cap_->send(0x6A5, {0xFF});
    cap_->send(0x581, {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00});  // SDO answer nobody asked for
    cap_->send(0x581, {0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06});  // unsolicited abort
    cap_->send(0x000, {0x02, 0x05});                                // NMT stop node 5
    cap_->send(0x000, {0x81, 0x07});                                // NMT reset node 7
    cap_->send(0x085, {0x00, 0x10, 0x01, 0, 0, 0, 0, 0});           // EMCY of another node
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_TRUE(wait_for([&] { return controlling_rows() > rows_before + 300 || !daemon_->alive(); }, 120));
  ASSERT_TRUE(daemon_->alive());
  const std::string st = status_json();
  EXPECT_EQ(json_int(st, "faults_total"), faults_before) << st;
  EXPECT_FALSE(daemon_log_has("drive rebooted"));
  EXPECT_FALSE(daemon_log_has("heartbeat lost"));
  EXPECT_FALSE(daemon_log_has("TPDOs missing"));
  // Control never stopped: in the daemon's telemetry every cycle since the garbage began applied a
  // command, and on the bus no run of zero-torque RPDOs is longer than a command passing through
  // zero makes. (0 per mille is a legitimate command: the gravity reference crosses zero twice per
  // output revolution and the ripple compensation swings the command by several Nm at 2 theta. In
  // 60 s of `hdtorque-sim --scenario quasi_constant --controller dob_afc`, 25 runs of |u| < 0.5 per
  // mille: 24 of 1 cycle, 1 of 3. A loss of control gives zero for 100 ms or more.)
  const TelemetryCsv t = read_telemetry_csv(path("telemetry.csv"));
  ASSERT_GT(t.rows.size(), row_mark + 300);
  std::size_t not_controlling = 0;
  for (std::size_t i = row_mark; i < t.rows.size(); ++i) not_controlling += t.at(i, "controlling") < 0.5;
  record("telemetry_cycles_not_controlling_during_garbage", static_cast<double>(not_controlling));
  EXPECT_EQ(not_controlling, 0u);
  const auto cs = cycles(cap_->frames(), mark);
  std::size_t zero = 0, run = 0, longest = 0;
  for (const auto& c : cs) {
    if (!c.rpdo) continue;
    zero += c.torque == 0;
    run = c.torque == 0 ? run + 1 : 0;
    longest = std::max(longest, run);
  }
  record("cycles_zero_torque_during_garbage", static_cast<double>(zero));
  record("longest_run_of_zero_torque_rpdos_during_garbage", static_cast<double>(longest));
  EXPECT_LE(longest, 10u) << "torque at zero for " << longest << " cycles in a row: control lost";
  EXPECT_EQ(stale_command_violations(cs), 0);
}

TEST_F(FaultMatrix, bus_flood_of_higher_and_lower_priority_frames_keeps_control) {
  start_drive();
  start_daemon(daemon_config({}));
  under_control();
  const std::size_t mark = cap_->size();
  EXPECT_EQ(run_to_exit({"/usr/bin/cangen", kIface, "-g", "0", "-I", "001", "-L", "8", "-n", "20000"}, path("cangen1.log")), 0)
      << slurp(path("cangen1.log"));
  EXPECT_EQ(run_to_exit({"/usr/bin/cangen", kIface, "-g", "0", "-I", "7F0", "-L", "8", "-n", "20000"}, path("cangen2.log")), 0)
      << slurp(path("cangen2.log"));
  resumes_control();
  const auto fs = cap_->frames();
  std::size_t flood = 0;
  for (std::size_t i = mark; i < fs.size(); ++i) flood += fs[i].id == 0x001 || fs[i].id == 0x7F0;
  record("flood_frames_captured", static_cast<double>(flood));
  // cangen -g 0 outruns a raw socket under user-mode Linux: not every frame reaches every receiver
  // (about half did in the runs recorded in docs/fault-matrix.md); the flood is real all the same.
  EXPECT_GT(flood, 10000u) << "no flood reached the bus";
  const auto cs = cycles(fs, mark);
  std::size_t missed = 0;
  for (const auto& c : cs) missed += !c.tpdo;
  record("cycles_without_tpdo_during_flood", static_cast<double>(missed));
  EXPECT_EQ(stale_command_violations(cs), 0);
  EXPECT_FALSE(daemon_log_has("heartbeat lost"));
}

TEST_F(FaultMatrix, interface_down_and_up_is_logged_torque_zero_and_control_resumes) {
  start_drive();
  start_daemon(daemon_config({kShortTpdoWait}));
  under_control();
  const std::size_t mark = cap_->size(), log_mark = slurp(log("hdtorqued")).size();
  ASSERT_EQ(run_to_exit({"/sbin/ip", "link", "set", kIface, "down"}, path("ip1.log")), 0) << slurp(path("ip1.log"));
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ASSERT_EQ(run_to_exit({"/sbin/ip", "link", "set", kIface, "up"}, path("ip2.log")), 0) << slurp(path("ip2.log"));
  resumes_control();
  // What the daemon logged about it (after the link went down), naming the interface.
  const std::string after = slurp(log("hdtorqued")).substr(log_mark);
  EXPECT_NE(after.find(kIface), std::string::npos) << "the interface is not named in the log:\n" << after;
  std::printf("daemon log after the link went down:\n%s\n", after.substr(0, 2000).c_str());
  const auto cs = cycles(cap_->frames(), mark);
  EXPECT_EQ(stale_command_violations(cs), 0);
  // The bus capture sees nothing while the link is down: count from the daemon's telemetry instead.
  const TelemetryLoss t = telemetry_loss();
  record("telemetry_longest_tpdo_loss_cycles", static_cast<double>(t.longest));
  record("telemetry_cycles_first_missed_tpdo_to_zero_command", static_cast<double>(t.to_zero));
  EXPECT_GT(t.longest, static_cast<std::size_t>(kMaxMissed)) << "the link loss did not show in the telemetry";
  EXPECT_GE(t.to_zero, 1u);
  EXPECT_LE(t.to_zero, kMaxMissed + 1u);
  EXPECT_EQ(t.stale_rows, 0u) << "command applied after more than max_missed_tpdos missed TPDOs";
}

TEST_F(FaultMatrix, tpdos_late_by_2_and_by_12_cycles_are_caught_by_the_sample_counter_zero_torque_then_control) {
  start_drive();
  // Every cycle with only late samples waits the whole lockstep TPDO timeout for a fresh one: short.
  start_daemon(daemon_config({{"lockstep_tpdo_timeout_ms: 2000", "lockstep_tpdo_timeout_ms: 50"}}));
  under_control();
  {
    // The demo configuration's SYNC counter and sample counter are on the bus.
    std::size_t with_counter = 0, fresh = 0;
    for (const auto& c : cycles(cap_->frames()))
      if (c.sync_counter > 0 && c.tpdo && c.lateness() >= 0) {
        ++with_counter;
        fresh += c.fresh();
      }
    ASSERT_GT(with_counter, 100u) << "no SYNC counter / sample counter TPDO2 on the bus";
    record("cycles_with_a_fresh_sample_before_the_fault_percent",
           100.0 * static_cast<double>(fresh) / static_cast<double>(with_counter));
    EXPECT_GE(fresh * 100, with_counter * 95) << "late samples before any fault";
  }
  for (const int k : {2, 12}) {
    SCOPED_TRACE("tpdo delay " + std::to_string(k));
    const std::size_t mark = mark_with_cycles_before_a_fault();
    const long late_before = json_int(stats_json(), "axis0.late_tpdos");
    vdrive_command("tpdo delay " + std::to_string(k));
    const auto late_k_cycles = [&] {
      std::size_t n = 0;
      for (const auto& c : cycles(cap_->frames(), mark)) n += c.lateness() == k;
      return n;
    };
    ASSERT_TRUE(wait_for([&] { return late_k_cycles() >= 40; }, 120))
        << "the drive's TPDOs did not become late by " << k;
    // The daemon's own view (hdtorquectl stats): the newest sample of a late cycle was k SYNCs old.
    long last = -1;
    std::string st;
    wait_for([&] {
      st = stats_json();
      last = json_int(st, "axis0.tpdo_lateness_last_cycles");
      return last == k;
    }, 20);
    record("tpdo_delay_" + std::to_string(k) + "_daemon_lateness_cycles", static_cast<double>(last));
    EXPECT_EQ(last, k) << st;
    EXPECT_GE(json_int(st, "axis0.tpdo_lateness_max_cycles"), k) << st;
    const long late = json_int(st, "axis0.late_tpdos") - late_before;
    record("tpdo_delay_" + std::to_string(k) + "_late_tpdos_counted", static_cast<double>(late));
    EXPECT_GE(late, 40) << st;
    vdrive_command("tpdo resume");
    resumes_control();
    const auto cs = cycles(cap_->frames(), mark);
    // The run of cycles without a fresh sample that the delay caused: the one holding the first
    // cycle whose newest sample is k old.
    std::size_t e = 0;
    while (e < cs.size() && cs[e].lateness() != k) ++e;
    ASSERT_LT(e, cs.size());
    std::size_t s = e;
    while (s > 0 && !cs[s - 1].fresh()) --s;
    ASSERT_GT(s, 0u);
    const auto max_missed = static_cast<std::size_t>(kMaxMissed);
    ASSERT_LT(s + max_missed, cs.size());
    // Held for max_missed_tpdos cycles (the RPDOs repeat the last command), zero on the next. The
    // last command itself may be 0 per mille by chance (the command passes through zero about once
    // a second): then hold and zero look alike on the bus, and the explicit checks still hold.
    const std::int16_t before = cs[s - 1].torque;
    for (std::size_t j = s; j < s + max_missed; ++j) {
      EXPECT_TRUE(cs[j].rpdo) << "no RPDO in cycle " << (j - s + 1) << " without a fresh sample";
      EXPECT_EQ(cs[j].torque, before) << "cycle " << (j - s + 1) << " without a fresh sample";
    }
    EXPECT_TRUE(cs[s + max_missed].rpdo && cs[s + max_missed].torque == 0) << "zero torque on the 4th cycle";
    if (before != 0) {
      std::size_t z = s;
      while (z < cs.size() && !(cs[z].rpdo && cs[z].torque == 0)) ++z;
      ASSERT_LT(z, cs.size()) << "torque never went to zero";
      record("tpdo_delay_" + std::to_string(k) + "_cycles_first_unfresh_sample_to_zero_torque",
             static_cast<double>(z - s + 1));
    }
    EXPECT_TRUE(applying_torque_before(cs, s)) << "was not applying torque before the fault";
    std::size_t late_k = 0, late_other = 0, missing = 0;
    for (std::size_t i = s; i < cs.size(); ++i) {
      const int l = cs[i].lateness();
      late_k += l == k;
      late_other += l > 0 && l != k;
      missing += !cs[i].tpdo && i < e;
    }
    record("tpdo_delay_" + std::to_string(k) + "_cycles_late_on_the_bus", static_cast<double>(late_k));
    record("tpdo_delay_" + std::to_string(k) + "_cycles_late_by_another_k", static_cast<double>(late_other));
    record("tpdo_delay_" + std::to_string(k) + "_cycles_without_tpdo_first", static_cast<double>(missing));
    EXPECT_LE(late_other * 10, late_k) << "the drive's delay is k SYNCs";
    // The delay starts with k cycles without a TPDO (more only if the capture lost frames).
    EXPECT_GE(missing, static_cast<std::size_t>(k));
    EXPECT_EQ(stale_command_violations(cs), 0);
  }
  // The telemetry shows the lateness per cycle: late_sample_cycles = k in the cycles of each delay,
  // and no fresh sample for as long (sample_age_cycles counts up through the delay).
  {
    const TelemetryCsv c = read_telemetry_csv(path("telemetry.csv"));
    ASSERT_TRUE(c.has("late_sample_cycles") && c.has("sample_age_cycles")) << "telemetry without the columns";
    for (const int k : {2, 12}) {
      std::size_t rows = 0;
      double max_age = 0;
      for (std::size_t i = 0; i < c.rows.size(); ++i) {
        if (c.at(i, "late_sample_cycles") != k) continue;
        ++rows;
        max_age = std::max(max_age, c.at(i, "sample_age_cycles"));
      }
      record("tpdo_delay_" + std::to_string(k) + "_telemetry_rows_late_by_k", static_cast<double>(rows));
      record("tpdo_delay_" + std::to_string(k) + "_telemetry_max_sample_age_cycles", max_age);
      EXPECT_GE(rows, 40u) << "delay " << k;
      EXPECT_GE(max_age, 40.0) << "delay " << k << ": sample_age_cycles did not count the cycles without a fresh sample";
    }
  }
  EXPECT_TRUE(daemon_log_has("late TPDO sample(s)")) << "lateness not logged";
  EXPECT_NE(status_json().find("\"tpdo-late\""), std::string::npos) << "lateness not in status";
}

TEST_F(FaultMatrix, startup_sdo_unanswered_once_times_out_aborts_0x05040000_and_the_retry_boots) {
  start_drive();
  vdrive_command("sdo ignore 0x6060 0 1");
  start_daemon(daemon_config({}));
  under_control(100);
  const auto fs = cap_->frames();
  const auto ev = sdo_events(fs, 0x6060, 0);
  std::size_t requests = 0, aborts = 0, answers = 0;
  for (const auto& e : ev) {
    requests += e.kind == SdoEvent::request;
    aborts += e.kind == SdoEvent::master_abort;
    answers += e.kind == SdoEvent::answer;
  }
  record("sdo_once_attempts", static_cast<double>(requests));
  EXPECT_EQ(requests, 2u) << "one ignored request and one retry";
  ASSERT_EQ(aborts, 1u);
  EXPECT_EQ(answers, 1u);
  ASSERT_GE(ev.size(), 3u);
  EXPECT_EQ(ev[0].kind, SdoEvent::request);
  EXPECT_EQ(ev[1].kind, SdoEvent::master_abort);
  EXPECT_EQ(ev[1].code, 0x05040000u) << "abort code: SDO protocol timed out";
  EXPECT_EQ(ev[2].kind, SdoEvent::request);
  const double ms = static_cast<double>(ev[1].t_ns - ev[0].t_ns) / 1e6;
  record("sdo_once_ms_request_to_abort", ms);
  EXPECT_GE(ms, kSdoTimeoutMs * 0.9);
  EXPECT_LE(ms, kSdoTimeoutMs * 5) << "generous for user-mode Linux";
  // Retried within the step: one NMT reset, one NMT start, no boot failure.
  EXPECT_EQ(count_frames(fs, is_nmt_reset_comm), 1u);
  EXPECT_EQ(count_frames(fs, is_nmt_start), 1u);
  EXPECT_TRUE(daemon_log_has("0x6060:00")) << "the unanswered object is not logged";
  EXPECT_TRUE(daemon_log_has("timeout: no answer within 1000 ms, attempt 1 of 3"));
  EXPECT_EQ(status_json().find("\"boot\""), std::string::npos) << "a boot fault although the retry succeeded";
}

TEST_F(FaultMatrix, startup_sdo_never_answered_fails_boot_no_nmt_start_retried_then_control_once_answered) {
  start_drive();
  vdrive_command("sdo ignore 0x6060 0 all");
  start_daemon(daemon_config({}));
  const auto failures = [&] {
    const std::string l = slurp(log("hdtorqued"));
    std::size_t n = 0;
    for (std::size_t p = l.find("no answer after 3 attempt(s)"); p != std::string::npos;
         p = l.find("no answer after 3 attempt(s)", p + 1))
      ++n;
    return n;
  };
  ASSERT_TRUE(wait_for([&] { return failures() >= 2 || !daemon_->alive(); }, 180)) << "boot not failed twice";
  ASSERT_TRUE(daemon_->alive());
  const std::string l = slurp(log("hdtorqued"));
  const std::size_t line = l.find("no answer after 3 attempt(s)");
  const std::size_t bol = l.rfind('\n', line) + 1;
  const std::string failure = l.substr(bol, l.find('\n', line) - bol);
  std::printf("daemon: %s\n", failure.c_str());
  EXPECT_NE(failure.find("node 1"), std::string::npos) << failure;
  EXPECT_NE(failure.find("0x6060:00"), std::string::npos) << failure;
  EXPECT_NE(failure.find("set mode of operation"), std::string::npos) << "the step is not named: " << failure;
  EXPECT_NE(failure.find("timeout"), std::string::npos) << failure;
  const std::string st = status_json();
  EXPECT_NE(st.find("\"boot\""), std::string::npos) << st;
  EXPECT_GE(json_int(st, "faults_total"), 2) << st;
  {
    const auto fs = cap_->frames();
    EXPECT_EQ(count_frames(fs, is_nmt_start), 0u) << "NMT start while a start-up SDO is unanswered";
    EXPECT_EQ(count_frames(fs, is_enable_operation), 0u) << "enable operation while not configured";
    EXPECT_EQ(count_frames(fs, [](const CapturedFrame& f) { return f.id == 0x201; }), 0u) << "RPDO sent";
    const auto ev = sdo_events(fs, 0x6060, 0);
    std::size_t requests = 0, answers = 0;
    double min_ms = 1e9, max_ms = 0;
    for (std::size_t i = 0; i < ev.size(); ++i) {
      requests += ev[i].kind == SdoEvent::request;
      answers += ev[i].kind == SdoEvent::answer;
      if (ev[i].kind != SdoEvent::request) continue;
      // Every request is followed by the master's timeout abort (the capture may end in between).
      if (i + 1 >= ev.size()) break;
      EXPECT_EQ(ev[i + 1].kind, SdoEvent::master_abort);
      EXPECT_EQ(ev[i + 1].code, 0x05040000u);
      const double ms = static_cast<double>(ev[i + 1].t_ns - ev[i].t_ns) / 1e6;
      min_ms = std::min(min_ms, ms);
      max_ms = std::max(max_ms, ms);
    }
    EXPECT_EQ(answers, 0u);
    const std::size_t boots = count_frames(fs, is_nmt_reset_comm);
    record("sdo_never_boot_attempts_before_answer", static_cast<double>(boots));
    record("sdo_never_requests_before_answer", static_cast<double>(requests));
    record("sdo_never_ms_request_to_abort_min", min_ms);
    record("sdo_never_ms_request_to_abort_max", max_ms);
    EXPECT_GE(boots, 2u) << "start-up not retried";
    EXPECT_GE(requests, 3 * 2u) << "3 attempts per boot (canopen retries 2)";
    EXPECT_GE(min_ms, kSdoTimeoutMs * 0.9);
    EXPECT_LE(max_ms, kSdoTimeoutMs * 5);
  }
  vdrive_command("sdo answer");
  under_control(100);
  EXPECT_EQ(count_frames(cap_->frames(), is_nmt_start), 1u);
}
