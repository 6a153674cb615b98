// hdtorque-sim as a program: exit codes, file:line:key errors, the CSV header.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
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
