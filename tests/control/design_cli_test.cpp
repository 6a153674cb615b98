// `hdtorquectl design` as a program: the proposal, the margins and the changes for a model file,
// and exit 2 with a clear message on a bad model, configuration or command line.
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
  std::string out, err;
};

std::string unique_path(const std::string& stem) {
  static int n = 0;
  return testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + std::to_string(++n) + "_" + stem;
}

std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Result run(const std::string& args) {
  const std::string o = unique_path("out.txt"), e = unique_path("err.txt");
  const std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorquectl design " + args + " >" + o + " 2>" + e;
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(o), slurp(e)};
}

std::string write(const std::string& name, const std::string& text) {
  const std::string p = unique_path(name);
  std::ofstream(p) << text;
  return p;
}

const std::string kConfig = std::string(HDT_SOURCE_DIR) + "/config/hdtorqued.yaml";

}  // namespace

TEST(DesignCli, prints_the_proposal_the_margins_and_the_changes_against_the_axis) {
  // First resonance 30 % below the shipped model (identification output, extra keys ignored).
  const std::string m = write("m.yaml",
                              "plant_model:\n  num: [23667000000]\n"
                              "  den: [1, 990.6195183926487, 1190463.532678703, 42383757.48800397, 23716000000]\n"
                              "fit: {rms_nm: 0.01}\n");
  const Result r = run("--model " + m + " --axis joint1 --config " + kConfig);
  std::printf("%s", r.out.c_str());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\ncontroller:\n  plant_model: {num: [2.3667e+10]"), std::string::npos);
  EXPECT_NE(r.out.find("# AFC loop (dob) stable"), std::string::npos);
  EXPECT_NE(r.out.find("#  h2: phase margin"), std::string::npos);
  EXPECT_NE(r.out.find("#  h4: phase margin"), std::string::npos);
  EXPECT_NE(r.out.find("# Changes against the controller section of axis joint1"), std::string::npos);
  EXPECT_NE(r.out.find("#   imc.design: standard -> input_disturbance"), std::string::npos);
  EXPECT_NE(r.out.find("#   plant_model.den: [1, 998.95,"), std::string::npos);
}

TEST(DesignCli, the_shipped_model_against_the_shipped_config_changes_only_the_imc_and_conventional_gains) {
  const std::string m = write("m.yaml", "plant_model: {num: [4.83e10], den: [1, 998.95, 1.22e6, 7.28e7, 4.84e10]}\n");
  const Result r = run("--model " + m + " --config " + kConfig);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.find("plant_model.num:"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("gain_dob:"), r.out.find("gain_dob: 100")) << r.out;  // unchanged 100
  EXPECT_EQ(r.out.find("dob.cutoff_hz:"), std::string::npos) << r.out;
}

TEST(DesignCli, bad_model_file_axis_or_arguments_exit_2_with_the_problem_named) {
  struct Case {
    std::string args, needle;
  };
  const std::string unstable = write("u.yaml", "plant_model:\n  num: [1]\n  den: [1, -2, 1]\n");
  const std::string nomodel = write("n.yaml", "fit: {rms_nm: 0.01}\n");
  const std::string badnum = write("b.yaml", "plant_model:\n  num: [one]\n  den: [1, 1]\n");
  const std::string good = write("g.yaml", "plant_model: {num: [4.83e10], den: [1, 998.95, 1.22e6, 7.28e7, 4.84e10]}\n");
  const Case cases[] = {
      {"--model " + unstable + " --config " + kConfig, "u.yaml:3: plant_model.den: "},
      {"--model " + nomodel + " --config " + kConfig, "plant_model"},
      {"--model " + badnum + " --config " + kConfig, "b.yaml:2: plant_model.num"},
      {"--model /nonexistent/model.yaml --config " + kConfig, "/nonexistent/model.yaml"},
      {"--model " + good + " --axis nosuch --config " + kConfig, "no axis named 'nosuch'"},
      {"--config " + kConfig, "--model FILE.yaml is required"},
      {"--model " + good + " --frobnicate", "unknown argument '--frobnicate'"},
  };
  for (const Case& c : cases) {
    const Result r = run(c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("hdtorquectl design: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}
