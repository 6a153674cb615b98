// Unit tests of the plant's gear effects (current-loop lag, sensor low-pass and drift, torque-dependent
// stiffness, hysteresis, lost motion, LuGre motor friction, transmission-error ripple) against reference
// data computed independently with SciPy: tests/data/plant_gear/*.csv, written by
// tests/data/plant_gear/gen_plant_gear.py (each file's header comment says how). Plus: every effect off
// gives exactly the linear plant, and the config keys are range-checked with a located error.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "vcan_sim/plant/plant.h"

namespace hdtorque::plant {
namespace {

constexpr double kT = 1e-3;

struct Table {
  std::vector<std::string> cols;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < cols.size(); ++i)
      if (cols[i] == name) return i;
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
};

Table read_csv(const std::string& name) {
  Table t;
  std::ifstream f(std::string(HDT_TEST_DATA_DIR) + "/plant_gear/" + name);
  EXPECT_TRUE(f.good()) << name;
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string item;
    if (t.cols.empty()) {
      while (std::getline(ss, item, ',')) t.cols.push_back(item);
      continue;
    }
    std::vector<double> r;
    while (std::getline(ss, item, ',')) r.push_back(std::stod(item));
    t.rows.push_back(r);
  }
  EXPECT_GT(t.rows.size(), 10u) << name;
  return t;
}

PlantConfig quiet(bool locked) {
  PlantConfig c;
  c.locked = locked;
  c.harmonics.clear();
  c.noise_std_nm = 0.0;
  c.adc_bits = 0;
  c.sensor_range_nm = 1e4;
  c.torque_limit_nm = 1e4;
  c.gravity_torque_nm = 0.0;
  c.initial_speed_rps = 0.0;
  return c;
}

// Runs the table's u column through the plant; returns max |plant − reference| of `col` (via `get`)
// and the reference's peak.
template <typename Get>
std::pair<double, double> replay(Plant& p, const Table& t, const std::string& col, Get get) {
  const std::size_t iu = t.col("u_nm"), iy = t.col(col);
  double err = 0.0, peak = 0.0;
  for (const auto& r : t.rows) {
    const double v = get(p);
    err = std::max(err, std::abs(v - r[iy]));
    peak = std::max(peak, std::abs(r[iy]));
    p.advance(r[iu], kT);
  }
  return {err, peak};
}

ComplianceConfig test_compliance() {
  ComplianceConfig k;
  k.enabled = true;
  k.stiffness_nm_per_rad = {3.1e4, 5.0e4, 5.7e4};
  k.torque_breaks_nm = {7.0, 25.0};
  return k;
}

TEST(PlantGear, current_loop_lag_and_dead_time_match_scipy_zoh) {
  PlantConfig c = quiet(true);
  c.gear.current_loop.bandwidth_hz = 300.0;
  c.gear.current_loop.delay_s = 2e-4;
  Plant p(c, 1);
  const Table t = read_csv("current_loop.csv");
  const auto [err, peak] = replay(p, t, "y_nm", [](Plant& q) { return q.peek().torque_nm; });
  std::printf("[measured] max error %.3g of peak %.3g\n", err, peak);
  EXPECT_LT(err, 2e-3 * peak) << "max error " << err << " Nm of " << peak;
}

TEST(PlantGear, sensor_lowpass_offset_and_gain_drift_match_scipy) {
  PlantConfig c = quiet(true);
  c.gear.sensor = {100.0, 0.5, 1.0, 0.02, 0.05};
  Plant p(c, 1);
  const Table t = read_csv("sensor.csv");
  const auto [err, peak] = replay(p, t, "y_sensor_nm", [](Plant& q) { return q.sample().sensor_torque_nm; });
  std::printf("[measured] max error %.3g of peak %.3g\n", err, peak);
  EXPECT_LT(err, 2e-3 * peak) << "max error " << err << " Nm of " << peak;
  // The true torque is not filtered.
  Plant p2(c, 1);
  const auto [err2, peak2] = replay(p2, t, "y_nm", [](Plant& q) { return q.peek().torque_nm; });
  EXPECT_LT(err2, 1e-6 * peak2);
}

