// Unit tests of hdt_plant against independent references: the continuous P(jω) computed with SciPy
// (tests/data/frequency-responses.csv), an RK4 integration of the transfer function's ODE written here,
// conservation of energy for the load, and direct arithmetic for ADC, encoder and limits.
#include "vcan_sim/plant/plant.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "common/config_node.h"

namespace hdtorque::plant {
namespace {

constexpr double kPi = std::numbers::pi;

PlantConfig quiet_locked() {
  PlantConfig c;
  c.locked = true;
  c.harmonics.clear();
  c.noise_std_nm = 0.0;
  c.adc_bits = 0;
  c.sensor_range_nm = 1e4;
  c.torque_limit_nm = 1e4;
  return c;
}

// y of den(s)·y = num0·w by RK4 on the companion ODE (independent of the plant's realisation).
double rk4_step_response(double t_end, double dt) {
  const std::array<double, 5> den{1.0, 998.95, 1.22e6, 7.28e7, 4.84e10};
  const double num0 = 4.83e10;
  std::array<double, 4> z{0, 0, 0, 0};  // y, y', y'', y'''
  auto f = [&](const std::array<double, 4>& s) {
    const double y4 = num0 * 1.0 - den[4] * s[0] - den[3] * s[1] - den[2] * s[2] - den[1] * s[3];
    return std::array<double, 4>{s[1], s[2], s[3], y4};
  };
  const int n = static_cast<int>(std::lround(t_end / dt));
  for (int i = 0; i < n; ++i) {
    auto k1 = f(z);
    std::array<double, 4> t{};
    for (int j = 0; j < 4; ++j) t[static_cast<std::size_t>(j)] = z[static_cast<std::size_t>(j)] + 0.5 * dt * k1[static_cast<std::size_t>(j)];
    auto k2 = f(t);
    for (int j = 0; j < 4; ++j) t[static_cast<std::size_t>(j)] = z[static_cast<std::size_t>(j)] + 0.5 * dt * k2[static_cast<std::size_t>(j)];
    auto k3 = f(t);
    for (int j = 0; j < 4; ++j) t[static_cast<std::size_t>(j)] = z[static_cast<std::size_t>(j)] + dt * k3[static_cast<std::size_t>(j)];
    auto k4 = f(t);
    for (std::size_t j = 0; j < 4; ++j) z[j] += dt / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }
  return z[0];
}

TEST(Plant, dc_gain_equals_num0_over_den0) {
  Plant p(quiet_locked(), 1);
  EXPECT_NEAR(p.dc_gain(), 4.83e10 / 4.84e10, 1e-12);
  for (int k = 0; k < 3000; ++k) p.advance(10.0, 1e-3);  // 3 s: every mode has decayed
  EXPECT_NEAR(p.sample().torque_nm, 10.0 * 4.83e10 / 4.84e10, 1e-9);
}

TEST(Plant, step_response_matches_rk4_of_transfer_function) {
  Plant p(quiet_locked(), 1);
  double max_err = 0.0;
  for (int k = 1; k <= 200; ++k) {  // 200 ms, through the lightly damped first mode
    p.advance(1.0, 1e-3);
    const double ref = rk4_step_response(1e-3 * k, 1e-6);
    max_err = std::max(max_err, std::abs(p.sample().torque_nm - ref));
  }
  EXPECT_LT(max_err, 1e-6);
}

TEST(Plant, step_response_overshoots_like_first_mode) {
  // ζ1 = 0.068 → overshoot near exp(-π ζ/√(1-ζ²)) ≈ 81 %; proves the resonance is there at all.
  Plant p(quiet_locked(), 1);
  double peak = 0;
  for (int k = 0; k < 500; ++k) {
    p.advance(1.0, 1e-4);
    peak = std::max(peak, p.sample().torque_nm);
  }
  EXPECT_GT(peak, 1.5);
  EXPECT_LT(peak, 1.95);
}

struct FreqPoint {
  double f_hz;
  std::complex<double> p;
};

std::vector<FreqPoint> reference_p() {
  std::ifstream in(std::string(HDT_TEST_DATA_DIR) + "/frequency-responses.csv");
  std::vector<FreqPoint> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("ts_s", 0) == 0) continue;
    std::stringstream ss(line);
    std::string ts, model, f, re, im;
    std::getline(ss, ts, ',');
    std::getline(ss, model, ',');
    std::getline(ss, f, ',');
    std::getline(ss, re, ',');
    std::getline(ss, im, ',');
    if (model == "P" && ts == "0.001") out.push_back({std::stod(f), {std::stod(re), std::stod(im)}});
  }
  return out;
}

