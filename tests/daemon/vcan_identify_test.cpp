// `hdtorquectl identify` end to end on a real SocketCAN bus (vcan2): hd-vdrive in lockstep mode
// simulates an actuator whose plant (config/scenarios/ident_*.yaml, output locked) the daemon is not
// told about — its controller keeps the nominal model — and the identified model is compared with
// the plant the drive simulates. Also the refusals and the stop on a drive fault mid-run.
// Time under user-mode Linux is not real: timeouts are generous bounds for things to happen at all.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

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

// The nominal plant's first mode and DC gain (roots of s^4 + 998.95 s^3 + 1.22e6 s^2 + 7.28e7 s
// + 4.84e10; numerator 4.83e10).
constexpr double kWn1 = 205.06362379018793;
constexpr double kZeta1 = 0.06770647936299805;
constexpr double kDc = 4.83e10 / 4.84e10;

struct Plant {
  const char* scenario;  // config/scenarios/ident_<scenario>.yaml
  double wn1, zeta1, dc;
};

std::ostream& operator<<(std::ostream& o, const Plant& p) { return o << p.scenario; }

// The record file, read back: columns by name, comment lines as key -> value.
struct Record {
  std::vector<double> exc, u, y, sat;
  std::vector<long> idx;
  std::string stop_reason = "(missing)";
  double bias = std::nan("");
};

Record read_record(const std::string& path) {
  Record r;
  std::ifstream in(path);
  std::string line;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    if (line.rfind("# stop_reason:", 0) == 0) {
      r.stop_reason = line.substr(14);
      while (!r.stop_reason.empty() && r.stop_reason.front() == ' ') r.stop_reason.erase(0, 1);
      continue;
    }
    if (line.rfind("# excitation.bias_nm:", 0) == 0) {
      r.bias = std::strtod(line.c_str() + 21, nullptr);
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) f.push_back(cell);
    if (header.empty()) {
      header = f;
      continue;
    }
    if (f.size() != header.size()) continue;
    for (std::size_t c = 0; c < f.size(); ++c) {
      const double v = std::strtod(f[c].c_str(), nullptr);
      if (header[c] == "i") r.idx.push_back(std::lround(v));
      else if (header[c] == "excitation_nm") r.exc.push_back(v);
      else if (header[c] == "u_nm") r.u.push_back(v);
      else if (header[c] == "y_nm") r.y.push_back(v);
      else if (header[c] == "saturated") r.sat.push_back(v);
    }
  }
  return r;
}

// The number after `key` at or after `from` in text; NaN when missing.
double number_after(const std::string& text, const std::string& key, std::size_t from = 0) {
  const std::size_t p = text.find(key, from);
  if (p == std::string::npos) return std::nan("");
  return std::strtod(text.c_str() + p + key.size(), nullptr);
}