TEST(PlantGear, torque_dependent_stiffness_matches_scipy_and_softens_near_zero) {
  PlantConfig c = quiet(true);
  c.gear.compliance = test_compliance();
  Plant p(c, 1);
  const Table t = read_csv("compliance.csv");
  const auto [err, peak] = replay(p, t, "y_nm", [](Plant& q) { return q.peek().torque_nm; });
  std::printf("[measured] max error %.3g of peak %.3g\n", err, peak);
  EXPECT_LT(err, 2e-3 * peak) << "max error " << err << " Nm of " << peak;
  Plant p2(c, 1);
  const auto [e2, pk2] = replay(p2, t, "phi_nm", [](Plant& q) { return q.state().phi; });
  EXPECT_LT(e2, 2e-3 * pk2);
  // The curve: slope K1/K3 below T1, and continuous at the breaks.
  EXPECT_NEAR(p.spring_nm(1.0), 3.1e4 / 5.7e4, 1e-12);
  const double phi1 = 5.7e4 * 7.0 / 3.1e4;
  EXPECT_NEAR(p.spring_nm(phi1), 7.0, 1e-9);
  EXPECT_NEAR(p.spring_nm(-phi1), -7.0, 1e-9);
}

TEST(PlantGear, dahl_hysteresis_matches_scipy) {
  PlantConfig c = quiet(true);
  c.gear.compliance = test_compliance();
  c.gear.compliance.hysteresis_nm = 1.5;
  c.gear.compliance.hysteresis_twist_rad = 1e-4;
  Plant p(c, 1);
  const Table t = read_csv("hysteresis.csv");
  const auto [err, peak] = replay(p, t, "y_nm", [](Plant& q) { return q.peek().torque_nm; });
  std::printf("[measured] max error %.3g of peak %.3g\n", err, peak);
  EXPECT_LT(err, 2e-3 * peak) << "max error " << err << " Nm of " << peak;
}

// Quasi-static torque-twist loop (locked output, 0.5 Hz triangle ±30 Nm): at zero torque the twist on
// the falling and the rising branch differ by the lost motion (dead zone b) plus twice the twist that
// carries the saturated hysteresis torque H on the first segment: Δθ = b + 2·H/K1 (closed form), the
// falling branch to the right (the loop dissipates energy).
TEST(PlantGear, lost_motion_and_hysteresis_open_the_torque_twist_loop_by_closed_form) {
  PlantConfig c = quiet(true);
  c.gear.compliance = test_compliance();
  c.gear.compliance.hysteresis_nm = 1.0;
  c.gear.compliance.hysteresis_twist_rad = 2e-5;
  c.gear.compliance.lost_motion_rad = 3e-4;
  Plant p(c, 1);
  const double kref = 5.7e4;
  double prev_y = 0.0, prev_twist = 0.0, twist_up = std::nan(""), twist_down = std::nan("");
  for (int k = 0; k < 4000; ++k) {
    const double t = k * kT;
    const double ph = std::fmod(t, 2.0) / 2.0;  // triangle, period 2 s
    const double u = 30.0 * (ph < 0.25 ? 4 * ph : ph < 0.75 ? 2.0 - 4 * ph : 4 * ph - 4.0);
    p.advance(u, kT);
    const double y = p.peek().torque_nm;
    const double twist = p.state().phi / kref;
    // Twist at y = 0, interpolated between the two samples around the crossing.
    const double at_zero = prev_twist + (0.0 - prev_y) / (y - prev_y) * (twist - prev_twist);
    if (t > 1.0 && prev_y < 0.0 && y >= 0.0) twist_up = at_zero;
    if (t > 1.0 && prev_y > 0.0 && y <= 0.0) twist_down = at_zero;
    prev_y = y;
    prev_twist = twist;
  }
  ASSERT_TRUE(std::isfinite(twist_up) && std::isfinite(twist_down));
  // Rising twist: τh = +H, so y = 0 where κ(φe) = −H, φ = −b/2 − H/K1; falling: φ = +b/2 + H/K1.
  const double expected = 3e-4 + 2.0 * 1.0 / 3.1e4;
  std::printf("[measured] loop width at zero torque %.4g rad (closed form %.4g)\n", twist_down - twist_up, expected);
  EXPECT_NEAR(twist_down - twist_up, expected, 0.02 * expected);
}

