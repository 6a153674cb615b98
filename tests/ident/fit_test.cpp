// fit_plant on sampled frequency responses computed outside this code base (SciPy's exact ZOH
// discretisation times z^-1, tests/data/make_ident_data.py): the fit must recover the first
// resonance, its damping and the DC gain of six different plants, with and without noise.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "daemon/ident/fit.h"

using namespace hdtorque::ident;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Truth {
  double wn1, z1, wn2, z2, dc;
};

std::vector<std::string> cells(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string c; std::getline(ss, c, ',');) out.push_back(c);
  return out;
}

std::map<std::string, Truth> read_truth() {
  std::ifstream in(std::string(HDT_TEST_DATA_DIR) + "/ident-truth.csv");
  EXPECT_TRUE(in.good());
  std::map<std::string, Truth> t;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    const auto c = cells(line);
    t[c[0]] = {std::stod(c[1]), std::stod(c[2]), std::stod(c[3]), std::stod(c[4]), std::stod(c[5])};
  }
  return t;
}

// FRF of one plant from ident-frf.csv (all lines usable, noise from the file).
Frf read_frf(const std::string& plant, int noisy) {
  std::ifstream in(std::string(HDT_TEST_DATA_DIR) + "/ident-frf.csv");
  EXPECT_TRUE(in.good());
  Frf f;
  f.period_s = 1e-3;
  f.loop_delay_cycles = 1;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#' || line.rfind("plant,", 0) == 0) continue;
    const auto c = cells(line);
    if (c[0] != plant || std::stoi(c[1]) != noisy) continue;
    FrfLine l;
    l.bin = std::stoi(c[2]);
    l.f_hz = std::stod(c[3]);
    l.h = {std::stod(c[4]), std::stod(c[5])};
    l.h_std = std::stod(c[6]);
    l.usable = true;
    l.coherence = 1.0;
    f.lines.push_back(l);
  }
  return f;
}

const char* kPlants[] = {"nominal", "resonance_x0.7", "resonance_x1.3", "damping_x0.5", "damping_x2", "dc_gain_x0.8"};

void check_plant(const std::string& plant, int noisy, double wn_tol, double z_tol, double dc_tol) {
  const auto truth = read_truth().at(plant);
  const Frf frf = read_frf(plant, noisy);
  ASSERT_EQ(frf.lines.size(), 497u);
  const FitResult r = fit_plant(frf);
  ASSERT_GE(r.modes.size(), 1u) << plant;
  const double e_wn = r.modes[0].wn_rad_s / truth.wn1 - 1.0;
  const double e_z = r.modes[0].zeta / truth.z1 - 1.0;
  const double e_dc = r.dc_gain / truth.dc - 1.0;
  std::printf("[measured] fit %-15s %s: wn1 %.3f rad/s (%+.4f %%), zeta1 %.5f (%+.3f %%), dc %.5f (%+.4f %%), "
              "rms err %.2e, %d it\n",
              plant.c_str(), noisy ? "noisy" : "exact", r.modes[0].wn_rad_s, 100 * e_wn, r.modes[0].zeta, 100 * e_z,
              r.dc_gain, 100 * e_dc, r.rms_error, r.iterations);
  EXPECT_LT(std::fabs(e_wn), wn_tol) << plant;
  EXPECT_LT(std::fabs(e_z), z_tol) << plant;
  EXPECT_LT(std::fabs(e_dc), dc_tol) << plant;
  // The fitted model reproduces the data it was fitted to.
  EXPECT_LT(r.rms_error, noisy ? 0.05 : 1e-3) << plant;
}

}  // namespace

TEST(IdentFit, exact_zoh_responses_of_six_plants_give_wn_zeta_and_dc_gain) {
  // Noise-free data: the model class contains the truth, so the fit must be far inside the
  // required 3 % / 25 % / 3 %.
  for (const char* p : kPlants) check_plant(p, 0, 1e-4, 1e-3, 1e-4);
}

