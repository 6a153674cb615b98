// The AFC's warm start end to end on a real SocketCAN bus (vcan2), real processes only: one hd-vdrive
// in lockstep (the demo's quasi-constant plant with a large load inertia, so that the speed stays at
// 11.4 motor rps across restarts) runs throughout; hdtorqued is started and stopped on it four
// times with controller.afc.map enabled, state_directory in the test's folder and the IMC the design
// step proposes for this resonant plant (input_disturbance, wc 300 rad/s: the standard IMC leaves
// the plant's 205 rad/s mode in the disturbance response, which rings for about 1.5 revolutions
// after every enable, docs/control.md):
//   1. IMC alone (the baseline), then `hdtorquectl afc on`, adaptation, `hdtorquectl afc save`;
//   2. DOB-AFC from the first enabled cycle with the saved map: the warm start;
//   3. the map with another drive's identity (serial changed): discarded at the start, cold start;
//   4. the map saved at the end of 3 with its ripple phase turned by 180°: discarded after two
//      revolutions (held at the map, checked over the second), adaptation from zero.
// The harmonic ripple of e = y - r per half revolution (daemon/design/ripple_metrics.h) of each run
// from its first controlled cycle is compared with the baseline's windows of the same index.
// Time under user-mode Linux is not real: plant time advances per SYNC; timeouts only bound things
// happening at all.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "daemon/design/ripple_metrics.h"
#include "tests/support/child_process.h"
#include "tests/support/telemetry_csv.h"
#include "tests/support/text_util.h"

namespace fs = std::filesystem;
using namespace hdtorque::test;

namespace {

const std::string kIface = "vcan2";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;
constexpr std::size_t kRunCycles = 600;  // plant time of each measured run: 0.6 s, 6.8 motor revolutions

struct Trace {
  std::vector<double> t, theta, e;
};

class WarmStart : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface)) GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    dir_ = fs::temp_directory_path() / ("hdtw-" + std::to_string(getpid()));
    fs::create_directories(dir_ / "state");
    sock_ = (dir_ / "ctl.sock").string();
  }
  void TearDown() override {
    stop_daemon();
    drive_.reset();
    if (::testing::Test::HasFailure()) {
      for (const char* name : {"run1", "run2", "run3", "run4", "vdrive"}) {
        const std::string l = slurp(path(std::string(name) + ".log"));
        std::fprintf(stderr, "---- %s log (%zu bytes) ----\n%s\n", name, l.size(),
                     l.substr(l.size() > 5000 ? l.size() - 5000 : 0).c_str());
      }
    }
    // HDT_TEST_KEEP_DIR: keep the run's files (logs, telemetry, the maps).
    if (const char* keep = std::getenv("HDT_TEST_KEEP_DIR"); keep && *keep) {
      std::error_code ec;
      fs::create_directories(fs::path(keep) / "WarmStart", ec);
      fs::copy(dir_, fs::path(keep) / "WarmStart", fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
    }
    fs::remove_all(dir_);
  }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }
  std::string map_file() const {
    for (const auto& e : fs::directory_iterator(dir_ / "state"))
      if (e.path().extension() == ".afcmap") return e.path().string();
    return "";
  }
  void stop_daemon() {
    if (daemon_) daemon_->stop(SIGTERM, 120);
    daemon_.reset();
  }
  void start_drive() {
    std::string scenario = slurp(kSrc + "/config/scenarios/quasi_constant.yaml");
    // No gravity and (below) a zero reference: the enable is no torque step, whose settling would
    // cover the first revolution's ripple; a large inertia: the speed stays across the restarts.
    replace_all(scenario, "inertia_kg_m2: 10.0", "inertia_kg_m2: 1000.0\n    gravity_torque_nm: 0.0");
    ASSERT_TRUE(write_file(path("scenario.yaml"), scenario));
    std::string v = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    replace_all(v, "iface: vcan0", "iface: " + kIface);
    replace_all(v, "plant_start: first_sync", "plant_start: enable");
    ASSERT_TRUE(write_file(path("vdrive.yaml"), v));
    drive_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--scenario",
                                 path("scenario.yaml")},
        path("vdrive.log"));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  // The demo configuration on this bus, AFC `mode`, the map enabled, the state in the test's folder.
  std::string config(const std::string& mode) const {
    std::string d = slurp(kSrc + "/config/hdtorqued-demo.yaml");
    replace_all(d, "interface: vcan0", "interface: " + kIface);
    replace_all(d, "/tmp/hdtorqued-demo.sock", sock_);
    replace_all(d, "        mode: off                 # switched on at run time\n",
                "        mode: " + mode + "\n        map: {enabled: true}\n");
    replace_all(d, "    reference:\n      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
                "    reference:\n      type: constant\n      value_nm: 0\n");
    replace_all(d, "imc: {wc_rad_s: 200, order: 4}", "imc: {design: input_disturbance, wc_rad_s: 300}");
    return d + "state_directory: " + (dir_ / "state").string() + "\n";
  }
  // hdtorqued with `mode`; waits for `cycles` controlled cycles (telemetry) and returns them.
  Trace run(const std::string& name, const std::string& mode, std::size_t cycles = kRunCycles) {
    EXPECT_TRUE(write_file(path(name + ".yaml"), config(mode)));
    const std::string tel = path(name + ".csv");
    daemon_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--config", path(name + ".yaml"), "--telemetry", tel},
        path(name + ".log"));
    const bool ok = wait_for([&] {
      return read_telemetry_csv(tel).controlling_rows(0) > cycles + 20 || !daemon_->alive();
    }, 600);
    EXPECT_TRUE(ok && daemon_->alive()) << name << ": " << slurp(path(name + ".log"));
    return trace(tel, cycles);
  }
  static Trace trace(const std::string& tel, std::size_t cycles) {
    Trace tr;
    const TelemetryCsv c = read_telemetry_csv(tel);
    std::size_t b = 0;
    while (b < c.rows.size() && (c.at(b, "controlling") < 0.5 || c.at(b, "axis") > 0.5)) ++b;
    for (std::size_t i = b; i < c.rows.size() && tr.t.size() < cycles; ++i) {
      if (c.at(i, "axis") > 0.5) continue;
      tr.t.push_back(c.at(i, "t_s"));
      tr.theta.push_back(c.at(i, "theta_m_rad"));
      tr.e.push_back(c.at(i, "y_nm") - c.at(i, "r_nm"));
    }
    return tr;
  }
  int ctl(const std::vector<std::string>& args, const std::string& out_name) {
    std::vector<std::string> argv{kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "20000"};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_to_exit(argv, path(out_name), 60);
  }

  fs::path dir_;
  std::string sock_;
  std::unique_ptr<ChildProcess> drive_, daemon_;
};