TEST(PlantGear, lugre_friction_sticks_slips_and_matches_scipy) {
  PlantConfig c = quiet(false);
  c.gear.friction = {true, 0.8, 1.2, 0.3, 0.001, 20.0, 0.5};
  Plant p(c, 1);
  const Table t = read_csv("friction.csv");
  const auto [ew, pw] = replay(p, t, "omega_load_rad_s", [](Plant& q) { return q.state().omega_load_rad_s; });
  std::printf("[measured] friction: speed error %.3g of %.3g rad/s\n", ew, pw);
  EXPECT_LT(ew, 0.02 * pw) << "speed error " << ew << " rad/s of " << pw;
  Plant p2(c, 1);
  const auto [ey, py] = replay(p2, t, "y_nm", [](Plant& q) { return q.peek().torque_nm; });
  std::printf("[measured] friction: torque error %.3g of %.3g Nm\n", ey, py);
  EXPECT_LT(ey, 0.02 * py) << "torque error " << ey << " Nm of " << py;
  // Stiction: a constant 1.0 Nm (above Fc = 0.8, below Fs = 1.2) held for 2 s from rest moves the motor
  // only by presliding (bristle deflection and LuGre's slow creep: under 1 rad, where frictionless it
  // would turn 100 rad); 1.3 Nm breaks away and slides.
  Plant p3(c, 1), p4(c, 1);
  for (int k = 0; k < 2000; ++k) {
    p3.advance(1.0, kT);
    p4.advance(1.3, kT);
  }
  std::printf("[measured] stiction: 1.0 Nm for 2 s: motor %.3g rad, %.3g rad/s; 1.3 Nm: %.3g rad\n",
              p3.peek().theta_m_rad, p3.peek().omega_m_rad_s, p4.peek().theta_m_rad);
  EXPECT_LT(std::abs(p3.peek().theta_m_rad), 1.0);  // LuGre presliding: creeps, does not slide
  EXPECT_LT(std::abs(p3.peek().omega_m_rad_s), 0.1);
  EXPECT_GT(p4.peek().theta_m_rad, 10.0);
}

TEST(PlantGear, transmission_error_ripple_grows_with_torque_and_matches_scipy) {
  PlantConfig c = quiet(false);
  c.inertia_kg_m2 = 100.0;
  c.initial_speed_rps = 5.0;
  c.gear.transmission_error.torque_ref_nm = 35.0;
  c.gear.transmission_error.exponent = 1.5;
  c.gear.transmission_error.harmonics = {{2, 0.1, 0.4, 0.3}, {4, 0.05, 0.15, -0.7}};
  Plant p(c, 1);
  const Table t = read_csv("transmission_error.csv");
  const auto [ey, py] = replay(p, t, "y_nm", [](Plant& q) { return q.peek().torque_nm; });
  EXPECT_LT(ey, 2e-3 * py) << "torque error " << ey << " Nm of " << py;
  // The law: (a + c·(|τ|/τref)^p) per harmonic.
  const double th = 0.37;
  const double tau = 50.0;
  const double l = std::pow(tau / 35.0, 1.5);
  EXPECT_NEAR(p.te_ripple_nm(th, -tau),
              (0.1 + 0.4 * l) * std::cos(2 * th + 0.3) + (0.05 + 0.15 * l) * std::cos(4 * th - 0.7), 1e-12);
}