TEST(Plant, sine_steady_state_matches_continuous_frequency_response) {
  const auto ref = reference_p();
  ASSERT_GE(ref.size(), 8U);
  for (const auto& pt : ref) {
    if (pt.f_hz > 200) continue;  // ZOH at 20 µs is exact enough below this
    Plant p(quiet_locked(), 1);
    const double w = 2 * kPi * pt.f_hz;
    const double h = 2e-5;
    const double settle = 1.5;  // τ1 = 72 ms
    const double periods = std::ceil(0.5 * pt.f_hz);
    const double t_fit = periods / pt.f_hz;
    const int n_settle = static_cast<int>(settle / h);
    const int n_fit = static_cast<int>(std::lround(t_fit / h));
    double scc = 0, sss = 0, scs = 0, syc = 0, sys = 0;
    for (int k = 0; k < n_settle + n_fit; ++k) {
      const double t_mid = (k + 0.5) * h;  // midpoint hold: no half-step ZOH delay
      p.advance(std::sin(w * t_mid), h);
      if (k < n_settle) continue;
      const double t = (k + 1) * h;
      const double y = p.sample().torque_nm;
      const double c = std::cos(w * t), s = std::sin(w * t);
      scc += c * c;
      sss += s * s;
      scs += c * s;
      syc += y * c;
      sys += y * s;
    }
    // y ≈ a·sin + b·cos ; P(jω) = a + j b for input sin.
    const double det = sss * scc - scs * scs;
    const double a = (sys * scc - syc * scs) / det;
    const double b = (syc * sss - sys * scs) / det;
    const std::complex<double> g(a, b);
    EXPECT_LT(std::abs(g - pt.p) / std::abs(pt.p), 0.01) << "f = " << pt.f_hz << " Hz: got " << g
                                                          << ", expected " << pt.p;
  }
}

TEST(Plant, held_input_result_is_independent_of_substep_count) {
  std::vector<double> ys[3];
  const double substeps[3] = {1e-3, 1e-4, 7e-6};
  for (int i = 0; i < 3; ++i) {
    PlantConfig c = quiet_locked();
    c.substep_s = substeps[i];
    Plant p(c, 1);
    for (int k = 0; k < 300; ++k) {
      p.advance(std::sin(0.05 * k) * 20.0, 1e-3);
      ys[i].push_back(p.sample().torque_nm);
    }
  }
  for (std::size_t k = 0; k < ys[0].size(); ++k) {
    EXPECT_NEAR(ys[1][k], ys[0][k], 1e-9);
    EXPECT_NEAR(ys[2][k], ys[0][k], 1e-9);
  }
}