std::vector<hdtorque::control::RippleWindow> windows(const Trace& t, int h) {
  return hdtorque::control::ripple_windows(t.t, t.theta, t.e, h);
}

// Per window: 20 log10 of the run's amplitude over IMC alone's level (the mean of its windows; the
// speed and the ripple are steady).
std::vector<double> versus(const Trace& run, const Trace& base, int h) {
  const auto wr = windows(run, h), wb = windows(base, h);
  const double level = hdtorque::control::mean_amplitude(wb, 0, wb.size());
  std::vector<double> db;
  for (const auto& w : wr) db.push_back(20.0 * std::log10(w.amplitude_nm / level));
  return db;
}

// Revolutions from the first controlled cycle until every later window is below -20 dB (NaN: never).
double converge_rev(const std::vector<double>& db) {
  double rev = std::nan("");
  for (std::size_t i = db.size(); i-- > 0;) {
    if (db[i] > -20.0) break;
    rev = 0.5 * static_cast<double>(i);
  }
  return rev;
}

std::string first_windows(const std::vector<double>& db) {
  std::string s;
  char b[32];
  for (std::size_t i = 0; i < std::min<std::size_t>(4, db.size()); ++i) {
    std::snprintf(b, sizeof b, "%s%.1f", i ? " / " : "", db[i]);
    s += b;
  }
  return s + " dB";
}

}  // namespace