// (That the gear-free plant is unchanged against the previous code is checked by cmp of hdtorque-sim runs;
// this test checks that values of effects not switched on are ignored.)
TEST(PlantGear, parameters_of_effects_not_switched_on_change_nothing_bit_for_bit) {
  PlantConfig a;  // defaults, ripple and noise on
  PlantConfig b = a;
  b.gear.transmission_error.torque_ref_nm = 12.0;  // parameters without an effect
  b.gear.friction.coulomb_nm = 3.0;                // (friction not enabled)
  Plant pa(a, 7), pb(b, 7);
  for (int k = 0; k < 500; ++k) {
    const double u = 10.0 * std::sin(0.01 * k);
    const auto oa = pa.sample();
    const auto ob = pb.sample();
    ASSERT_EQ(oa.sensor_torque_nm, ob.sensor_torque_nm);
    ASSERT_EQ(oa.torque_nm, ob.torque_nm);
    ASSERT_EQ(oa.theta_m_rad, ob.theta_m_rad);
    pa.advance(u, kT);
    pb.advance(u, kT);
  }
}

// A gear plant with every effect at identity (K1 = K2 = K3, no lag, no sensor dynamics, zero friction)
// reproduces the linear plant: the split of P(s) into P_r and the torsional mode is exact.
TEST(PlantGear, linear_compliance_split_reproduces_the_linear_plant) {
  PlantConfig a = quiet(false);
  a.initial_speed_rps = 3.0;
  PlantConfig b = a;
  b.gear.compliance.enabled = true;
  b.gear.compliance.stiffness_nm_per_rad = {5e4, 5e4, 5e4};
  b.gear.compliance.torque_breaks_nm = {10.0, 20.0};
  Plant pa(a, 1), pb(b, 1);
  double err = 0.0;
  for (int k = 0; k < 400; ++k) {
    const double u = 20.0 * std::sin(2 * std::numbers::pi * 7.0 * k * kT) + 5.0;
    err = std::max(err, std::abs(pa.peek().torque_nm - pb.peek().torque_nm));
    pa.advance(u, kT);
    pb.advance(u, kT);
  }
  EXPECT_LT(err, 2e-3 * 25.0);
}

std::string load_error(const std::string& yaml) {
  try {
    ConfigNode n = ConfigNode::load_string(yaml, "gear.yaml");
    ConfigNode pl = n.child("plant");
    (void)load_plant_config(pl);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PlantGear, gear_keys_are_range_checked_with_a_located_error) {
  EXPECT_EQ(load_error("plant:\n  gear:\n    current_loop: {bandwidth_hz: 500, delay_s: 1.0e-4}\n"), "");
  auto has = [](const std::string& msg, const std::string& part) {
    return msg.find(part) != std::string::npos;
  };
  std::string e = load_error("plant:\n  gear:\n    current_loop: {delay_s: 0.01}\n");
  EXPECT_TRUE(has(e, "gear.yaml:3") && has(e, "plant.gear.current_loop.delay_s")) << e;
  e = load_error("plant:\n  gear:\n    compliance:\n      stiffness_nm_per_rad: [1, 2]\n      torque_breaks_nm: [1, 2]\n");
  EXPECT_TRUE(has(e, "gear.yaml:4") && has(e, "stiffness_nm_per_rad") && has(e, "3 entries")) << e;
  e = load_error("plant:\n  gear:\n    compliance:\n      stiffness_nm_per_rad: [1, 2, 3]\n      torque_breaks_nm: [5, 2]\n");
  EXPECT_TRUE(has(e, "gear.yaml:5") && has(e, "T1 < T2")) << e;
  e = load_error("plant:\n  gear:\n    friction: {coulomb_nm: 2, static_nm: 1}\n");
  EXPECT_TRUE(has(e, "plant.gear.friction.static_nm") && has(e, "coulomb_nm")) << e;
  e = load_error("plant:\n  gear:\n    sensor: {gain_drift: 0.9}\n");
  EXPECT_TRUE(has(e, "plant.gear.sensor.gain_drift")) << e;
  e = load_error("plant:\n  gear:\n    frictoin: {}\n");
  EXPECT_TRUE(has(e, "frictoin")) << e;
  e = load_error("plant:\n  model: {num: [1, 1, 1], den: [1, 2, 3]}\n  gear:\n    compliance:\n"
                 "      stiffness_nm_per_rad: [1, 2, 3]\n      torque_breaks_nm: [1, 2]\n");
  EXPECT_TRUE(has(e, "plant.gear") && has(e, "deg num")) << e;
}

}  // namespace
}  // namespace hdtorque::plant