TEST(Plant, resonance_scale_moves_first_pole_pair_and_keeps_dc_gain) {
  PlantConfig c = quiet_locked();
  c.resonance_scale = {1.3};
  const auto nominal = pole_pairs(c.den);
  ASSERT_EQ(nominal.size(), 2U);
  EXPECT_NEAR(nominal[0].wn_rad_s, 204.58, 0.5);
  EXPECT_NEAR(nominal[0].zeta, 0.068, 0.002);
  EXPECT_NEAR(nominal[1].wn_rad_s, 1076.29, 5.0);  // paper's rounded den gives 1072.8
  Plant p(c, 1);
  EXPECT_NEAR(p.dc_gain(), 4.83e10 / 4.84e10, 1e-9);
  // Characteristic polynomial of the realisation = den with ωn1 × 1.3.
  const auto eig = p.state_space().a.eigenvalues();
  std::vector<double> wn;
  for (Eigen::Index i = 0; i < eig.size(); ++i)
    if (eig(i).imag() > 0) wn.push_back(std::abs(eig(i)));
  std::sort(wn.begin(), wn.end());
  ASSERT_EQ(wn.size(), 2U);
  EXPECT_NEAR(wn[0], 1.3 * nominal[0].wn_rad_s, 1e-6 * wn[0]);
  EXPECT_NEAR(wn[1], nominal[1].wn_rad_s, 1e-6 * wn[1]);
  std::string err;
  EXPECT_TRUE(p.set_parameter_non_rt("resonance_scale.0", 0.7, &err)) << err;
  const auto eig2 = p.state_space().a.eigenvalues();
  double wmin = 1e9;
  for (Eigen::Index i = 0; i < eig2.size(); ++i) wmin = std::min(wmin, std::abs(eig2(i)));
  EXPECT_NEAR(wmin, 0.7 * nominal[0].wn_rad_s, 1e-6 * wmin);
  EXPECT_FALSE(p.set_parameter_non_rt("resonance_scale.5", 1.1, &err));
  EXPECT_NE(err.find("no complex pole pair 5"), std::string::npos) << err;
}

TEST(Plant, load_accelerates_by_integral_of_output_torque_over_inertia) {
  PlantConfig c = quiet_locked();
  c.locked = false;
  c.gravity_torque_nm = 0.0;
  c.initial_speed_rps = 0.0;
  c.inertia_kg_m2 = 0.8;
  Plant p(c, 1);
  double impulse = 0.0;
  double y_prev = p.sample().torque_nm;
  const double dt = 1e-4;
  for (int k = 0; k < 10000; ++k) {
    p.advance(1.2, dt);
    const double y = p.sample().torque_nm;
    impulse += 0.5 * (y + y_prev) * dt;
    y_prev = y;
  }
  const double omega_load = p.sample().omega_m_rad_s / c.gear_ratio;
  EXPECT_NEAR(omega_load, impulse / c.inertia_kg_m2, 1e-3 * std::abs(omega_load));
  EXPECT_GT(omega_load, 1.0);  // 1.2 Nm for 1 s on 0.8 kg m² ≈ 1.5 rad/s
}

TEST(Plant, gravity_conserves_energy_of_free_load) {
  // u = 0, no ripple: J ω²/2 + G·cos θ stays constant for τ_g = G sin θ.
  PlantConfig c = quiet_locked();
  c.locked = false;
  c.initial_speed_rps = 11.4;
  Plant p(c, 1);
  auto energy = [&](const PlantOutputs& o) {
    const double th = o.theta_m_rad / c.gear_ratio, om = o.omega_m_rad_s / c.gear_ratio;
    return 0.5 * c.inertia_kg_m2 * om * om + c.gravity_torque_nm * std::cos(th);
  };
  const double e0 = energy(p.sample());
  double min_speed = 1e9, max_speed = 0;
  for (int k = 0; k < 2000; ++k) {
    p.advance(0.0, 1e-3);
    const auto o = p.sample();
    min_speed = std::min(min_speed, o.omega_m_rad_s);
    max_speed = std::max(max_speed, o.omega_m_rad_s);
    EXPECT_NEAR(energy(o), e0, 2e-3 * std::abs(e0));
  }
  EXPECT_GT(max_speed - min_speed, 10.0);  // gravity really acts
}

TEST(Plant, output_tracking_gravity_compensation_keeps_speed_constant) {
  // Open-loop command that makes y ≈ −τ_g: the speed stays constant over 5 motor revolutions; without
  // it gravity changes the speed by far more.
  auto run = [](bool compensate) {
    PlantConfig c = quiet_locked();
    c.locked = false;
    Plant p(c, 1);
    const double w0 = p.sample().omega_m_rad_s;
    double worst = 0;
    while (p.sample().theta_m_rad < 10 * kPi) {
      const auto o = p.sample();
      // P(s) ≈ dc·e^{−s·τd} at the load's frequency, τd = a3/a4 (its low-frequency group delay):
      // command the gravity torque at the angle where it will appear.
      const double tau_d = 7.28e7 / 4.84e10;
      const double th = (o.theta_m_rad + o.omega_m_rad_s * tau_d) / c.gear_ratio;
      const double u = compensate ? -c.gravity_torque_nm * std::sin(th) / p.dc_gain() : 0.0;
      p.advance(u, 1e-4);
      worst = std::max(worst, std::abs(p.sample().omega_m_rad_s - w0) / w0);
    }
    return worst;
  };
  const double with = run(true), without = run(false);
  EXPECT_LT(with, 0.01);
  EXPECT_GT(without, 0.1);
}