TEST_F(WarmStart, a_saved_map_starts_converged_after_a_restart_and_a_map_of_another_drive_or_phase_is_discarded) {
  start_drive();
  ASSERT_FALSE(HasFatalFailure());

  // 1. IMC alone, then DOB-AFC switched on; its map saved by hdtorquectl and at the stop.
  const Trace imc = run("run1", "off");
  ASSERT_EQ(imc.t.size(), kRunCycles);
  ASSERT_EQ(ctl({"afc", "on"}, "afc_on.txt"), 0) << slurp(path("afc_on.txt"));
  {
    const std::string tel = path("run1.csv");
    const std::size_t at = read_telemetry_csv(tel).controlling_rows(0);
    ASSERT_TRUE(wait_for([&] { return read_telemetry_csv(tel).controlling_rows(0) > at + 1200 || !daemon_->alive(); }, 600));
  }
  ASSERT_EQ(ctl({"afc", "save"}, "save.txt"), 0) << slurp(path("save.txt"));
  const std::string map = map_file();
  ASSERT_FALSE(map.empty()) << slurp(path("save.txt"));
  EXPECT_NE(slurp(path("save.txt")).find("entries in " + map), std::string::npos) << slurp(path("save.txt"));
  stop_daemon();
  EXPECT_NE(slurp(path("run1.log")).find("AFC map saved at stop"), std::string::npos);

  // 2. The warm start on the same running drive.
  const Trace warm = run("run2", "dob");
  stop_daemon();
  const std::string log2 = slurp(path("run2.log"));
  EXPECT_NE(log2.find("warm start"), std::string::npos) << log2;
  EXPECT_NE(log2.find("AFC map kept after two revolutions"), std::string::npos) << log2;
  {
    // The checked revolution's residual of ξ (worst harmonic) against the level estimated without the map.
    const std::size_t k = log2.find("AFC map kept after two revolutions");
    const std::size_t r = log2.find("residual ", k), l = log2.find(" Nm, ", r);
    ASSERT_TRUE(k != std::string::npos && r != std::string::npos && l != std::string::npos) << log2;
    const double res = std::strtod(log2.c_str() + r + 9, nullptr), lvl = std::strtod(log2.c_str() + l + 5, nullptr);
    std::printf("[measured] warm start over vcan: second revolution, worst harmonic residual of xi %.4f Nm against "
                "%.4f Nm estimated without the map (%.1f dB)\n", res, lvl, 20.0 * std::log10(res / lvl));
    EXPECT_LT(res, 0.7 * lvl);
  }
  EXPECT_EQ(log2.find("frozen by the divergence guard"), std::string::npos) << log2;

  // 3. The map with another drive's identity: discarded at the start (one line), a cold start.
  std::string text = slurp(map);
  ASSERT_NE(text.find("serial: 1}"), std::string::npos) << text;
  replace_all(text, "serial: 1}", "serial: 99}");
  ASSERT_TRUE(write_file(map, text));
  const Trace cold = run("run3", "dob");
  stop_daemon();
  const std::string log3 = slurp(path("run3.log"));
  EXPECT_NE(log3.find("discarded: actuator identity (0x1018) differs"), std::string::npos) << log3;
  EXPECT_EQ(log3.find("AFC map kept"), std::string::npos) << log3;

  // 4. The map saved at the end of 3 (its own drive again) with the ripple phase turned by 180°.
  text = slurp(map);
  ASSERT_NE(text.find("serial: 1}"), std::string::npos) << "the clean stop of run 3 did not save the map:\n" << text;
  const std::regex num(R"((a_nm|b_nm): (-?)([0-9.eE+-]+))");
  text = std::regex_replace(text, num, "$1: -$2$3");
  replace_all(text, "--", "");
  ASSERT_TRUE(write_file(map, text));
  const Trace turned = run("run4", "dob");
  stop_daemon();
  const std::string log4 = slurp(path("run4.log"));
  EXPECT_NE(log4.find("AFC map discarded after two revolutions"), std::string::npos) << log4;

  ASSERT_EQ(warm.t.size(), kRunCycles);
  ASSERT_EQ(cold.t.size(), kRunCycles);
  ASSERT_EQ(turned.t.size(), kRunCycles);
  for (int h : {2, 4}) {
    const auto w = versus(warm, imc, h), c = versus(cold, imc, h), t = versus(turned, imc, h);
    std::printf("[measured] warm start over vcan, h%d against IMC alone: warm %s, -20 dB for good after %.1f rev; "
                "cold (other identity) %s, after %.1f rev; 180-degree map %s, after %.1f rev\n",
                h, first_windows(w).c_str(), converge_rev(w), first_windows(c).c_str(), converge_rev(c),
                first_windows(t).c_str(), converge_rev(t));
    // The first half revolution holds the enable and the speed estimate's rise from zero.
    if (h == 2) {
      EXPECT_LE(converge_rev(w), 0.5);      // NaN (never) fails
      EXPECT_LE(converge_rev(t), 6.0);      // discarded after 2 rev, then from zero
    } else {
      // h4 (0.4 Nm) is held at its map entry for two revolutions, close to the sensor's floor:
      // a map entry that is the estimate of one cycle (not its mean) leaves it at -11 dB there.
      EXPECT_LE(converge_rev(w), 1.0);
    }
  }
}
