// hdtorqued on the two vendor drives hd-vdrive emulates from their EDS files, end to end on a real
// SocketCAN bus (vcan2), real processes only: hd-vdrive --eds tests/data/eds/<drive>_cst.eds
// --profile config/drives/<drive>-vdrive.yaml (lockstep, the demo's quasi-constant plant), and
// hdtorqued with the shipped config/drives/<drive>.yaml. Each run: `--check-config` passes, the boot
// reaches operation enabled (the drive's quirks: absent 0x1006/0x6076, COB-ID bit 30, TPDO inhibit
// times, 0x6072 at 10 %, rated torque in µNm or by rated current, a 32-bit sensor in TPDO2, the
// position on the output shaft), the torque scaling is 0.035 Nm per 0x6071 step at the output, and
// the demo experiment runs: IMC alone, then `hdtorquectl afc on`; h2 of e = y − r falls by 30 dB or
// more (daemon/design/ripple_metrics.h, half-revolution windows). Time under user-mode Linux is not
// real: plant time advances per SYNC; timeouts only bound things happening at all.
// Drives.sensor_*: the torque sensor on its own CiA 404 node (hd-vdrive --sensor-node 5, the demo
// configuration with axes[0].sensor_node): both nodes boot, the demo experiment as above, then the
// sensor node's TPDOs stop (zero torque, status names the sensor node) and come back, then its
// heartbeat stops (the axis faults: zero torque and quick stop to the drive, status names it).
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "daemon/design/ripple_metrics.h"
#include "tests/support/bus_capture.h"
#include "tests/support/child_process.h"
#include "tests/support/telemetry_csv.h"
#include "tests/support/text_util.h"
#include "tests/support/vdrive_control.h"

namespace fs = std::filesystem;
using namespace hdtorque::test;