TEST(IdentFit, noisy_responses_of_six_plants_give_wn_within_3pc_zeta_25pc_dc_3pc) {
  for (const char* p : kPlants) check_plant(p, 1, 0.03, 0.25, 0.03);
}

TEST(IdentFit, noisy_fit_is_much_better_than_the_required_bounds) {
  for (const char* p : kPlants) check_plant(p, 1, 0.005, 0.05, 0.005);
}

TEST(IdentFit, second_mode_is_recovered_on_exact_data) {
  const auto truth = read_truth().at("nominal");
  const FitResult r = fit_plant(read_frf("nominal", 0));
  ASSERT_EQ(r.modes.size(), 2u);
  EXPECT_NEAR(r.modes[1].wn_rad_s / truth.wn2, 1.0, 1e-4);
  EXPECT_NEAR(r.modes[1].zeta / truth.z2, 1.0, 1e-3);
}

TEST(IdentFit, sampled_response_matches_scipy_zoh_with_one_cycle_delay) {
  // The nominal model's sampled response against SciPy's, line by line.
  const Frf f = read_frf("nominal", 0);
  const hdtorque::control::ContinuousTf p{{4.83e10}, {1.0, 998.95, 1.22e6, 7.28e7, 4.84e10}};
  double worst = 0.0;
  for (const auto& l : f.lines) {
    const auto h = sampled_response(p, 2 * kPi * l.f_hz, 1e-3, 1);
    worst = std::max(worst, std::abs(h - l.h) / std::abs(l.h));
  }
  EXPECT_LT(worst, 1e-9);
  // Without the delay it is a different response (the delay is really applied).
  const auto h0 = sampled_response(p, 2 * kPi * f.lines[100].f_hz, 1e-3, 0);
  EXPECT_GT(std::abs(h0 - f.lines[100].h) / std::abs(f.lines[100].h), 0.1);
}

TEST(IdentFit, unusable_lines_are_not_used) {
  // Corrupt a third of the lines but mark them unusable: the result is unchanged.
  Frf f = read_frf("nominal", 0);
  for (std::size_t i = 0; i < f.lines.size(); i += 3) {
    f.lines[i].h *= 3.0;
    f.lines[i].usable = false;
  }
  const auto truth = read_truth().at("nominal");
  const FitResult r = fit_plant(f);
  ASSERT_GE(r.modes.size(), 1u);
  EXPECT_NEAR(r.modes[0].wn_rad_s / truth.wn1, 1.0, 1e-4);
  EXPECT_EQ(r.line_error.size(), static_cast<std::size_t>(f.usable_count()));
}

TEST(IdentFit, refuses_too_few_usable_lines_naming_the_counts) {
  Frf f = read_frf("nominal", 0);
  for (std::size_t i = 5; i < f.lines.size(); ++i) f.lines[i].usable = false;
  try {
    fit_plant(f);
    FAIL() << "no refusal";
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find("5 of 497 lines usable, need 8"), std::string::npos) << e.what();
  }
}

TEST(IdentFit, refuses_bad_orders) {
  const Frf f = read_frf("nominal", 0);
  FitOptions o;
  o.den_order = 0;
  EXPECT_THROW(fit_plant(f, o), IdentError);
  o.den_order = 4;
  o.num_order = 5;
  EXPECT_THROW(fit_plant(f, o), IdentError);
}

TEST(IdentFit, higher_numerator_order_still_finds_the_modes) {
  FitOptions o;
  o.num_order = 2;
  const auto truth = read_truth().at("nominal");
  const FitResult r = fit_plant(read_frf("nominal", 1), o);
  ASSERT_GE(r.modes.size(), 1u);
  EXPECT_NEAR(r.modes[0].wn_rad_s / truth.wn1, 1.0, 0.03);
  EXPECT_NEAR(r.modes[0].zeta / truth.z1, 1.0, 0.25);
  EXPECT_NEAR(r.dc_gain / truth.dc, 1.0, 0.03);
}