TEST(Plant, ripple_has_configured_harmonics_and_speed_dependent_amplitude) {
  PlantConfig c = quiet_locked();
  c.harmonics = {{2, 1.0, 0.5, 0.4}, {4, 0.3, 0.6, -1.1}};
  Plant p(c, 1);
  const double wref = 2 * kPi * 11.4;
  // Fourier coefficients over one motor revolution at speed ωref.
  for (int h = 1; h <= 6; ++h) {
    double sc = 0, ss = 0;
    const int n = 3600;
    for (int i = 0; i < n; ++i) {
      const double th = 2 * kPi * i / n;
      const double d = p.ripple_nm(th, wref);
      sc += d * std::cos(h * th) * 2.0 / n;
      ss += d * std::sin(h * th) * 2.0 / n;
    }
    const double amp = std::hypot(sc, ss);
    if (h == 2) {
      EXPECT_NEAR(amp, 1.5, 1e-9);
      EXPECT_NEAR(std::atan2(-ss, sc), 0.4, 1e-9);
    } else if (h == 4) {
      EXPECT_NEAR(amp, 0.3 * 1.6, 1e-9);
      EXPECT_NEAR(std::atan2(-ss, sc), -1.1, 1e-9);
    } else {
      EXPECT_LT(amp, 1e-9) << "h = " << h;
    }
  }
  EXPECT_NEAR(p.ripple_nm(0.0, 0.0), 1.0 * std::cos(0.4) + 0.3 * std::cos(-1.1), 1e-12);
  EXPECT_NEAR(p.ripple_nm(0.0, -2 * wref), 2.0 * std::cos(0.4) + 0.3 * 2.2 * std::cos(-1.1), 1e-12);
  p.set_ripple_scale(0.5);
  EXPECT_NEAR(p.ripple_nm(0.0, 0.0), 0.5 * (1.0 * std::cos(0.4) + 0.3 * std::cos(-1.1)), 1e-12);
}

TEST(Plant, ripple_enters_as_input_disturbance) {
  // With the load locked at θm = π/4 the ripple is a constant input: y → dc_gain·(u + d).
  PlantConfig c = quiet_locked();
  c.initial_theta_m_rad = kPi / 8;
  c.harmonics = {{2, 2.0, 0.0, 0.0}};
  Plant p(c, 1);
  for (int k = 0; k < 3000; ++k) p.advance(1.0, 1e-3);
  const auto o = p.sample();
  EXPECT_NEAR(o.ripple_nm, 2.0 * std::cos(kPi / 4), 1e-12);
  EXPECT_NEAR(o.torque_nm, p.dc_gain() * (1.0 + 2.0 * std::cos(kPi / 4)), 1e-9);
}

TEST(Plant, adc_quantises_to_lsb_of_range_over_two_to_bits) {
  PlantConfig c = quiet_locked();
  c.adc_bits = 10;
  c.sensor_range_nm = 100.0;
  const double lsb = 200.0 / 1024.0;
  for (double u : {0.0, 0.05, 0.11, 3.3, -7.77, 55.5, 99.0, 150.0, -150.0}) {
    Plant p(c, 1);
    for (int k = 0; k < 3000; ++k) p.advance(u, 1e-3);
    const auto o = p.sample();
    const double code = o.sensor_torque_nm / lsb;
    EXPECT_NEAR(code, std::round(code), 1e-9) << u;
    if (std::abs(o.torque_nm) < 99.0) {
      EXPECT_LE(std::abs(o.sensor_torque_nm - o.torque_nm), 0.5 * lsb + 1e-12) << u;
    } else {
      EXPECT_NEAR(std::abs(o.sensor_torque_nm), o.torque_nm > 0 ? 511 * lsb : 512 * lsb, 1e-9) << u;
    }
  }
}

