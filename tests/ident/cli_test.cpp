// hdtorque-ident as a program: exit codes, messages, the files it writes, and that its
// plant_model is accepted as is by the controller loader.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <yaml-cpp/yaml.h>

#include "common/config_node.h"
#include "daemon/control/controller.h"
#include "daemon/design/control_yaml.h"
#include "daemon/design/design_torque_controller.h"
#include "daemon/ident/bode_plot.h"
#include "daemon/ident/ident_report.h"
#include "tests/support/locked_identification.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::ident;

namespace {

std::string unique_path(const std::string& stem) {
  static int n = 0;
  return testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + std::to_string(++n) + "_" + stem;
}

struct Result {
  int code;
  std::string out, err;
};

std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Result run(const std::string& args, const std::string& env = "") {
  const std::string o = unique_path("out.txt"), e = unique_path("err.txt");
  const std::string cmd = env + " " + std::string(HDT_BIN_DIR) + "/hdtorque-ident " + args + " >" + o + " 2>" + e;
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(o), slurp(e)};
}

// A record of the simulated locked actuator (CAN cycle order, open loop).
std::string make_record(double amplitude_nm, ExcitationKind kind = ExcitationKind::multisine) {
  ExcitationConfig ec;
  ec.kind = kind;
  ec.amplitude_nm = amplitude_nm;
  ec.bias_nm = 10.0;
  plant::PlantConfig pc;
  pc.locked = true;
  pc.resonance_scale = {1.3};
  const IdentRecord rec = hdtorque::test::simulate_locked_identification(pc, ec, 3, "axis0");
  const std::string p = unique_path("record.csv");
  write_record_csv(p, rec);
  return p;
}

bool have_matplotlib() { return std::system("/usr/bin/python3 -c 'import matplotlib, numpy' 2>/dev/null") == 0; }

}  // namespace

TEST(IdentCli, identifies_a_record_and_the_plant_model_loads_as_controller_plant_model) {
  const std::string rec = make_record(5.0);
  const std::string yaml = unique_path("ident.yaml");
  const Result r = run("--from-csv " + rec + " --out " + yaml + " --no-plot");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("mode 1: wn = 266."), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("lines used"), std::string::npos) << r.out;
  const std::string text = slurp(yaml);
  EXPECT_NE(text.find(kControllerMarker), std::string::npos);
  EXPECT_NE(text.find("record: \"" + rec + "\""), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(yaml.substr(0, yaml.size() - 5) + "-frf.csv"));
  EXPECT_FALSE(std::filesystem::exists(yaml.substr(0, yaml.size() - 5) + "-bode.png"));

  // The plant_model block, put under a controller section, is read by the controller loader and
  // gives exactly the fitted coefficients; the controller designs with it.
  std::string block;
  {
    std::istringstream in(text);
    bool inside = false;
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("plant_model:", 0) == 0) inside = true;
      else if (inside && line.rfind("  ", 0) != 0) break;
      if (inside) block += line + "\n";
    }
  }
  ASSERT_FALSE(block.empty());
  auto root = ConfigNode::load_string(block, "ident.yaml");
  const control::ControllerConfig cc = control::load_controller_config(root, 1e-3);
  const IdentResult direct = identify_from_record(read_record_csv(rec), FitOptions{});
  EXPECT_EQ(cc.plant_model.num, direct.fit.model.num);
  EXPECT_EQ(cc.plant_model.den, direct.fit.model.den);
  EXPECT_NO_THROW(control::TorqueController{control::design_torque_controller(cc)});
  // The fit section is valid YAML with the modes.
  auto full = ConfigNode::load_file(yaml);
  EXPECT_TRUE(full.raw()["fit"]["modes"].IsSequence());
  EXPECT_NEAR(full.raw()["fit"]["modes"][0]["wn_rad_s"].as<double>(), 1.3 * 205.06, 0.03 * 266.6);
}

TEST(IdentCli, writes_a_bode_png_when_asked) {
  if (!have_matplotlib()) GTEST_SKIP() << "no /usr/bin/python3 with matplotlib";
  const std::string rec = make_record(5.0);
  const std::string png = unique_path("bode.png");
  const Result r = run("--from-csv " + rec + " --out " + unique_path("b.yaml") + " --plot " + png);
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_TRUE(std::filesystem::exists(png)) << r.err;
  EXPECT_GT(std::filesystem::file_size(png), 10000u);
}

TEST(IdentCli, missing_plot_script_is_a_warning_not_a_failure) {
  const std::string rec = make_record(5.0);
  const Result r = run("--from-csv " + rec + " --out " + unique_path("w.yaml") + " --plot " + unique_path("w.png"),
                       "HDT_PLOT_BODE=/nonexistent/plot_bode.py");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("warning"), std::string::npos) << r.err;
}

