// Commissioning end to end on a real SocketCAN bus (vcan1), real processes only: a drive whose first
// resonance is 30 % below the nominal model (hd-vdrive, lockstep) is identified with the output locked
// (`hdtorquectl identify`, config/scenarios/ident_resonance_07.yaml), a controller is designed from the
// identified model (`hdtorquectl design`), the daemon configuration with that controller section is
// accepted by `hdtorqued --check-config`, and the redesigned controller runs the same plant in free
// motion (config/scenarios/plant_mismatch_minus30.yaml) with the IMC alone and with DOB-AFC; the
// harmonic ripple of e = y - r (daemon/design/ripple_metrics.h) is compared on the last quarter.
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

const std::string kIface = "vcan1";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;

// The nominal plant's first mode (a root pair of s^4 + 998.95 s^3 + 1.22e6 s^2 + 7.28e7 s + 4.84e10).
constexpr double kWn1 = 205.06362379018793;
constexpr std::size_t kRunCycles = 3000;  // plant time of each free-motion run: 3 s

double number_after(const std::string& text, const std::string& key, std::size_t from = 0) {
  const std::size_t p = text.find(key, from);
  if (p == std::string::npos) return std::nan("");
  return std::strtod(text.c_str() + p + key.size(), nullptr);
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string l; std::getline(ss, l);) out.push_back(l);
  return out;
}

// The top-level `controller:` block of a YAML text (the line and the indented lines after it,
// comment lines left out); empty when there is none.
std::vector<std::string> controller_block(const std::string& text) {
  std::vector<std::string> out;
  bool in = false;
  for (const std::string& l : lines_of(text)) {
    if (!in) {
      in = l.rfind("controller:", 0) == 0;
      if (in) out.push_back(l);
      continue;
    }
    if (l.empty() || l[0] == '#') {
      if (l.empty()) continue;
      break;
    }
    if (l[0] != ' ') break;
    if (l.find_first_not_of(' ') != std::string::npos && l[l.find_first_not_of(' ')] == '#') continue;
    out.push_back(l);
  }
  return out;
}

// The demo configuration's axis `controller:` section (up to `reference:`) replaced by `block`
// (top-level lines, re-indented under the axis); the estimator line of the shipped section kept.
std::string with_controller(const std::string& cfg, const std::vector<std::string>& block) {
  const std::size_t a = cfg.find("\n    controller:\n");
  const std::size_t b = cfg.find("\n    reference:\n");
  const std::size_t e = cfg.find("\n      estimator:", a);
  if (a == std::string::npos || b == std::string::npos || e == std::string::npos || e > b) return "";
  const std::string estimator = cfg.substr(e + 1, cfg.find('\n', e + 1) - e - 1);
  std::string s = cfg.substr(0, a + 1);
  for (const std::string& l : block) s += "    " + l + "\n";
  s += estimator + "\n";
  return s + cfg.substr(b + 1);
}

struct RunTrace {
  std::vector<double> t, theta, e;
  std::vector<double> afc_mode;
  double guard_trips = std::nan("");
};