TEST(Plant, sensor_noise_is_gaussian_with_configured_std_and_deterministic_for_seed) {
  PlantConfig c = quiet_locked();
  c.noise_std_nm = 0.5;
  Plant a(c, 42), b(c, 42), other(c, 43);
  double sum = 0, sum2 = 0;
  bool differs = false;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    const double va = a.sample().sensor_torque_nm;
    EXPECT_EQ(va, b.sample().sensor_torque_nm);
    if (va != other.sample().sensor_torque_nm) differs = true;
    sum += va;
    sum2 += va * va;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.02);
  EXPECT_NEAR(sd, 0.5, 0.02);
  EXPECT_TRUE(differs);
  a.reset();
  Plant fresh(c, 42);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(a.sample().sensor_torque_nm, fresh.sample().sensor_torque_nm);
}

TEST(Plant, whole_run_is_deterministic_for_a_seed) {
  PlantConfig c;  // defaults: moving load, ripple, noise, ADC
  auto run = [&](std::uint64_t seed) {
    Plant p(c, seed);
    std::vector<double> v;
    for (int k = 0; k < 500; ++k) {
      const auto o = p.sample();
      v.push_back(o.sensor_torque_nm);
      v.push_back(static_cast<double>(o.encoder_counts));
      p.advance(-35.4 * std::sin(o.theta_m_rad / 50.0), 1e-3);
    }
    return v;
  };
  EXPECT_EQ(run(7), run(7));
  EXPECT_NE(run(7), run(8));
}

TEST(Plant, encoder_counts_6000_per_motor_revolution_and_wraps_int32) {
  PlantConfig c = quiet_locked();
  c.initial_theta_m_rad = 2 * kPi * 3.5;
  EXPECT_EQ(Plant(c, 1).sample().encoder_counts, 21000);
  c.initial_theta_m_rad = -2 * kPi * 0.25;
  EXPECT_EQ(Plant(c, 1).sample().encoder_counts, -1500);
  c.initial_theta_m_rad = 0.0;
  c.encoder_offset_counts = 2147483647LL;  // INT32_MAX
  c.initial_theta_m_rad = 2 * kPi * (2.5 / 6000.0);
  EXPECT_EQ(Plant(c, 1).sample().encoder_counts, -2147483647);  // INT32_MAX + 2 wraps
  // Moving: counts increase by 6000 per revolution at 11.4 rps.
  PlantConfig m = quiet_locked();
  m.locked = false;
  m.gravity_torque_nm = 0.0;
  Plant p(m, 1);
  const std::int32_t c0 = p.sample().encoder_counts;
  p.advance(0.0, 0.5);
  EXPECT_NEAR(static_cast<double>(p.sample().encoder_counts - c0), 11.4 * 0.5 * 6000, 1.0);
}

TEST(Plant, torque_limit_clamps_applied_command) {
  PlantConfig c = quiet_locked();
  c.torque_limit_nm = 20.0;
  Plant p(c, 1);
  p.advance(50.0, 1e-3);
  EXPECT_EQ(p.sample().applied_u_nm, 20.0);
  p.advance(-80.0, 1e-3);
  EXPECT_EQ(p.sample().applied_u_nm, -20.0);
  p.advance(std::nan(""), 1e-3);
  EXPECT_EQ(p.sample().applied_u_nm, 0.0);
  for (int k = 0; k < 3000; ++k) p.advance(1e9, 1e-3);
  EXPECT_NEAR(p.sample().torque_nm, 20.0 * p.dc_gain(), 1e-9);
  p.set_torque_limit(5.0);
  p.advance(1e9, 1e-3);
  EXPECT_EQ(p.sample().applied_u_nm, 5.0);
}