// The Bode script is found relative to the program (PREFIX/bin/.. /share/hdtorque), never through
// the tree it was built in: a copied program without its share/ says the script is missing (not
// numpy or matplotlib), and a copied tree with share/hdtorque/plot_bode.py uses its own copy.
TEST(IdentCli, a_copied_program_looks_for_the_plot_script_next_to_itself_and_names_the_real_cause) {
  namespace fs = std::filesystem;
  const std::string raw = unique_path("tree");
  fs::create_directories(raw + "/bin");
  const fs::path tree = fs::canonical(raw);  // as the program sees itself (/proc/self/exe)
  fs::copy_file(std::string(HDT_BIN_DIR) + "/hdtorque-ident", tree / "bin" / "hdtorque-ident");
  const std::string rec = make_record(5.0);
  auto run_copy = [&](const std::string& png) {
    const std::string o = unique_path("out.txt"), e = unique_path("err.txt");
    const std::string cmd = "env -u HDT_PLOT_BODE " + (tree / "bin" / "hdtorque-ident").string() + " --from-csv " + rec +
                            " --out " + unique_path("c.yaml") + " --plot " + png + " >" + o + " 2>" + e;
    const int st = std::system(cmd.c_str());
    return Result{WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(o), slurp(e)};
  };
  const std::string png1 = unique_path("c1.png");
  const Result missing = run_copy(png1);
  EXPECT_EQ(missing.code, 0) << missing.err;
  EXPECT_NE(missing.err.find("plot script plot_bode.py not found (tried " +
                             (tree / "share" / "hdtorque" / "plot_bode.py").string()),
            std::string::npos) << missing.err;
  EXPECT_EQ(missing.err.find("matplotlib"), std::string::npos) << missing.err;
  EXPECT_FALSE(fs::exists(png1));

  fs::create_directories(tree / "share" / "hdtorque");
  fs::copy_file(std::string(HDT_SOURCE_DIR) + "/tools/plot_bode.py", tree / "share" / "hdtorque" / "plot_bode.py");
  const std::string png2 = unique_path("c2.png");
  const Result own = run_copy(png2);
  EXPECT_EQ(own.code, 0) << own.err;
  if (have_matplotlib()) {
    EXPECT_TRUE(fs::exists(png2)) << own.err;
    EXPECT_EQ(own.err.find("warning"), std::string::npos) << own.err;
  } else {
    EXPECT_NE(own.err.find("numpy or matplotlib missing"), std::string::npos) << own.err;
  }
}

TEST(IdentCli, a_missing_python_is_named_as_the_cause) {
  const PlotOutcome p = plot_bode_non_rt("x-frf.csv", unique_path("p.png"), "/nonexistent/python3");
  EXPECT_FALSE(p.ok);
  EXPECT_NE(p.message.find("/nonexistent/python3 not found"), std::string::npos) << p.message;
}

TEST(IdentCli, too_little_excitation_is_exit_2_with_the_reason) {
  const std::string rec = make_record(0.005);
  const Result r = run("--from-csv " + rec + " --out " + unique_path("n.yaml") + " --no-plot");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("too little excitation for the noise"), std::string::npos) << r.err;
}

TEST(IdentCli, malformed_record_is_exit_2_with_file_line) {
  const std::string p = unique_path("bad.csv");
  std::ofstream(p) << "# hdtorque identification record\n# period_s: fast\n";
  const Result r = run("--from-csv " + p + " --out " + unique_path("m.yaml") + " --no-plot");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(p + ":2: period_s: 'fast' is not a finite number"), std::string::npos) << r.err;
}

TEST(IdentCli, io_failures_are_exit_1) {
  const Result missing = run("--from-csv /nonexistent/rec.csv --out " + unique_path("x.yaml") + " --no-plot");
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("/nonexistent/rec.csv"), std::string::npos) << missing.err;
  const std::string rec = make_record(5.0);
  const Result unwritable = run("--from-csv " + rec + " --out /nonexistent/dir/x.yaml --no-plot");
  EXPECT_EQ(unwritable.code, 1);
  EXPECT_NE(unwritable.err.find("/nonexistent/dir/x.yaml: cannot open for writing"), std::string::npos)
      << unwritable.err;
}

TEST(IdentCli, bad_arguments_are_exit_2) {
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("--from-csv a.csv").code, 2);
  const Result order = run("--from-csv a.csv --out b.yaml --den-order 12");
  EXPECT_EQ(order.code, 2);
  EXPECT_NE(order.err.find("--den-order: '12' is not an integer in [1, 8]"), std::string::npos) << order.err;
  EXPECT_EQ(run("--from-csv a.csv --out b.yaml --frobnicate").code, 2);
  EXPECT_EQ(run("--from-csv a.csv --out b.yaml --no-plot --plot c.png").code, 2);
}