class IdentifyBus : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface)) GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    static int n = 0;
    dir_ = fs::temp_directory_path() / ("hdti-" + std::to_string(getpid()) + "-" + std::to_string(++n));
    fs::create_directories(dir_);
    sock_ = (dir_ / "ctl.sock").string();
  }
  void TearDown() override {
    if (daemon_) daemon_->stop(SIGTERM, 60);
    daemon_.reset();
    drive_.reset();
    if (::testing::Test::HasFailure()) {
      for (const char* name : {"hdtorqued", "identify"}) {
        const std::string l = slurp(path(std::string(name) + ".log"));
        std::fprintf(stderr, "---- %s log (%zu bytes) ----\n%s\n", name, l.size(),
                     l.substr(l.size() > 8000 ? l.size() - 8000 : 0).c_str());
      }
    } else {
      // HDT_TEST_KEEP_DIR: keep the run's files (result, record, Bode plot, logs) for docs/ and
      // offline fits (hdtorque-ident --from-csv).
      if (const char* keep = std::getenv("HDT_TEST_KEEP_DIR"); keep && *keep) {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        std::string name = std::string(info->test_suite_name()) + "." + info->name();
        for (char& c : name)
          if (c == '/') c = '_';
        std::error_code ec;
        fs::create_directories(fs::path(keep) / name, ec);
        fs::copy(dir_, fs::path(keep) / name, fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
      }
      fs::remove_all(dir_);
    }
  }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }

  // scenario: ident_<scenario>.yaml, or a file name of config/scenarios (ending in .yaml).
  void start(const std::string& scenario, const std::vector<Edit>& edits = {}) {
    std::string v = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    replace_all(v, "iface: vcan0", "iface: " + kIface);
    replace_all(v, "plant_start: first_sync", "plant_start: enable");
    ASSERT_TRUE(write_file(path("vdrive.yaml"), v));
    drive_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--scenario",
                                 kSrc + "/config/scenarios/" +
                                     (scenario.find(".yaml") == std::string::npos ? "ident_" + scenario + ".yaml"
                                                                                  : scenario),
                                 "--control-socket", path("vdrive.sock")},
        path("vdrive.log"));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    std::string d = slurp(kSrc + "/config/hdtorqued-demo.yaml");
    replace_all(d, "interface: vcan0", "interface: " + kIface);
    replace_all(d, "/tmp/hdtorqued-demo.sock", sock_);
    ASSERT_TRUE(write_file(path("hdtorqued.yaml"), apply_edits(d, edits, "config/hdtorqued-demo.yaml")));
    daemon_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--config", path("hdtorqued.yaml"), "--telemetry",
                                 path("telemetry.csv")},
        path("hdtorqued.log"));
    ASSERT_TRUE(wait_for([&] { return read_telemetry_csv(path("telemetry.csv")).controlling_rows(0) > 300; }, 300))
        << "the axis never came under control";
  }
  // hdtorquectl with these arguments; its exit code, output in FILE.
  int ctl(const std::vector<std::string>& args, const std::string& out_name, int timeout_s = 60) {
    std::vector<std::string> argv{kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "20000"};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_to_exit(argv, path(out_name), timeout_s);
  }
  std::string status() {
    ctl({"status"}, "status.txt");
    return slurp(path("status.txt"));
  }

  fs::path dir_;
  std::string sock_;
  std::unique_ptr<ChildProcess> drive_, daemon_;
};

class IdentifyPlant : public IdentifyBus, public ::testing::WithParamInterface<Plant> {};

}  // namespace