class Commissioning : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface)) GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    dir_ = fs::temp_directory_path() / ("hdtc-" + std::to_string(getpid()));
    fs::create_directories(dir_);
    sock_ = (dir_ / "ctl.sock").string();
  }
  void TearDown() override {
    stop();
    if (::testing::Test::HasFailure()) {
      for (const char* name : {"hdtorqued", "identify", "design", "check", "vdrive"}) {
        const std::string l = slurp(path(std::string(name) + ".log"));
        std::fprintf(stderr, "---- %s log (%zu bytes) ----\n%s\n", name, l.size(),
                     l.substr(l.size() > 6000 ? l.size() - 6000 : 0).c_str());
      }
    } else {
      // HDT_TEST_KEEP_DIR: keep the run's files (identification result, record, Bode plot, telemetry).
      if (const char* keep = std::getenv("HDT_TEST_KEEP_DIR"); keep && *keep) {
        std::error_code ec;
        fs::create_directories(fs::path(keep) / "Commissioning", ec);
        fs::copy(dir_, fs::path(keep) / "Commissioning",
                 fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
      }
      fs::remove_all(dir_);
    }
  }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }
  void stop() {
    if (daemon_) daemon_->stop(SIGTERM, 120);
    daemon_.reset();
    drive_.reset();
  }
  // The shipped demo configuration on this test's bus and socket.
  std::string shipped_config() const {
    std::string d = slurp(kSrc + "/config/hdtorqued-demo.yaml");
    replace_all(d, "interface: vcan0", "interface: " + kIface);
    replace_all(d, "/tmp/hdtorqued-demo.sock", sock_);
    return d;
  }
  // hd-vdrive with the scenario, then hdtorqued with the configuration text; waits for control.
  void start(const std::string& scenario, const std::string& config, const std::string& telemetry) {
    std::string v = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    replace_all(v, "iface: vcan0", "iface: " + kIface);
    replace_all(v, "plant_start: first_sync", "plant_start: enable");
    ASSERT_TRUE(write_file(path("vdrive.yaml"), v));
    drive_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--scenario",
                                 kSrc + "/config/scenarios/" + scenario, "--control-socket", path("vdrive.sock")},
        path("vdrive.log"));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    ASSERT_TRUE(write_file(path("hdtorqued.yaml"), config));
    daemon_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--config", path("hdtorqued.yaml"), "--telemetry",
                                 path(telemetry)},
        path("hdtorqued.log"));
    ASSERT_TRUE(wait_for([&] { return read_telemetry_csv(path(telemetry)).controlling_rows(0) > 100 || !daemon_->alive(); },
                         300))
        << "the axis never came under control";
    ASSERT_TRUE(daemon_->alive()) << slurp(path("hdtorqued.log"));
  }
  int ctl(const std::vector<std::string>& args, const std::string& out_name, int timeout_s = 60) {
    std::vector<std::string> argv{kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "20000"};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_to_exit(argv, path(out_name), timeout_s);
  }
  // A free-motion run of kRunCycles controlled cycles on the -30 % plant with this configuration:
  // the trace from the first controlled row on and the guard trips counted by the daemon. strict:
  // control kept throughout (else only recorded).
  RunTrace free_run(const std::string& config, const std::string& name, bool strict = true) {
    RunTrace r;
    const std::string tel = name + ".csv";
    start("plant_mismatch_minus30.yaml", config, tel);
    if (::testing::Test::HasFatalFailure()) return r;
    const bool long_enough = wait_for([&] {
      return read_telemetry_csv(path(tel)).controlling_rows(0) > kRunCycles + 50 || !daemon_->alive();
    }, 1200);
    if (strict) {
      EXPECT_TRUE(long_enough) << name << ": run too short";
      EXPECT_TRUE(daemon_->alive()) << name;
    }
    ctl({"stats"}, name + ".stats.txt");
    r.guard_trips = number_after(slurp(path(name + ".stats.txt")), "axis0.afc_guard_trips ");
    stop();
    const TelemetryCsv c = read_telemetry_csv(path(tel));
    std::size_t b = 0;
    while (b < c.rows.size() && (c.at(b, "controlling") < 0.5 || c.at(b, "axis") > 0.5)) ++b;
    for (std::size_t i = b; i < c.rows.size() && r.t.size() < kRunCycles; ++i) {
      if (c.at(i, "axis") > 0.5) continue;
      if (strict) {
        EXPECT_GT(c.at(i, "controlling"), 0.5) << name << ": control lost at telemetry row " << i;
      }
      r.t.push_back(c.at(i, "t_s"));
      r.theta.push_back(c.at(i, "theta_m_rad"));
      r.e.push_back(c.at(i, "y_nm") - c.at(i, "r_nm"));
      r.afc_mode.push_back(c.at(i, "afc_mode"));
    }
    if (strict) {
      EXPECT_EQ(r.t.size(), kRunCycles) << name;
    }
    return r;
  }

  fs::path dir_;
  std::string sock_;
  std::unique_ptr<ChildProcess> drive_, daemon_;
};