// The proposed controller section of the result: designed for the fitted model (its plant_model is
// the fitted one, the torque limit the one asked for), read by the controller loader as an axis'
// `controller:` section, and a daemon configuration whose axis takes its keys is accepted by
// `hdtorqued --check-config`.
TEST(IdentCli, proposed_controller_section_loads_and_the_daemon_accepts_it) {
  const std::string rec = make_record(5.0);
  const std::string yaml = unique_path("design.yaml");
  const Result r = run("--from-csv " + rec + " --out " + yaml + " --no-plot --torque-limit 90 --harmonics 2,4");
  ASSERT_EQ(r.code, 0) << r.err;
  auto full = ConfigNode::load_file(yaml);
  ASSERT_TRUE(full.raw()["controller"].IsMap()) << slurp(yaml);
  const IdentResult direct = identify_from_record(read_record_csv(rec), FitOptions{});
  {
    auto root = ConfigNode::load_file(yaml);
    ConfigNode section = root.child("controller");
    const control::ControllerConfig cc = control::load_controller_config(section, 1e-3);
    ASSERT_EQ(cc.plant_model.num.size(), direct.fit.model.num.size());
    for (std::size_t i = 0; i < cc.plant_model.num.size(); ++i)
      EXPECT_NEAR(cc.plant_model.num[i], direct.fit.model.num[i], 1e-9 * std::abs(direct.fit.model.num[i]));
    ASSERT_EQ(cc.plant_model.den.size(), direct.fit.model.den.size());
    for (std::size_t i = 0; i < cc.plant_model.den.size(); ++i)
      EXPECT_NEAR(cc.plant_model.den[i], direct.fit.model.den[i], 1e-9 * std::abs(direct.fit.model.den[i]) + 1e-12);
    EXPECT_EQ(cc.torque_limit_nm, 90.0);
    ASSERT_EQ(cc.afc.harmonics.size(), 2u);
    EXPECT_EQ(cc.afc.harmonics[0].order, 2);
    EXPECT_EQ(cc.afc.harmonics[1].order, 4);
  }
  // The shipped daemon configuration with the proposal's keys in its first axis' controller section.
  YAML::Node daemon = YAML::LoadFile(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued.yaml");
  YAML::Node ctl = daemon["axes"][0]["controller"];
  for (const auto& kv : full.raw()["controller"]) ctl[kv.first.as<std::string>()] = kv.second;
  const std::string cfg = unique_path("hdtorqued.yaml");
  {
    std::ofstream f(cfg);
    f << daemon;
  }
  const std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorqued --check-config " + cfg + " > " +
                          unique_path("chk.out") + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << slurp(cfg);
  // Without a design the section is left out.
  const std::string bare = unique_path("bare.yaml");
  ASSERT_EQ(run("--from-csv " + rec + " --out " + bare + " --no-plot --no-design").code, 0);
  EXPECT_FALSE(ConfigNode::load_file(bare).raw()["controller"].IsDefined());
}

TEST(IdentCli, bad_design_options_are_refused_with_their_name) {
  const std::string rec = make_record(5.0);
  const Result a = run("--from-csv " + rec + " --out " + unique_path("x.yaml") + " --no-plot --torque-limit -3");
  EXPECT_EQ(a.code, 2);
  EXPECT_NE(a.err.find("--torque-limit"), std::string::npos) << a.err;
  const Result b = run("--from-csv " + rec + " --out " + unique_path("y.yaml") + " --no-plot --harmonics 2,,4");
  EXPECT_EQ(b.code, 2);
  EXPECT_NE(b.err.find("--harmonics"), std::string::npos) << b.err;
  const Result c = run("--from-csv " + rec + " --out " + unique_path("z.yaml") + " --no-plot --resonance-band 1.2,1");
  EXPECT_EQ(c.code, 2);
  EXPECT_NE(c.err.find("--resonance-band: '1.2,1'"), std::string::npos) << c.err;
  // A good band designs, and the proposal names the models it added.
  const std::string ok = unique_path("band.yaml");
  const Result d = run("--from-csv " + rec + " --out " + ok + " --no-plot --resonance-band 1,1.1");
  ASSERT_EQ(d.code, 0) << d.err;
  EXPECT_NE(slurp(ok).find("with the first resonance x1.1"), std::string::npos) << slurp(ok);
}

// Two odd-multisine records of the (linear) simulated actuator at 3 and 6 Nm: one amplitude set.
// The YAML holds the 3 Nm model (the median of two is the lower), every run's distortion and the
// spreads; the JSON report and the per-amplitude FRF and distortion files are written; the proposal
// says it was checked on both models.
TEST(IdentCli, an_amplitude_set_of_odd_multisine_records_reports_distortion_spread_and_a_robust_design) {
  const std::string a = make_record(3.0, ExcitationKind::odd_multisine);
  const std::string b = make_record(6.0, ExcitationKind::odd_multisine);
  const std::string yaml = unique_path("set.yaml");
  const std::string stem = yaml.substr(0, yaml.size() - 5);
  const Result r = run("--from-csv " + b + " --from-csv " + a + " --out " + yaml + " --no-plot");
  ASSERT_EQ(r.code, 0) << r.err;
  std::printf("[measured] %s", r.out.c_str());
  EXPECT_NE(r.out.find("first resonance over amplitude:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("distortion at 3 Nm peak"), std::string::npos) << r.out;
  const std::string text = slurp(yaml);
  EXPECT_NE(text.find("amplitude_set:"), std::string::npos);
  EXPECT_NE(text.find("nominal_amplitude_nm: 3\n"), std::string::npos) << text;
  EXPECT_NE(text.find("distortion:"), std::string::npos);
  EXPECT_NE(text.find("robust over 2 identified models (3 Nm, 6 Nm)"), std::string::npos) << text;
  auto full = ConfigNode::load_file(yaml);
  EXPECT_EQ(full.raw()["amplitude_set"]["runs"].size(), 2u);
  EXPECT_EQ(full.raw()["distortion"].size(), 2u);
  EXPECT_TRUE(full.raw()["controller"].IsMap());
  EXPECT_TRUE(std::filesystem::exists(stem + "-report.json"));
  EXPECT_TRUE(std::filesystem::exists(stem + "-frf-3.csv"));
  EXPECT_TRUE(std::filesystem::exists(stem + "-frf-6.csv"));
  EXPECT_TRUE(std::filesystem::exists(stem + "-distortion.csv"));
  const std::string json = slurp(stem + "-report.json");
  EXPECT_NE(json.find("\"wn1_spread\": {"), std::string::npos) << json;
  // The same amplitude twice is refused, naming it.
  const Result twice = run("--from-csv " + a + " --from-csv " + a + " --out " + unique_path("t.yaml") + " --no-plot");
  EXPECT_EQ(twice.code, 2);
  EXPECT_NE(twice.err.find("the same amplitude 3 Nm"), std::string::npos) << twice.err;
}

// `hdtorquectl design --model` on an amplitude set designs as identify did: over every model of
// the file's set and the resonance band, with the notch cap when the file warns; a bad band is
// refused by name.
TEST(IdentCli, design_from_an_amplitude_set_file_checks_every_model_the_band_and_caps_a_warned_plant) {
  const std::string a = make_record(3.0, ExcitationKind::odd_multisine);
  const std::string b = make_record(6.0, ExcitationKind::odd_multisine);
  const std::string yaml = unique_path("dset.yaml");
  ASSERT_EQ(run("--from-csv " + a + " --from-csv " + b + " --out " + yaml + " --no-plot").code, 0);
  const std::string cfg = std::string(HDT_SOURCE_DIR) + "/config/hdtorqued.yaml";
  auto design = [&](const std::string& model, const std::string& extra) {
    const std::string o = unique_path("design.out");
    const std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorquectl design --model " + model + " --config " + cfg +
                            " " + extra + " > " + o + " 2>&1";
    const int st = std::system(cmd.c_str());
    return Result{WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(o), ""};
  };
  const Result plain = design(yaml, "");
  ASSERT_EQ(plain.code, 0) << plain.out;
  EXPECT_NE(plain.out.find("robust over 2 identified models (3 Nm, 6 Nm)"), std::string::npos) << plain.out;
  EXPECT_EQ(plain.out.find("min_notch_q: 3"), std::string::npos) << plain.out;
  const Result band = design(yaml, "--resonance-band 1,1.1");
  ASSERT_EQ(band.code, 0) << band.out;
  EXPECT_NE(band.out.find("plant_model with the first resonance x1.1"), std::string::npos) << band.out;
  // The same file with a warning: the proposal caps the notch.
  const std::string warned = unique_path("warned.yaml");
  {
    std::ofstream f(warned);
    f << slurp(yaml) << "warnings:\n  - \"odd-order distortion above the limit (test)\"\n";
  }
  const Result capped = design(warned, "");
  ASSERT_EQ(capped.code, 0) << capped.out;
  EXPECT_NE(capped.out.find("min_notch_q: 3"), std::string::npos) << capped.out;
  EXPECT_NE(capped.out.find("afc.min_notch_q 3 (the model file warns"), std::string::npos) << capped.out;
  const Result bad = design(yaml, "--resonance-band 0.2,1");
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("--resonance-band: '0.2,1'"), std::string::npos) << bad.out;
}