namespace {

const std::string kIface = "vcan2";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;
constexpr std::size_t kImcCycles = 1000, kAfcCycles = 2000;

struct Trace {
  std::vector<double> t, theta, e;
};

class Drives : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface)) GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    dir_ = fs::temp_directory_path() / ("hdtd-" + std::to_string(getpid()));
    fs::create_directories(dir_);
    sock_ = (dir_ / "ctl.sock").string();
  }
  void TearDown() override {
    if (daemon_) daemon_->stop(SIGTERM, 120);
    daemon_.reset();
    drive_.reset();
    if (::testing::Test::HasFailure()) {
      for (const char* name : {"hdtorqued", "vdrive", "check", "afc", "status"}) {
        const std::string l = slurp(path(std::string(name) + ".log"));
        std::fprintf(stderr, "---- %s log (%zu bytes) ----\n%s\n", name, l.size(),
                     l.substr(l.size() > 6000 ? l.size() - 6000 : 0).c_str());
      }
    }
    // HDT_TEST_KEEP_DIR: keep the run's files (configurations, logs, telemetry).
    if (const char* keep = std::getenv("HDT_TEST_KEEP_DIR"); keep && *keep) {
      std::error_code ec;
      const fs::path to = fs::path(keep) / ("Drives-" + name_);
      fs::create_directories(to, ec);
      fs::copy(dir_, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
    }
    if (!::testing::Test::HasFailure()) fs::remove_all(dir_);
  }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }
  std::size_t controlled_rows() { return read_telemetry_csv(path("telemetry.csv")).controlling_rows(0); }

  // The whole run on one drive; the figures printed and checked. drive "hd-vdrive": the built-in
  // drive with the demo's configuration (the same measurement, as a reference).
  void run_drive(const std::string& drive) {
    name_ = drive;
    const bool builtin = drive == "hd-vdrive";
    // The shipped configuration on this test's bus, socket and telemetry, its EDS found from here.
    const std::string cfg_file = builtin ? "/config/hdtorqued-demo.yaml" : "/config/drives/" + drive + ".yaml";
    std::string cfg = slurp(kSrc + cfg_file);
    ASSERT_FALSE(cfg.empty()) << cfg_file;
    replace_all(cfg, "interface: vcan0", "interface: " + kIface);
    replace_all(cfg, builtin ? "/tmp/hdtorqued-demo.sock" : "/tmp/hdtorqued-" + drive + ".sock", sock_);
    replace_all(cfg, "../../tests/data/eds/", kSrc + "/tests/data/eds/");
    ASSERT_TRUE(write_file(path("hdtorqued.yaml"), cfg));
    ASSERT_EQ(run_to_exit({kBin + "/hdtorqued", "--check-config", path("hdtorqued.yaml")}, path("check.log"), 120), 0)
        << slurp(path("check.log"));

    std::string v = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    replace_all(v, "iface: vcan0", "iface: " + kIface);
    replace_all(v, "plant_start: first_sync", "plant_start: enable");
    ASSERT_TRUE(write_file(path("vdrive.yaml"), v));
    std::vector<std::string> vargs{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--scenario",
                                   kSrc + "/config/scenarios/quasi_constant.yaml"};
    if (!builtin) {
      for (const std::string& a : {std::string("--eds"), kSrc + "/tests/data/eds/" + drive + "_cst.eds",
                                   std::string("--profile"), kSrc + "/config/drives/" + drive + "-vdrive.yaml"})
        vargs.push_back(a);
    }
    drive_ = std::make_unique<ChildProcess>(vargs, path("vdrive.log"));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    ASSERT_TRUE(drive_->alive()) << slurp(path("vdrive.log"));
    daemon_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--config", path("hdtorqued.yaml"), "--telemetry",
                                 path("telemetry.csv")},
        path("hdtorqued.log"));
    ASSERT_TRUE(wait_for([&] { return controlled_rows() > kImcCycles + 50 || !daemon_->alive(); }, 180))
        << "the axis never came under control";
    ASSERT_TRUE(daemon_->alive()) << slurp(path("hdtorqued.log"));

    const std::vector<std::string> ctl{kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "20000"};
    auto with = [&](std::vector<std::string> a) {
      std::vector<std::string> argv = ctl;
      argv.insert(argv.end(), a.begin(), a.end());
      return argv;
    };
    ASSERT_EQ(run_to_exit(with({"status"}), path("status.log"), 60), 0) << slurp(path("status.log"));
    const std::string status = slurp(path("status.log"));
    EXPECT_NE(status.find("operation enabled"), std::string::npos) << status;
    EXPECT_NE(status.find("0.035"), std::string::npos) << "torque scaling per 0x6071 step:\n" << status;
    ASSERT_EQ(run_to_exit(with({"afc", "on", "--axis", "0"}), path("afc.log"), 60), 0) << slurp(path("afc.log"));
    const std::size_t switched = controlled_rows();
    ASSERT_TRUE(wait_for([&] { return controlled_rows() > switched + kAfcCycles || !daemon_->alive(); }, 900))
        << "run too short";
    EXPECT_EQ(daemon_->stop(SIGTERM, 120), 0);
    daemon_.reset();

    // The rows of axis 0 under control: IMC alone from 200 cycles on, DOB-AFC after the switch.
    const TelemetryCsv c = read_telemetry_csv(path("telemetry.csv"));
    Trace imc, afc;
    std::size_t k = 0;
    for (std::size_t i = 0; i < c.rows.size(); ++i) {
      if (c.at(i, "axis") > 0.5 || c.at(i, "controlling") < 0.5) continue;
      ++k;
      // The rows after the first kAfcCycles with the AFC are the SIGTERM stop ramp: left out.
      Trace* tr = c.at(i, "afc_mode") > 0.5 ? (afc.t.size() < kAfcCycles ? &afc : nullptr)
                                             : (k > 200 && afc.t.empty() ? &imc : nullptr);
      if (tr == nullptr) continue;
      tr->t.push_back(c.at(i, "t_s"));
      tr->theta.push_back(c.at(i, "theta_m_rad"));
      tr->e.push_back(c.at(i, "y_nm") - c.at(i, "r_nm"));
    }
    ASSERT_GT(imc.t.size(), 600u) << "IMC-alone rows";
    ASSERT_EQ(afc.t.size(), kAfcCycles) << "rows with the AFC on";
    for (int h : {2, 4}) {
      const auto wi = hdtorque::control::ripple_windows(imc.t, imc.theta, imc.e, h);
      const auto wa = hdtorque::control::ripple_windows(afc.t, afc.theta, afc.e, h);
      ASSERT_GT(wi.size(), 8u);
      ASSERT_GT(wa.size(), 16u);
      const double base = hdtorque::control::mean_amplitude(wi, 0, wi.size());
      const double late = hdtorque::control::mean_amplitude(wa, wa.size() / 2, wa.size());
      const double db = 20.0 * std::log10(late / base);
      std::printf("[measured] %s: h%d IMC alone %.4f Nm, DOB-AFC (last half of %zu windows) "
                  "%.5f Nm: %.1f dB\n",
                  builtin ? "hd-vdrive (built-in dictionary)" : (drive + " emulated from its EDS").c_str(), h, base,
                  wa.size(), late, db);
      if (h == 2) {
        EXPECT_LE(db, -30.0) << drive << ": h2";
      } else {
        EXPECT_LE(db, -12.0) << drive << ": h4";  // the 1 mV sensor's floor (0.01 Nm)
      }
    }
  }

  // h2 and h4 of e = y − r with IMC alone and with DOB-AFC, from the telemetry rows of axis 0 (the
  // first kAfcCycles with the AFC on). h2 must fall by 30 dB.
  void check_ripple(const std::string& label) {
    const TelemetryCsv c = read_telemetry_csv(path("telemetry.csv"));
    Trace imc, afc;
    std::size_t k = 0;
    for (std::size_t i = 0; i < c.rows.size(); ++i) {
      if (c.at(i, "axis") > 0.5 || c.at(i, "controlling") < 0.5) continue;
      ++k;
      Trace* tr = c.at(i, "afc_mode") > 0.5 ? (afc.t.size() < kAfcCycles ? &afc : nullptr)
                                             : (k > 200 && afc.t.empty() ? &imc : nullptr);
      if (tr == nullptr) continue;
      tr->t.push_back(c.at(i, "t_s"));
      tr->theta.push_back(c.at(i, "theta_m_rad"));
      tr->e.push_back(c.at(i, "y_nm") - c.at(i, "r_nm"));
    }
    ASSERT_GT(imc.t.size(), 600u) << "IMC-alone rows";
    ASSERT_EQ(afc.t.size(), kAfcCycles) << "rows with the AFC on";
    const auto wi = hdtorque::control::ripple_windows(imc.t, imc.theta, imc.e, 2);
    const auto wa = hdtorque::control::ripple_windows(afc.t, afc.theta, afc.e, 2);
    ASSERT_GT(wi.size(), 8u);
    ASSERT_GT(wa.size(), 16u);
    const double base = hdtorque::control::mean_amplitude(wi, 0, wi.size());
    const double late = hdtorque::control::mean_amplitude(wa, wa.size() / 2, wa.size());
    const double db = 20.0 * std::log10(late / base);
    std::printf("[measured] %s: h2 IMC alone %.4f Nm, DOB-AFC (last half of %zu windows) %.5f Nm: %.1f dB\n",
                label.c_str(), base, wa.size(), late, db);
    EXPECT_LE(db, -30.0) << label << ": h2";
  }

  fs::path dir_;
  std::string sock_, name_;
  std::unique_ptr<ChildProcess> drive_, daemon_;
};

}  // namespace