TEST_P(IdentifyPlant, identified_first_mode_and_dc_gain_match_the_simulated_plant) {
  const Plant& p = GetParam();
  start(p.scenario);
  const std::string out = path(std::string(p.scenario) + ".yaml");
  // No Bode plot here: python3 + matplotlib costs about two minutes of a user-mode Linux guest per
  // plot. The plot from `hdtorquectl identify` is checked by the end-to-end commissioning test
  // (vcan_commissioning_test.cpp), the plot itself by IdentCli.writes_a_bode_png_when_asked.
  const int rc = ctl({"identify", "--axis", "joint1", "--out", out, "--no-plot"}, "identify.log", 1800);
  const std::string said = slurp(path("identify.log"));
  ASSERT_EQ(rc, 0) << said;
  EXPECT_NE(said.find("period 4 of 4"), std::string::npos) << said;
  const std::string stem = path(p.scenario);
  ASSERT_TRUE(fs::exists(stem + ".record.csv"));
  ASSERT_TRUE(fs::exists(out));
  EXPECT_FALSE(fs::exists(stem + ".png")) << "--no-plot drew a plot: " << said;

  // The record: 1 settle + 4 periods of 2000 cycles = 10 s, u = bias + excitation within the limit.
  const Record rec = read_record(stem + ".record.csv");
  ASSERT_EQ(rec.u.size(), 10000u);
  EXPECT_EQ(rec.stop_reason, "");
  EXPECT_DOUBLE_EQ(rec.bias, 2.0);
  double max_u = 0.0, max_dev = 0.0, max_y = 0.0;
  for (std::size_t i = 0; i < rec.u.size(); ++i) {
    ASSERT_EQ(rec.idx[i], static_cast<long>(i));
    max_u = std::max(max_u, std::abs(rec.u[i]));
    max_y = std::max(max_y, std::abs(rec.y[i]));
    max_dev = std::max(max_dev, std::abs(rec.u[i] - (2.0 + rec.exc[i])));
    EXPECT_EQ(rec.sat[i], 0.0);
  }
  EXPECT_LE(max_u, 7.0 + 1e-9);  // 2 Nm bias + 5 Nm peak, far below the 98 Nm limit
  EXPECT_LT(max_dev, 1e-9);

  const std::string yaml = slurp(out);
  const std::size_t modes = yaml.find("modes:");
  ASSERT_NE(modes, std::string::npos) << yaml;
  const double wn = number_after(yaml, "wn_rad_s: ", modes);
  const double zeta = number_after(yaml, "zeta: ", modes);
  const double dc = number_after(yaml, "dc_gain: ");
  std::printf("[measured] %s: wn1 %.2f rad/s (true %.2f, %+.2f %%), zeta1 %.4f (true %.4f, %+.1f %%), DC gain %.4f "
              "(true %.4f, %+.2f %%); record 10000 cycles, max |u| %.2f Nm, max |y| %.2f Nm\n",
              p.scenario, wn, p.wn1, 100.0 * (wn / p.wn1 - 1.0), zeta, p.zeta1, 100.0 * (zeta / p.zeta1 - 1.0), dc, p.dc,
              100.0 * (dc / p.dc - 1.0), max_u, max_y);
  EXPECT_NEAR(wn / p.wn1, 1.0, 0.03);
  EXPECT_NEAR(zeta / p.zeta1, 1.0, 0.25);
  EXPECT_NEAR(dc / p.dc, 1.0, 0.03);
  // The result is only a file: the daemon went back to its own law (AFC off, its reference).
  const std::string st = status();
  EXPECT_NE(st.find("identification: done"), std::string::npos) << st;
  EXPECT_EQ(st.find("holding zero torque"), std::string::npos) << st;
}

INSTANTIATE_TEST_SUITE_P(
    Scenarios, IdentifyPlant,
    ::testing::Values(Plant{"resonance_07", 0.7 * kWn1, kZeta1, kDc}, Plant{"resonance_13", 1.3 * kWn1, kZeta1, kDc},
                      Plant{"damping_05", kWn1, 0.5 * kZeta1, kDc}, Plant{"damping_20", kWn1, 2.0 * kZeta1, kDc},
                      Plant{"dc_gain_08", kWn1, kZeta1, 3.864e10 / 4.84e10}),
    [](const ::testing::TestParamInfo<Plant>& i) { return std::string(i.param.scenario); });