hdtorque::control::RippleComparison compare(const RunTrace& base, const RunTrace& afc, int h) {
  return hdtorque::control::compare_ripple(hdtorque::control::ripple_windows(base.t, base.theta, base.e, h),
                                           hdtorque::control::ripple_windows(afc.t, afc.theta, afc.e, h), h);
}

double revolutions(const RunTrace& r) {
  return r.theta.empty() ? 0.0 : std::abs(r.theta.back() - r.theta.front()) / (2.0 * 3.14159265358979323846);
}

}  // namespace

TEST_F(Commissioning, identify_redesign_and_cancel_h2_on_a_drive_whose_first_resonance_is_30_percent_low) {
  // 1. Identification with the output locked; the daemon runs the shipped (nominal) design.
  const std::string shipped = shipped_config();
  start("ident_resonance_07.yaml", shipped, "ident_telemetry.csv");
  ASSERT_FALSE(HasFatalFailure());
  const std::string ident = path("ident.yaml");
  ASSERT_EQ(ctl({"identify", "--axis", "0", "--out", ident}, "identify.log", 1800), 0) << slurp(path("identify.log"));
  stop();
  // hdtorquectl identify draws the Bode plot beside the result (tools/plot_bode.py, python3 + matplotlib).
  if (std::system("/usr/bin/python3 -c 'import matplotlib, numpy' 2>/dev/null") == 0) {
    EXPECT_TRUE(fs::exists(path("ident.png"))) << slurp(path("identify.log"));
  }
  const std::string model = slurp(ident);
  const std::size_t modes = model.find("modes:");
  ASSERT_NE(modes, std::string::npos) << model;
  const double wn = number_after(model, "wn_rad_s: ", modes);
  std::printf("[measured] commissioning: identified wn1 %.2f rad/s (true %.2f, %+.2f %%)\n", wn, 0.7 * kWn1,
              100.0 * (wn / (0.7 * kWn1) - 1.0));
  EXPECT_NEAR(wn / (0.7 * kWn1), 1.0, 0.03);

  // 2. The proposal of `hdtorquectl design` for the identified model, in the shipped configuration.
  ASSERT_TRUE(write_file(path("shipped.yaml"), shipped));
  ASSERT_EQ(run_to_exit({kBin + "/hdtorquectl", "design", "--model", ident, "--config", path("shipped.yaml")},
                        path("design.log"), 120),
            0)
      << slurp(path("design.log"));
  const std::vector<std::string> proposed = controller_block(slurp(path("design.log")));
  ASSERT_GT(proposed.size(), 3u) << slurp(path("design.log"));
  // The identification's own proposal, when it writes one, is the same section.
  const std::vector<std::string> in_model = controller_block(model);
  if (!in_model.empty()) {
    EXPECT_EQ(in_model, proposed) << "the controller section in ident.yaml differs from `hdtorquectl design`'s";
    std::printf("[measured] commissioning: the controller section in ident.yaml (%zu lines) %s the proposal of "
                "`hdtorquectl design`\n",
                in_model.size(), in_model == proposed ? "is" : "differs from");
  } else {
    std::printf("[measured] commissioning: ident.yaml holds no controller section; the proposal of "
                "`hdtorquectl design` is used\n");
  }
  std::string imc_line;
  for (const std::string& l : proposed)
    if (l.find("imc:") != std::string::npos) imc_line = l;
  std::printf("[measured] commissioning: proposed %s\n", imc_line.c_str());
  const std::string redesigned = with_controller(shipped, proposed);
  ASSERT_FALSE(redesigned.empty()) << "no controller section in config/hdtorqued-demo.yaml";
  std::string redesigned_off = redesigned;
  replace_all(redesigned_off, "\n        mode: dob\n", "\n        mode: off\n");
  ASSERT_NE(redesigned_off, redesigned) << "the proposal does not switch DOB-AFC on:\n" << redesigned;
  for (const auto& [name, text] : {std::pair<std::string, std::string>{"redesigned.yaml", redesigned},
                                   {"redesigned_off.yaml", redesigned_off}}) {
    ASSERT_TRUE(write_file(path(name), text));
    EXPECT_EQ(run_to_exit({kBin + "/hdtorqued", "--check-config", path(name)}, path("check.log"), 120), 0)
        << name << ":\n" << slurp(path("check.log")) << "\n" << text;
  }
  ASSERT_FALSE(HasFailure());

  // 3. Free motion on the same plant: the redesigned IMC alone, then with DOB-AFC.
  const RunTrace imc = free_run(redesigned_off, "imc");
  ASSERT_FALSE(HasFatalFailure());
  const RunTrace afc = free_run(redesigned, "afc");
  ASSERT_FALSE(HasFatalFailure());
  ASSERT_EQ(imc.t.size(), kRunCycles);
  ASSERT_EQ(afc.t.size(), kRunCycles);
  const auto h2 = compare(imc, afc, 2);
  const auto h4 = compare(imc, afc, 4);
  std::printf("[measured] commissioning, redesigned on the -30 %% plant over %.1f rev: h2 %.4f -> %.5f Nm (%.1f dB), "
              "-20 dB after %.2f rev; h4 %.4f -> %.5f Nm (%.1f dB), -20 dB after %.2f rev; guard trips %g\n",
              revolutions(afc), h2.baseline_nm, h2.with_afc_nm, h2.reduction_db, h2.convergence_rev, h4.baseline_nm,
              h4.with_afc_nm, h4.reduction_db, h4.convergence_rev, afc.guard_trips);
  EXPECT_LE(h2.reduction_db, -30.0);
  EXPECT_LE(h2.convergence_rev, 3.0);  // NaN (never) fails
  // h4 ends at the 10-bit sensor's floor (0.02-0.03 Nm, -21.8 and -23.9 dB in two runs): cancelled,
  // but with too little margin above that floor for a sharper bound in a repeated test.
  EXPECT_LE(h4.reduction_db, -12.0);
  EXPECT_EQ(afc.guard_trips, 0.0);
  EXPECT_EQ(imc.guard_trips, 0.0);
  for (std::size_t i = 0; i < afc.afc_mode.size(); ++i)
    ASSERT_EQ(afc.afc_mode[i], afc.afc_mode.front()) << "AFC mode changed (guard) at controlled cycle " << i;
  EXPECT_EQ(afc.afc_mode.front(), 2.0) << "the AFC run did not run DOB-AFC";
  EXPECT_EQ(imc.afc_mode.front(), 0.0) << "the IMC run ran with AFC";

  // For comparison: the shipped (nominal) design with DOB-AFC on this plant.
  std::string nominal = shipped;
  replace_all(nominal, "mode: off                 # switched on at run time", "mode: dob");
  const RunTrace nom = free_run(nominal, "nominal", false);
  ASSERT_FALSE(HasFatalFailure());
  if (nom.t.size() == kRunCycles) {
    const auto n2 = compare(imc, nom, 2);
    const auto n4 = compare(imc, nom, 4);
    std::printf("[measured] commissioning, shipped design + DOB-AFC on the -30 %% plant (against the redesigned IMC "
                "alone): h2 %.5f Nm (%.1f dB), -20 dB after %.2f rev; h4 %.5f Nm (%.1f dB); guard trips %g\n",
                n2.with_afc_nm, n2.reduction_db, n2.convergence_rev, n4.with_afc_nm, n4.reduction_db, nom.guard_trips);
  }
}