TEST_F(Drives, epos4_boots_from_its_eds_scales_torque_in_uNm_and_cancels_h2_by_30_dB) { run_drive("epos4"); }

TEST_F(Drives, c5e_boots_from_its_eds_scales_torque_by_rated_current_and_cancels_h2_by_30_dB) { run_drive("c5e"); }

// The same measurement on the built-in drive with the demo's configuration: what the two above are
// compared with.
TEST_F(Drives, builtin_hd_vdrive_with_the_demo_configuration_cancels_h2_by_30_dB) { run_drive("hd-vdrive"); }

namespace {
// The newest frame with COB-ID `id` captured at or after index `from`; nullptr when none.
const CapturedFrame* last_of(const std::vector<CapturedFrame>& fr, std::uint32_t id, std::size_t from = 0) {
  for (std::size_t i = fr.size(); i > from; --i)
    if (fr[i - 1].id == id && !fr[i - 1].rtr) return &fr[i - 1];
  return nullptr;
}
constexpr std::uint16_t kOperationEnabledMask = 0x006F, kOperationEnabled = 0x0027;
}  // namespace

TEST_F(Drives, sensor_on_its_own_cia404_node_cancels_h2_by_30_dB_and_its_loss_stops_the_axis_at_zero_torque) {
  name_ = "sensor404";
  std::string cfg = slurp(kSrc + "/config/hdtorqued-demo.yaml");
  ASSERT_FALSE(cfg.empty());
  replace_all(cfg, "interface: vcan0", "interface: " + kIface);
  replace_all(cfg, "/tmp/hdtorqued-demo.sock", sock_);
  // A lost sensor TPDO costs one lockstep timeout per cycle: shorter than the demo's 2 s.
  replace_all(cfg, "lockstep_tpdo_timeout_ms: 2000", "lockstep_tpdo_timeout_ms: 300");
  replace_all(cfg, "heartbeat_timeout_ms: 10000", "heartbeat_timeout_ms: 3000");
  const std::string drive_sensor = "    pdo:\n      torque_sensor_index: 0x2110\n      torque_sensor_subindex: 0\n";
  ASSERT_NE(cfg.find(drive_sensor), std::string::npos);
  replace_all(cfg, drive_sensor,
              "    sensor_node:\n      node_id: 5\n      scale_nm_per_count: 0.0001\n      heartbeat_consumer_ms: 1000\n"
              "    pdo:\n");
  ASSERT_NE(cfg.find("    sensors:\n      torque_nm_per_lsb: 0.01\n"), std::string::npos);
  replace_all(cfg, "    sensors:\n      torque_nm_per_lsb: 0.01\n", "");
  ASSERT_TRUE(write_file(path("hdtorqued.yaml"), cfg));
  ASSERT_EQ(run_to_exit({kBin + "/hdtorqued", "--check-config", path("hdtorqued.yaml")}, path("check.log"), 120), 0)
      << slurp(path("check.log"));

  std::string v = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
  replace_all(v, "iface: vcan0", "iface: " + kIface);
  replace_all(v, "plant_start: first_sync", "plant_start: enable");
  ASSERT_TRUE(write_file(path("vdrive.yaml"), v));
  const std::string vsock = path("vdrive.sock");
  drive_ = std::make_unique<ChildProcess>(
      std::vector<std::string>{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--scenario",
                               kSrc + "/config/scenarios/quasi_constant.yaml", "--sensor-node", "5",
                               "--control-socket", vsock},
      path("vdrive.log"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(drive_->alive()) << slurp(path("vdrive.log"));
  BusCapture bus(kIface);
  ASSERT_TRUE(bus.ok()) << bus.error();
  daemon_ = std::make_unique<ChildProcess>(
      std::vector<std::string>{kBin + "/hdtorqued", "--config", path("hdtorqued.yaml"), "--telemetry",
                               path("telemetry.csv")},
      path("hdtorqued.log"));
  ASSERT_TRUE(wait_for([&] { return controlled_rows() > kImcCycles + 50 || !daemon_->alive(); }, 180))
      << "the axis never came under control";
  ASSERT_TRUE(daemon_->alive()) << slurp(path("hdtorqued.log"));

  const std::vector<std::string> ctl{kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "20000"};
  auto status = [&] {
    std::vector<std::string> argv = ctl;
    argv.push_back("status");
    (void)run_to_exit(argv, path("status.log"), 60);
    return slurp(path("status.log"));
  };
  {
    // Both nodes booted: the sensor node answered as a CiA 404 device and sends its TPDO 0x185.
    const std::string st = status();
    EXPECT_NE(st.find("operation enabled"), std::string::npos) << st;
    const auto fr = bus.frames();
    const CapturedFrame* s = last_of(fr, 0x185);
    ASSERT_NE(s, nullptr) << "no TPDO from the sensor node";
    EXPECT_EQ(s->len, 4u) << "0x9130:01 INTEGER32";
    const CapturedFrame* t1 = last_of(fr, 0x181);
    ASSERT_NE(t1, nullptr);
    EXPECT_EQ(t1->len, 6u) << "the drive's TPDO1 carries no sensor: statusword + position";
  }
  {
    std::vector<std::string> argv = ctl;
    for (const char* a : {"afc", "on", "--axis", "0"}) argv.push_back(a);
    ASSERT_EQ(run_to_exit(argv, path("afc.log"), 60), 0) << slurp(path("afc.log"));
  }
  const std::size_t switched = controlled_rows();
  ASSERT_TRUE(wait_for([&] { return controlled_rows() > switched + kAfcCycles || !daemon_->alive(); }, 900))
      << "run too short";
  check_ripple("torque sensor on its own CiA 404 node");

  // 1. The sensor node's TPDOs stop: missed samples, zero torque; the drive itself stays enabled.
  ASSERT_EQ(vdrive_command(vsock, "sensor tpdo drop all"), "ok");
  std::string st;
  ASSERT_TRUE(wait_for([&] { st = status(); return st.find("sensor node 5: TPDOs missing") != std::string::npos; }, 60))
      << st;
  {
    // The next three RPDOs (one per lockstep timeout) carry target torque 0.
    const std::size_t from = bus.size();
    std::vector<CapturedFrame> rpdos;
    ASSERT_TRUE(wait_for([&] {
      rpdos.clear();
      const auto all = bus.frames();
      for (std::size_t i = from; i < all.size(); ++i)
        if (all[i].id == 0x201) rpdos.push_back(all[i]);
      return rpdos.size() >= 3;
    }, 60));
    for (const auto& r : rpdos) EXPECT_EQ(r.u16(2), 0u) << "target torque of an RPDO after the sensor's TPDOs stopped";
    const auto fr = bus.frames();
    const CapturedFrame* t1 = last_of(fr, 0x181);
    ASSERT_NE(t1, nullptr);
    EXPECT_EQ(t1->u16(0) & kOperationEnabledMask, kOperationEnabled) << "the drive is enabled, at zero torque";
  }
  ASSERT_EQ(vdrive_command(vsock, "sensor tpdo resume"), "ok");
  ASSERT_TRUE(wait_for([&] { st = status(); return st.find("  controlling (running)") != std::string::npos; }, 120))
      << st;

  // 2. Its heartbeat stops: the axis faults, zero torque and quick stop to the drive, then no RPDOs.
  const std::size_t before = bus.size();
  ASSERT_EQ(vdrive_command(vsock, "sensor heartbeat off"), "ok");
  ASSERT_TRUE(wait_for([&] { st = status(); return st.find("sensor node fault") != std::string::npos; }, 60)) << st;
  EXPECT_NE(st.find("sensor node 5: heartbeat lost"), std::string::npos) << st;
  EXPECT_NE(st.find("not controlling"), std::string::npos) << st;
  ASSERT_TRUE(wait_for([&] {
    const auto fr = bus.frames();
    const CapturedFrame* r = last_of(fr, 0x201, before);
    return r != nullptr && r->u16(0) == 0x0002 && fr.back().t_ns - r->t_ns > 500'000'000;
  }, 60)) << "no RPDO with the quick-stop controlword, or RPDOs go on";
  const auto fr = bus.frames();
  const CapturedFrame* r = last_of(fr, 0x201, before);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->u16(2), 0u) << "target torque of the last RPDO";
  const CapturedFrame* t1 = last_of(fr, 0x181, before);
  ASSERT_NE(t1, nullptr);
  EXPECT_NE(t1->u16(0) & kOperationEnabledMask, kOperationEnabled) << "the drive left operation enabled";

  // 3. Heartbeat back, fault reset: both nodes boot again and the axis is enabled. Then an EMCY from
  // the sensor node: the same fault, named with its code, and the torque goes to zero.
  ASSERT_EQ(vdrive_command(vsock, "sensor heartbeat on"), "ok");
  {
    std::vector<std::string> argv = ctl;
    for (const char* a : {"fault", "reset", "--axis", "0"}) argv.push_back(a);
    ASSERT_EQ(run_to_exit(argv, path("reset.log"), 60), 0) << slurp(path("reset.log"));
  }
  ASSERT_TRUE(wait_for([&] { st = status(); return st.find("operation enabled") != std::string::npos; }, 120)) << st;
  const std::size_t before_emcy = bus.size();
  ASSERT_EQ(vdrive_command(vsock, "sensor emcy 0x8110"), "ok");
  ASSERT_TRUE(wait_for([&] { st = status(); return st.find("sensor node fault") != std::string::npos; }, 60)) << st;
  EXPECT_NE(st.find("EMCY 0x8110"), std::string::npos) << st;
  ASSERT_TRUE(wait_for([&] {
    const auto fr2 = bus.frames();
    const CapturedFrame* r2 = last_of(fr2, 0x201, before_emcy);
    return r2 != nullptr && r2->u16(0) == 0x0002 && fr2.back().t_ns - r2->t_ns > 500'000'000;
  }, 60)) << "no RPDO with the quick-stop controlword after the sensor's EMCY, or RPDOs go on";
  const auto fr3 = bus.frames();
  const CapturedFrame* r3 = last_of(fr3, 0x201, before_emcy);
  ASSERT_NE(r3, nullptr);
  EXPECT_EQ(r3->u16(2), 0u) << "target torque of the last RPDO after the sensor's EMCY";
}