TEST(Plant, sensor_and_encoder_faults) {
  PlantConfig c = quiet_locked();
  c.locked = false;
  c.gravity_torque_nm = 0;
  Plant p(c, 1);
  p.advance(10.0, 1e-2);
  const auto before = p.sample();
  p.set_sensor_stuck(true);
  p.set_encoder_stuck(true);
  p.advance(10.0, 1e-2);
  const auto stuck = p.sample();
  EXPECT_EQ(stuck.sensor_torque_nm, before.sensor_torque_nm);
  EXPECT_EQ(stuck.encoder_counts, before.encoder_counts);
  EXPECT_NE(stuck.torque_nm, before.torque_nm);
  p.set_sensor_stuck(false);
  p.set_encoder_stuck(false);
  p.add_sensor_spike(30.0);
  const auto spike = p.sample();
  EXPECT_NEAR(spike.sensor_torque_nm - spike.torque_nm, 30.0, 1e-9);
  const auto after = p.sample();
  EXPECT_NEAR(after.sensor_torque_nm, after.torque_nm, 1e-9);
  std::string err;
  EXPECT_FALSE(p.set_parameter_non_rt("ripple_scal", 1.0, &err));
  EXPECT_NE(err.find("unknown plant parameter"), std::string::npos);
}

PlantConfig load(const std::string& yaml) {
  auto root = ConfigNode::load_string(yaml, "scenario.yaml");
  // `plant:` with nothing under it is a null node, which optional_child() reports as absent.
  ConfigNode plant(root.raw()["plant"], "scenario.yaml", "plant");
  return load_plant_config(plant);
}

std::string error_of(const std::string& yaml) {
  try {
    load(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PlantConfig, yaml_sets_every_section) {
  const auto c = load(R"(plant:
  model:
    num: [2.0]
    den: [1, 3, 2]
  substep_s: 5.0e-5
  torque_limit_nm: 40
  load: {inertia_kg_m2: 2.5, gravity_torque_nm: 10, gear_ratio: 100, viscous_nm_s_per_rad: 0.1,
         initial_speed_rps: -5, initial_theta_m_rad: 1.0, locked: true}
  ripple:
    scale: 0.5
    speed_ref_rps: 10
    harmonics:
      - {order: 2, amplitude_nm: 2.5, speed_gain: 1.0, phase_rad: 0.1}
  sensor: {noise_std_nm: 0.1, range_nm: 50, adc_bits: 12}
  encoder: {counts_per_rev: 4096, offset_counts: 7}
)");
  EXPECT_EQ(c.den, (std::vector<double>{1, 3, 2}));
  EXPECT_EQ(c.num, (std::vector<double>{2.0}));
  EXPECT_EQ(c.substep_s, 5e-5);
  EXPECT_EQ(c.torque_limit_nm, 40);
  EXPECT_EQ(c.inertia_kg_m2, 2.5);
  EXPECT_EQ(c.gear_ratio, 100);
  EXPECT_EQ(c.initial_speed_rps, -5);
  EXPECT_TRUE(c.locked);
  ASSERT_EQ(c.harmonics.size(), 1U);
  EXPECT_EQ(c.harmonics[0].amplitude_nm, 2.5);
  EXPECT_EQ(c.ripple_scale, 0.5);
  EXPECT_EQ(c.adc_bits, 12);
  EXPECT_EQ(c.counts_per_rev, 4096);
  EXPECT_EQ(c.encoder_offset_counts, 7);
  Plant p(c, 1);
  EXPECT_NEAR(p.dc_gain(), 1.0, 1e-12);
}

TEST(PlantConfig, empty_section_gives_nominal_defaults) {
  const auto c = load("plant:\n");
  EXPECT_EQ(c.den.size(), 5U);
  EXPECT_EQ(c.counts_per_rev, 6000);
  EXPECT_EQ(c.adc_bits, 10);
  EXPECT_EQ(c.harmonics.size(), 2U);
}

TEST(PlantConfig, bad_config_errors_name_file_line_and_key) {
  EXPECT_EQ(error_of("plant:\n  load:\n    inertia_kg_m: 1.0\n"),
            "scenario.yaml:3: plant.load.inertia_kg_m: unknown key; did you mean 'inertia_kg_m2'?");
  EXPECT_NE(error_of("plant:\n  sensor:\n    adc_bits: 40\n").find("scenario.yaml:3: plant.sensor.adc_bits:"),
            std::string::npos);
  EXPECT_NE(error_of("plant:\n  model:\n    den: [1, -1, 2]\n").find("plant.model.den: den(s) has a pole"),
            std::string::npos);
  EXPECT_NE(error_of("plant:\n  model:\n    num: [1, 2, 3]\n    den: [1, 2]\n").find("plant.model.num:"),
            std::string::npos);
  EXPECT_NE(error_of("plant:\n  model:\n    resonance_scale: [1.3, 1, 1]\n")
                .find("plant.model.resonance_scale: has 3 entries but den(s) has 2"),
            std::string::npos);
  EXPECT_NE(error_of("plant:\n  ripple:\n    harmonics:\n      - {order: 2, amplitude: 1}\n")
                .find("scenario.yaml:4: plant.ripple.harmonics[0]"),
            std::string::npos);
  EXPECT_NE(error_of("plant:\n  substep_s: fast\n").find("plant.substep_s: expected a number"),
            std::string::npos);
  EXPECT_NE(error_of("plant: 3\n").find("plant: expected a map"), std::string::npos);
  PlantConfig bad;
  bad.inertia_kg_m2 = 0.0;
  EXPECT_THROW(Plant(bad, 1), std::invalid_argument);
}

}  // namespace
}  // namespace hdtorque::plant

