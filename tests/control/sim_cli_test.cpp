// hdtorque-sim as a program: exit codes, file:line:key errors, the CSV header.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include <sys/wait.h>
#include <unistd.h>

namespace {

struct Result {
  int code;
  std::string err;
};

// Unique per process and call: ctest runs these tests as parallel processes sharing TempDir().
std::string unique_path(const std::string& stem) {
  static int n = 0;
  return testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + std::to_string(++n) + "_" + stem;
}

Result run(const std::string& args) {
  const std::string err_file = unique_path("sim_err.txt");
  const std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorque-sim " + args + " 2>" + err_file + " >/dev/null";
  const int st = std::system(cmd.c_str());
  std::ifstream in(err_file);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

std::string write(const std::string& name, const std::string& text) {
  const std::string p = unique_path(name);
  std::ofstream(p) << text;
  return p;
}

const std::string kScenarios = std::string(HDT_SOURCE_DIR) + "/config/scenarios/";

}  // namespace

TEST(SimCli, writes_the_contract_csv_header_and_exits_0) {
  const std::string out = unique_path("sim.csv");
  const Result r = run("--scenario " + kScenarios + "quasi_constant.yaml --controller dob_afc --duration 0.2 --quiet --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(out);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm,", 0), 0u) << header;
  int rows = 0;
  for (std::string l; std::getline(in, l);) ++rows;
  EXPECT_EQ(rows, 200);
}

TEST(SimCli, unknown_key_in_scenario_is_exit_2_with_file_line_key) {
  const std::string p = write("bad_key.yaml", "period_s: 0.001\ncontroller:\n  dob:\n    cutoff_hertz: 180\n");
  const Result r = run("--scenario " + p + " --controller dob_afc");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(p + ":4: controller.dob.cutoff_hertz"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("cutoff_hz"), std::string::npos) << r.err;
}

TEST(SimCli, qdo_cutoff_above_nyquist_and_unstable_model_are_exit_2) {
  std::string p = write("nyq.yaml", "period_s: 0.001\ncontroller:\n  dob:\n    cutoff_hz: 700\n");
  Result r = run("--scenario " + p + " --controller dob_afc");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(":4: controller.dob.cutoff_hz"), std::string::npos) << r.err;
  p = write("unstable.yaml", "controller:\n  plant_model:\n    num: [1]\n    den: [1, -1]\n");
  r = run("--scenario " + p + " --controller imc");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(":4: controller.plant_model.den"), std::string::npos) << r.err;
  p = write("wrongtype.yaml", "period_s: fast\n");
  r = run("--scenario " + p + " --controller imc");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(":1: period_s"), std::string::npos) << r.err;
}

TEST(SimCli, bad_options_are_exit_2) {
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --controller pid").code, 2);
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --afc-gain lots").code, 2);
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --period 0.005").code, 2);  // resonance above Nyquist
  EXPECT_EQ(run("--scenario /nonexistent.yaml").code, 2);
  EXPECT_EQ(run("--frobnicate").code, 2);
}

namespace {

// The CSV's columns by name, one vector per column.
std::vector<std::vector<double>> read_columns(const std::string& path, const std::vector<std::string>& names) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<int> idx;
  for (const auto& n : names) {
    std::stringstream hs(line);
    int i = 0;
    int found = -1;
    for (std::string h; std::getline(hs, h, ','); ++i)
      if (h == n) found = i;
    idx.push_back(found);
  }
  std::vector<std::vector<double>> cols(names.size());
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::vector<double> row;
    for (std::string f; std::getline(ls, f, ',');) row.push_back(std::strtod(f.c_str(), nullptr));
    for (std::size_t c = 0; c < names.size(); ++c)
      cols[c].push_back(idx[c] >= 0 && static_cast<std::size_t>(idx[c]) < row.size() ? row[static_cast<std::size_t>(idx[c])] : std::nan(""));
  }
  return cols;
}

}  // namespace

// --initial-speed, --gravity and --switch-on-rev: the operating point from the command line, and
// the AFC switched on at a motor revolution; the IMC-only comparison run never switches on.
TEST(SimCli, operating_point_and_switch_on_revolution_from_the_command_line) {
  const std::string out = unique_path("op.csv"), js = unique_path("op.json");
  const Result r = run("--scenario " + kScenarios + "quasi_constant.yaml --controller dob_afc --duration 0.5 --quiet "
                       "--initial-speed 8 --gravity 20 --switch-on-rev 2 --out " + out + " --summary-json " + js);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto c = read_columns(out, {"theta_m_rad", "omega_m_rad_s", "r_nm", "afc_h2_nm"});
  ASSERT_GT(c[0].size(), 400u);
  EXPECT_NEAR(c[1][100] / (2 * M_PI), 8.0, 0.3);  // the speed estimate has settled by then
  double max_r = 0.0;
  for (double v : c[2]) max_r = std::max(max_r, std::abs(v));
  EXPECT_LE(max_r, 20.0 + 1e-9);  // the gravity reference's amplitude follows --gravity
  EXPECT_GT(max_r, 1.0);
  bool on_before = false, on_after = false;
  for (std::size_t k = 0; k < c[0].size(); ++k) {
    const double rev = (c[0][k] - c[0][0]) / (2 * M_PI);
    if (rev < 1.99 && c[3][k] != 0.0) on_before = true;
    if (rev > 2.5 && c[3][k] != 0.0) on_after = true;
  }
  EXPECT_FALSE(on_before) << "the AFC acted before revolution 2";
  EXPECT_TRUE(on_after) << "the AFC never switched on";
  // The comparison run is IMC alone throughout: its ripple equals that of a run without AFC.
  const std::string js_imc = unique_path("op_imc.json");
  ASSERT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --controller dob_afc --afc-gain 0 --duration 0.5 --quiet "
                "--initial-speed 8 --gravity 20 --summary-json " + js_imc).code, 0);
  auto before_nm = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string t = ss.str();
    const std::size_t k = t.find("\"ripple_before_nm\": ");
    return k == std::string::npos ? std::nan("") : std::strtod(t.c_str() + k + 20, nullptr);
  };
  EXPECT_DOUBLE_EQ(before_nm(js), before_nm(js_imc));
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --controller imc --switch-on-rev 2").code, 2);
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --switch-on-rev 0").code, 2);
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --gravity -3").code, 2);
  EXPECT_EQ(run("--scenario " + kScenarios + "quasi_constant.yaml --initial-speed fast").code, 2);
}