// The gear as it is, identified over the bus at two amplitudes (hdtorquectl identify --amplitudes):
// one run per amplitude, fitted as one set. Its resonance moves with the amplitude and the detection
// lines show distortion above the noise (the linear counterpart: IdentRealGear in test_ident_real_gear).
// The set's proposal in FILE.yaml is designed for the axis' torque limit in the daemon configuration
// (--config; here 70 Nm instead of the demo's 98).
TEST_F(IdentifyBus, amplitude_set_on_the_real_gear_shows_distortion_and_the_resonance_moving) {
  start("ident_real_gear.yaml", {{"      torque_limit_nm: 98\n", "      torque_limit_nm: 70\n"}});
  const int rc = ctl({"--config", path("hdtorqued.yaml"), "identify", "--axis", "joint1", "--out", path("gear.yaml"),
                      "--excitation", "odd_multisine", "--bias", "20", "--amplitudes", "3,15", "--no-plot"},
                     "identify.log", 1200);
  const std::string said = slurp(path("identify.log"));
  ASSERT_EQ(rc, 0) << said;
  EXPECT_NE(said.find("run 1 of 2: amplitude 3 Nm"), std::string::npos) << said;
  EXPECT_NE(said.find("run 2 of 2: amplitude 15 Nm"), std::string::npos) << said;
  for (const char* f : {"gear-3.record.csv", "gear-15.record.csv", "gear-frf-3.csv", "gear-frf-15.csv",
                        "gear-distortion.csv", "gear-report.json", "gear.yaml"})
    EXPECT_TRUE(fs::exists(path(f))) << f << " missing; " << said;
  // Each record has its own amplitude, around the same bias.
  for (const auto& [file, amp] : {std::pair<const char*, double>{"gear-3.record.csv", 3.0}, {"gear-15.record.csv", 15.0}}) {
    const Record rec = read_record(path(file));
    ASSERT_FALSE(rec.u.empty()) << file;
    EXPECT_DOUBLE_EQ(rec.bias, 20.0) << file;
    double peak = 0.0;
    for (const double e : rec.exc) peak = std::max(peak, std::abs(e));
    EXPECT_NEAR(peak, amp, 1e-6) << file;
  }
  const std::string yaml = slurp(path("gear.yaml"));
  EXPECT_NE(yaml.find("amplitude_set:"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("# designed for a torque limit of 70 Nm"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("torque_limit_nm: 70"), std::string::npos) << yaml;
  EXPECT_NE(said.find("torque limit 70 Nm"), std::string::npos) << "the design step's proposal: " << said;
  const std::string json = slurp(path("gear-report.json"));
  EXPECT_NE(json.find("\"detected\": true"), std::string::npos) << json;
  EXPECT_NE(said.find("first resonance moves"), std::string::npos) << said;
  const std::size_t spread = json.find("\"wn1_spread\"");
  ASSERT_NE(spread, std::string::npos) << json;
  EXPECT_NE(json.find("\"significant\": true", spread), std::string::npos) << json;
  std::printf("[measured] real gear over the bus, 3 and 15 Nm around 20 Nm: %s\n",
              json.substr(spread, json.find('}', spread) - spread + 1).c_str());
  const std::string st = status();
  EXPECT_NE(st.find("identification: done"), std::string::npos) << st;
  EXPECT_EQ(st.find("holding zero torque"), std::string::npos) << st;
}

TEST_F(IdentifyBus, drive_fault_mid_run_aborts_with_the_reason_cuts_torque_and_holds_zero_until_fault_reset) {
  // 0x2310 is held by default (fault_policy.auto_reset_codes): here it is reset automatically.
  start("resonance_07", {{"auto_reset_codes: [0x81xx, 0x82xx, 0x87xx]", "auto_reset_codes: [0x23xx]"}});
  ChildProcess run({kBin + "/hdtorquectl", "--socket", sock_, "identify", "--axis", "0", "--out", path("f.yaml")},
                   path("identify.log"));
  ASSERT_TRUE(wait_for([&] { return slurp(path("identify.log")).find("period 1 of 4") != std::string::npos; }, 600))
      << slurp(path("identify.log"));
  const std::string fault_answer = vdrive_command(path("vdrive.sock"), "fault 0x2310");
  EXPECT_EQ(fault_answer.rfind("ok", 0), 0u) << fault_answer;
  const auto rc = run.wait(600);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 1);
  const std::string said = slurp(path("identify.log"));
  EXPECT_NE(said.find("identification aborted: drive fault"), std::string::npos) << said;
  EXPECT_FALSE(fs::exists(path("f.yaml"))) << "a model was written from an aborted run";
  const Record rec = read_record(path("f.record.csv"));
  EXPECT_EQ(rec.stop_reason, "drive fault");
  EXPECT_GT(rec.u.size(), 2000u);
  EXPECT_LT(rec.u.size(), 10000u);
  // The supervisor resets the fault (fault_policy: reset) and enables the axis again: it is controlled
  // but holds zero torque — no excitation, no law with stale state — until `fault reset`.
  ASSERT_TRUE(wait_for([&] { return status().find("holding zero torque") != std::string::npos; }, 120)) << status();
  ASSERT_TRUE(wait_for([&] { return status().find("CiA 402 operation enabled") != std::string::npos; }, 300)) << status();
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const TelemetryCsv t = read_telemetry_csv(path("telemetry.csv"));
  std::size_t fault_row = t.rows.size(), held_controlling = 0;
  for (std::size_t i = 0; i < t.rows.size(); ++i)
    if ((static_cast<unsigned>(t.at(i, "statusword")) & 0x0008u) != 0) {
      fault_row = i;
      break;
    }
  ASSERT_LT(fault_row, t.rows.size()) << "no fault statusword in the telemetry";
  for (std::size_t i = fault_row; i < t.rows.size(); ++i) {
    ASSERT_EQ(t.at(i, "u_nm"), 0.0) << "torque after the fault, telemetry row " << i;
    held_controlling += t.at(i, "controlling") != 0.0;
  }
  EXPECT_GT(held_controlling, 100u) << "the axis was not controlled again after the reset";
  std::printf("[measured] drive fault after %zu samples: torque zero in all %zu rows after it, %zu of them with "
              "the axis controlled again (hold)\n",
              rec.u.size(), t.rows.size() - fault_row, held_controlling);
  // `fault reset` ends the hold: the law (reset) runs its reference again.
  EXPECT_EQ(ctl({"fault", "reset", "--axis", "0"}, "reset.log"), 0) << slurp(path("reset.log"));
  EXPECT_TRUE(wait_for([&] { return status().find("holding zero torque") == std::string::npos; }, 60)) << status();
}

TEST_F(IdentifyBus, refusals_before_any_torque_and_the_locked_motion_guard_on_a_turning_output) {
  // The output turns (11.4 rps at the motor, config/scenarios/plant_mismatch.yaml): nothing that is
  // refused before the start moves it, and a --locked run stops on the motion guard.
  start("plant_mismatch.yaml", {{"on_fault: reset", "on_fault: stop"}});
  // Out of range: the band's top at or above the Nyquist frequency of the 1 ms cycle.
  EXPECT_EQ(ctl({"identify", "--axis", "0", "--out", path("n.yaml"), "--band", "2..600"}, "nyquist.log"), 2);
  const std::string ny = slurp(path("nyquist.log"));
  EXPECT_NE(ny.find("Nyquist"), std::string::npos) << ny;
  EXPECT_EQ(ctl({"identify", "--axis", "0", "--out", path("l.yaml"), "--amplitude", "90", "--bias", "10"}, "limit.log"),
            2);
  EXPECT_NE(slurp(path("limit.log")).find("exceeds the torque limit"), std::string::npos) << slurp(path("limit.log"));
  // Above the sample cap (identification.max_samples, 10^6): refused with the memory it implies.
  EXPECT_EQ(ctl({"identify", "--axis", "0", "--out", path("c.yaml"), "--samples", "1000000", "--periods", "1000"},
                "cap.log"),
            2);
  const std::string cap = slurp(path("cap.log"));
  EXPECT_NE(cap.find("1001000000 samples refused: above identification.max_samples = 1000000"), std::string::npos) << cap;
  EXPECT_NE(cap.find("it would hold 25041 MB of memory (25 bytes per sample"), std::string::npos) << cap;
  EXPECT_FALSE(fs::exists(path("c.record.csv")));
  // An output hdtorquectl cannot write (here a directory where FILE.yaml goes; the daemon could write
  // the record beside it): refused before the start, naming the path and the reason.
  fs::create_directories(path("d.yaml"));
  EXPECT_EQ(ctl({"identify", "--axis", "0", "--out", path("d.yaml"), "--no-plot"}, "unwritable.log"), 1);
  const std::string unw = slurp(path("unwritable.log"));
  EXPECT_NE(unw.find(path("d.yaml") + " cannot be written by this user"), std::string::npos) << unw;
  EXPECT_NE(unw.find("Is a directory"), std::string::npos) << unw;
  EXPECT_NE(unw.find("nothing was started"), std::string::npos) << unw;
  EXPECT_FALSE(fs::exists(path("d.record.csv")));
  EXPECT_EQ(slurp(path("hdtorqued.log")).find("identification started"), std::string::npos);
  // --locked on the turning output: the motion guard stops the run at once, torque to zero.
  EXPECT_EQ(ctl({"identify", "--axis", "0", "--out", path("m.yaml"), "--locked", "--no-plot"}, "guard.log", 600), 1);
  const std::string guard = slurp(path("guard.log"));
  EXPECT_NE(guard.find("identification aborted: motor speed "), std::string::npos) << guard;
  EXPECT_NE(guard.find("above identification.locked_max_speed_rad_s = 10 rad/s (is the output locked?)"),
            std::string::npos)
      << guard;
  const Record mrec = read_record(path("m.record.csv"));
  EXPECT_NE(mrec.stop_reason.find("motor speed"), std::string::npos) << mrec.stop_reason;
  EXPECT_LT(mrec.u.size(), 10u);
  EXPECT_NE(slurp(path("m.record.csv")).find("# partial: true\n"), std::string::npos);
  EXPECT_FALSE(fs::exists(path("m.yaml")));
  ASSERT_TRUE(wait_for([&] { return status().find("holding zero torque") != std::string::npos; }, 60)) << status();
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const TelemetryCsv gt = read_telemetry_csv(path("telemetry.csv"));
  ASSERT_GT(gt.rows.size(), 10u);
  EXPECT_EQ(gt.at(gt.rows.size() - 1, "u_nm"), 0.0);
  std::printf("[measured] locked run on a turning output: stopped after %zu samples: %s\n", mrec.u.size(),
              mrec.stop_reason.c_str());
  // Not enabled: a drive fault held (fault_policy.on_fault: stop).
  EXPECT_EQ(vdrive_command(path("vdrive.sock"), "fault 0x2310").rfind("ok", 0), 0u);
  ASSERT_TRUE(wait_for([&] { return status().find("FAULT 0x2310") != std::string::npos; }, 120)) << status();
  EXPECT_EQ(ctl({"identify", "--axis", "joint1", "--out", path("r.yaml")}, "refused.log"), 1);
  const std::string said = slurp(path("refused.log"));
  EXPECT_NE(said.find("is not operation enabled and running"), std::string::npos) << said;
  EXPECT_FALSE(fs::exists(path("r.record.csv")));
  const std::string st = status();  // still the guard's run: the refused start left no job
  EXPECT_NE(st.find("identification: aborted"), std::string::npos) << st;
  EXPECT_EQ(st.find("r.record.csv"), std::string::npos) << st;
}

TEST_F(IdentifyBus, identify_abort_ramps_the_torque_to_the_bias_then_to_zero_and_the_client_exits_1) {
  start("damping_20");
  ChildProcess run({kBin + "/hdtorquectl", "--socket", sock_, "identify", "--axis", "joint1", "--out", path("a.yaml")},
                   path("identify.log"));
  ASSERT_TRUE(wait_for([&] { return slurp(path("identify.log")).find("period 1 of 4") != std::string::npos; }, 600))
      << slurp(path("identify.log"));
  EXPECT_EQ(ctl({"identify", "abort", "--axis", "0"}, "abort.log"), 0) << slurp(path("abort.log"));
  const auto rc = run.wait(600);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 1);
  EXPECT_NE(slurp(path("identify.log")).find("identification aborted: abort requested"), std::string::npos)
      << slurp(path("identify.log"));
  const Record rec = read_record(path("a.record.csv"));
  EXPECT_EQ(rec.stop_reason, "abort requested");
  const std::size_t n = rec.u.size();
  ASSERT_GT(n, 2000u);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  // Find the run's last three commands in the telemetry (u_nm written with 5 decimals); the 200 ms
  // ramp (200 cycles) follows.
  constexpr double kCsv = 6e-6;
  const TelemetryCsv t = read_telemetry_csv(path("telemetry.csv"));
  ASSERT_GT(t.rows.size(), 3u);
  // The table repeats every period: the last match is the end of the run.
  std::size_t end = 0;
  for (std::size_t i = t.rows.size() - 1; i >= 2 && end == 0; --i)
    if (std::abs(t.at(i - 2, "u_nm") - rec.u[n - 3]) < kCsv && std::abs(t.at(i - 1, "u_nm") - rec.u[n - 2]) < kCsv &&
        std::abs(t.at(i, "u_nm") - rec.u[n - 1]) < kCsv)
      end = i + 1;
  ASSERT_GT(end, 0u) << "the record's last commands are not in the telemetry";
  ASSERT_GT(t.rows.size(), end + 300);
  double dev = std::abs(rec.u[n - 1] - 2.0);
  for (std::size_t k = end; k < end + 100; ++k) {
    const double d = std::abs(t.at(k, "u_nm") - 2.0);
    EXPECT_LE(d, dev + 2 * kCsv) << "leg 1 (to the bias) grew at row " << k;
    dev = d;
  }
  EXPECT_NEAR(t.at(end + 99, "u_nm"), 2.0, kCsv);
  double mag = 2.0;
  for (std::size_t k = end + 100; k < end + 200; ++k) {
    const double u = t.at(k, "u_nm");
    EXPECT_GE(u, 0.0) << k;
    EXPECT_LE(u, mag + 2 * kCsv) << "leg 2 (to zero) grew at row " << k;
    mag = u;
  }
  EXPECT_EQ(t.at(end + 199, "u_nm"), 0.0);
  for (std::size_t k = end + 199; k < t.rows.size(); ++k) ASSERT_EQ(t.at(k, "u_nm"), 0.0) << "hold broken at row " << k;
  std::printf("[measured] abort after %zu samples: from %.3f Nm to the 2 Nm bias in 100 cycles, to 0 in 100 more, "
              "then %zu rows at zero torque\n",
              n, rec.u[n - 1], t.rows.size() - end - 199);
  EXPECT_NE(status().find("holding zero torque"), std::string::npos);

  // A second run to the same record path: the previous record stays as it was while it runs; SIGTERM
  // mid-run ramps the torque down and the service writes the partial record before it exits.
  EXPECT_EQ(ctl({"fault", "reset", "--axis", "0"}, "reset.log"), 0) << slurp(path("reset.log"));
  ASSERT_TRUE(wait_for([&] { return status().find("holding zero torque") == std::string::npos; }, 60)) << status();
  const std::string previous = slurp(path("a.record.csv"));
  ChildProcess second({kBin + "/hdtorquectl", "--socket", sock_, "identify", "--axis", "0", "--out", path("a.yaml")},
                      path("identify2.log"));
  ASSERT_TRUE(wait_for([&] { return slurp(path("identify2.log")).find("period 1 of 4") != std::string::npos; }, 600))
      << slurp(path("identify2.log"));
  EXPECT_EQ(slurp(path("a.record.csv")), previous) << "the previous record changed while the new run was going";
  EXPECT_EQ(daemon_->stop(SIGTERM, 120), 0) << slurp(path("hdtorqued.log"));
  daemon_.reset();
  (void)second.wait(120);
  const Record part = read_record(path("a.record.csv"));
  EXPECT_EQ(part.stop_reason, "service stopped (SIGTERM or SIGINT) during the run");
  EXPECT_NE(slurp(path("a.record.csv")).find("# partial: true\n"), std::string::npos);
  EXPECT_GT(part.u.size(), 2000u);
  EXPECT_LT(part.u.size(), 10000u);
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_NE(e.path().filename().string().rfind(".a.record.csv.", 0), 0u) << "temporary file left: " << e.path();
  const TelemetryCsv t2 = read_telemetry_csv(path("telemetry.csv"));
  ASSERT_GT(t2.rows.size(), 1u);
  EXPECT_EQ(t2.at(t2.rows.size() - 1, "u_nm"), 0.0) << "torque not zero at the end of the shutdown";
  std::printf("[measured] SIGTERM mid-run: partial record of %zu samples written at shutdown\n", part.u.size());
}