namespace hdtorque::plant {
namespace {

// Eq. 14 reference r = −35.4·sin(θm/N) ∓ 1.2 Nm tracked (open loop, as in the gravity test above):
// with the default inertia the ±1.2 Nm change the motor speed by tens of per cent over 5 revolutions.
// With J·θ'' = y + τ_g and a positive initial speed, −1.2 Nm first slows the load down; a negative
// initial speed (|θm| in eq. 14) makes the first five revolutions accelerate as in the paper.
double speed_after_five_revolutions(double initial_speed_rps, double inertia) {
  PlantConfig c;
  c.harmonics.clear();
  c.noise_std_nm = 0.0;
  c.adc_bits = 0;
  c.inertia_kg_m2 = inertia;
  c.initial_speed_rps = initial_speed_rps;
  Plant p(c, 1);
  const double tau_d = 7.28e7 / 4.84e10;
  while (true) {
    const auto o = p.sample();
    if (std::abs(o.theta_m_rad) >= 10 * std::numbers::pi) return o.omega_m_rad_s / (2 * std::numbers::pi);
    const double th = (o.theta_m_rad + o.omega_m_rad_s * tau_d) / c.gear_ratio;
    p.advance((-35.4 * std::sin(th) - 1.2) / p.dc_gain(), 1e-4);
  }
}

TEST(PlantLoad, eq14_offset_changes_speed_visibly_with_default_inertia) {
  const double fwd = speed_after_five_revolutions(11.4, PlantConfig{}.inertia_kg_m2);
  const double back = speed_after_five_revolutions(-11.4, PlantConfig{}.inertia_kg_m2);
  // Energy: ½J(ω1² − ω0²) = ∓1.2 Nm × 0.2π rad (load side).
  const double w0 = 11.4 * 2 * std::numbers::pi / 50.0;
  const double dE = 1.2 * 0.2 * std::numbers::pi;
  const double expect_fwd = std::sqrt(w0 * w0 - 2 * dE / 1.0) * 50.0 / (2 * std::numbers::pi);
  const double expect_back = -std::sqrt(w0 * w0 + 2 * dE / 1.0) * 50.0 / (2 * std::numbers::pi);
  EXPECT_NEAR(fwd, expect_fwd, 0.05 * std::abs(expect_fwd));
  EXPECT_NEAR(back, expect_back, 0.05 * std::abs(expect_back));
  EXPECT_LT(fwd, 0.7 * 11.4);    // slowed by more than 30 %
  EXPECT_LT(back, -1.25 * 11.4);  // accelerated by more than 25 %
  std::printf("eq. 14 over 5 motor revolutions, J = 1 kg m^2: +11.4 rps -> %.2f rps, -11.4 rps -> %.2f rps\n",
              fwd, back);
  const double heavy = speed_after_five_revolutions(-11.4, 10.0);
  std::printf("                                 J = 10 kg m^2: -11.4 rps -> %.2f rps\n", heavy);
}

}  // namespace
}  // namespace hdtorque::plant

