#include "vcan_sim/plant/plant.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "common/config_node.h"

namespace hdtorque::plant {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

using AugMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxOrder + 1, kMaxOrder + 1>;

// Matrix exponential by scaling and squaring with a truncated Taylor series: after scaling to
// ||M||_1 ≤ 0.5, 18 terms leave a truncation error below 1e-22 relative. Allocation-free.
void expm_in_place(AugMat& m) {
  const double norm = m.cwiseAbs().colwise().sum().maxCoeff();
  int squarings = 0;
  if (norm > 0.5) squarings = static_cast<int>(std::ceil(std::log2(norm / 0.5)));
  m *= std::ldexp(1.0, -squarings);
  AugMat result = AugMat::Identity(m.rows(), m.cols());
  AugMat term = AugMat::Identity(m.rows(), m.cols());
  for (int k = 1; k <= 18; ++k) {
    term = (term * m) / static_cast<double>(k);
    result += term;
  }
  for (int i = 0; i < squarings; ++i) result = (result * result).eval();
  m = result;
}

std::vector<std::complex<double>> roots_of(const std::vector<double>& poly) {
  // poly[0] s^n + ... + poly[n]; poly[0] != 0.
  const auto n = static_cast<Eigen::Index>(poly.size()) - 1;
  std::vector<std::complex<double>> out;
  if (n <= 0) return out;
  Eigen::MatrixXd comp = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index j = 0; j < n; ++j) comp(0, j) = -poly[static_cast<std::size_t>(j + 1)] / poly[0];
  for (Eigen::Index i = 1; i < n; ++i) comp(i, i - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> es(comp, false);
  for (Eigen::Index i = 0; i < n; ++i) out.push_back(es.eigenvalues()(i));
  return out;
}

bool is_complex_root(const std::complex<double>& p) {
  return std::abs(p.imag()) > 1e-9 * std::max(1.0, std::abs(p));
}

std::vector<double> poly_mul(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> r(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}

// den(s) with its complex pole pairs (sorted by ωn) scaled; leading coefficient kept.
std::vector<double> scaled_den(const std::vector<double>& den, const std::vector<double>& wn_scale,
                               const std::vector<double>& zeta_scale) {
  const auto roots = roots_of(den);
  std::vector<PolePair> pairs;
  std::vector<double> real_roots;
  for (const auto& p : roots) {
    if (is_complex_root(p)) {
      if (p.imag() > 0) pairs.push_back({std::abs(p), -p.real() / std::abs(p)});
    } else {
      real_roots.push_back(p.real());
    }
  }
  std::sort(pairs.begin(), pairs.end(),
            [](const PolePair& a, const PolePair& b) { return a.wn_rad_s < b.wn_rad_s; });
  std::vector<double> out{den[0]};
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const double ks = i < wn_scale.size() ? wn_scale[i] : 1.0;
    const double kz = i < zeta_scale.size() ? zeta_scale[i] : 1.0;
    const double wn = pairs[i].wn_rad_s * ks;
    const double z = pairs[i].zeta * kz;
    out = poly_mul(out, {1.0, 2.0 * z * wn, wn * wn});
  }
  for (double r : real_roots) out = poly_mul(out, {1.0, -r});
  return out;
}

bool all_ones(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return x == 1.0; });
}

// Problems with a config, as (field, reason); empty when valid.
std::vector<std::pair<std::string, std::string>> problems(const PlantConfig& c) {
  std::vector<std::pair<std::string, std::string>> p;
  if (c.den.size() < 2 || c.den.size() > static_cast<std::size_t>(kMaxOrder) + 1) {
    p.emplace_back("model.den", "needs 2 to " + std::to_string(kMaxOrder + 1) +
                                    " coefficients (order 1 to " + std::to_string(kMaxOrder) + ")");
    return p;
  }
  if (c.den[0] == 0.0) p.emplace_back("model.den", "leading coefficient must not be zero");
  if (c.num.empty() || c.num.size() > c.den.size())
    p.emplace_back("model.num", "needs 1 to " + std::to_string(c.den.size()) +
                                    " coefficients (degree of num must not exceed degree of den)");
  for (double v : c.num)
    if (!std::isfinite(v)) p.emplace_back("model.num", "coefficients must be finite");
  for (double v : c.den)
    if (!std::isfinite(v)) p.emplace_back("model.den", "coefficients must be finite");
  if (!p.empty()) return p;
  const auto roots = roots_of(c.den);
  for (const auto& r : roots) {
    if (!(r.real() < 0.0)) {
      std::ostringstream os;
      os << "den(s) has a pole at " << r.real() << (r.imag() >= 0 ? "+" : "") << r.imag()
         << "j, not in the open left half plane (unstable plant)";
      p.emplace_back("model.den", os.str());
      return p;
    }
  }
  const std::size_t npairs = pole_pairs(c.den).size();
  if (c.resonance_scale.size() > npairs)
    p.emplace_back("model.resonance_scale", "has " + std::to_string(c.resonance_scale.size()) +
                                                " entries but den(s) has " + std::to_string(npairs) +
                                                " complex pole pairs");
  if (c.damping_scale.size() > npairs)
    p.emplace_back("model.damping_scale", "has " + std::to_string(c.damping_scale.size()) +
                                              " entries but den(s) has " + std::to_string(npairs) +
                                              " complex pole pairs");
  for (double v : c.resonance_scale)
    if (!(v > 0.0)) p.emplace_back("model.resonance_scale", "entries must be > 0");
  for (double v : c.damping_scale)
    if (!(v > 0.0)) p.emplace_back("model.damping_scale", "entries must be > 0");
  if (!(c.substep_s > 0.0)) p.emplace_back("substep_s", "must be > 0");
  if (!(c.torque_limit_nm >= 0.0)) p.emplace_back("torque_limit_nm", "must be >= 0");
  if (!(c.inertia_kg_m2 > 0.0)) p.emplace_back("load.inertia_kg_m2", "must be > 0");
  if (!(c.gear_ratio > 0.0)) p.emplace_back("load.gear_ratio", "must be > 0");
  if (!(c.ripple_speed_ref_rps > 0.0)) p.emplace_back("ripple.speed_ref_rps", "must be > 0");
  for (const auto& h : c.harmonics)
    if (h.order < 1) p.emplace_back("ripple.harmonics", "order must be >= 1");
  if (!(c.noise_std_nm >= 0.0)) p.emplace_back("sensor.noise_std_nm", "must be >= 0");
  if (!(c.sensor_range_nm > 0.0)) p.emplace_back("sensor.range_nm", "must be > 0");
  if (c.adc_bits < 0 || c.adc_bits > 24) p.emplace_back("sensor.adc_bits", "must be 0 to 24");
  if (c.counts_per_rev < 1) p.emplace_back("encoder.counts_per_rev", "must be >= 1");
  const GearConfig& g = c.gear;
  if (!(g.current_loop.bandwidth_hz >= 0.0)) p.emplace_back("gear.current_loop.bandwidth_hz", "must be >= 0");
  if (!(g.current_loop.delay_s >= 0.0 && g.current_loop.delay_s <= kMaxCurrentDelayS))
    p.emplace_back("gear.current_loop.delay_s", "must be 0 to 0.002 s");
  const ComplianceConfig& k = g.compliance;
  if (k.enabled) {
    if (k.stiffness_nm_per_rad.size() != 3)
      p.emplace_back("gear.compliance.stiffness_nm_per_rad", "needs 3 entries [K1, K2, K3]");
    for (double v : k.stiffness_nm_per_rad)
      if (!(v > 0.0)) p.emplace_back("gear.compliance.stiffness_nm_per_rad", "entries must be > 0");
    if (k.torque_breaks_nm.size() != 2 || !(k.torque_breaks_nm[0] > 0.0) ||
        !(k.torque_breaks_nm[1] > k.torque_breaks_nm[0]))
      p.emplace_back("gear.compliance.torque_breaks_nm", "needs 2 entries [T1, T2] with 0 < T1 < T2");
    if (!(k.reference_stiffness_nm_per_rad >= 0.0))
      p.emplace_back("gear.compliance.reference_stiffness_nm_per_rad", "must be >= 0 (0: K3)");
    if (!(k.hysteresis_nm >= 0.0)) p.emplace_back("gear.compliance.hysteresis_nm", "must be >= 0");
    if (!(k.hysteresis_twist_rad > 0.0)) p.emplace_back("gear.compliance.hysteresis_twist_rad", "must be > 0");
    if (!(k.lost_motion_rad >= 0.0)) p.emplace_back("gear.compliance.lost_motion_rad", "must be >= 0");
    if (pole_pairs(c.den).empty())
      p.emplace_back("gear.compliance", "den(s) has no complex pole pair to serve as the gear's torsional mode");
    else if (c.num.size() + 2 > c.den.size())
      p.emplace_back("gear.compliance",
                     "needs deg num(s) <= deg den(s) - 2 (the torsional mode is split off P(s))");
  }
  const FrictionConfig& f = g.friction;
  if (f.enabled) {
    if (!(f.coulomb_nm >= 0.0)) p.emplace_back("gear.friction.coulomb_nm", "must be >= 0");
    if (!(f.static_nm >= f.coulomb_nm)) p.emplace_back("gear.friction.static_nm", "must be >= coulomb_nm");
    if (!(f.stribeck_speed_rps > 0.0)) p.emplace_back("gear.friction.stribeck_speed_rps", "must be > 0");
    if (!(f.viscous_nm_s_per_rad >= 0.0)) p.emplace_back("gear.friction.viscous_nm_s_per_rad", "must be >= 0");
    if (!(f.bristle_stiffness_nm_per_rad > 0.0))
      p.emplace_back("gear.friction.bristle_stiffness_nm_per_rad", "must be > 0");
    if (!(f.bristle_damping_nm_s_per_rad >= 0.0))
      p.emplace_back("gear.friction.bristle_damping_nm_s_per_rad", "must be >= 0");
  }
  if (!(g.transmission_error.torque_ref_nm > 0.0))
    p.emplace_back("gear.transmission_error.torque_ref_nm", "must be > 0");
  if (!(g.transmission_error.exponent > 0.0)) p.emplace_back("gear.transmission_error.exponent", "must be > 0");
  for (const auto& h : g.transmission_error.harmonics)
    if (h.order < 1) p.emplace_back("gear.transmission_error.harmonics", "order must be >= 1");
  if (!(g.sensor.lowpass_hz >= 0.0)) p.emplace_back("gear.sensor.lowpass_hz", "must be >= 0");
  if (!(g.sensor.drift_time_s > 0.0)) p.emplace_back("gear.sensor.drift_time_s", "must be > 0");
  if (!(g.sensor.gain_drift > -1.0)) p.emplace_back("gear.sensor.gain_drift", "must be > -1");
  return p;
}

void load_gear_section(ConfigNode& g, PlantConfig& c) {
  if (!g.is_map()) g.fail("expected a map (current_loop, compliance, friction, transmission_error, sensor)");
  GearConfig& gc = c.gear;
  if (auto n = g.optional_child("current_loop")) {
    if (!n->raw().IsNull()) {
      if (!n->is_map()) n->fail("expected a map (bandwidth_hz, delay_s)");
      gc.current_loop.bandwidth_hz = n->get_in_range("bandwidth_hz", 0.0, 1e5, 0.0);
      gc.current_loop.delay_s = n->get_in_range("delay_s", 0.0, kMaxCurrentDelayS, 0.0);
      n->finish();
    }
  }
  if (auto n = g.optional_child("compliance")) {
    if (!n->raw().IsNull()) {
      if (!n->is_map()) n->fail("expected a map (stiffness_nm_per_rad, torque_breaks_nm, ...)");
      ComplianceConfig& k = gc.compliance;
      k.enabled = true;
      k.stiffness_nm_per_rad = n->get_doubles("stiffness_nm_per_rad");
      k.torque_breaks_nm = n->get_doubles("torque_breaks_nm");
      if (k.stiffness_nm_per_rad.size() != 3)
        n->fail("stiffness_nm_per_rad", "needs 3 entries [K1, K2, K3] (Nm/rad)");
      for (double v : k.stiffness_nm_per_rad)
        if (!(v > 0.0 && v < 1e9)) n->fail("stiffness_nm_per_rad", "entries must be in (0, 1e9) Nm/rad");
      if (k.torque_breaks_nm.size() != 2 || !(k.torque_breaks_nm[0] > 0.0) ||
          !(k.torque_breaks_nm[1] > k.torque_breaks_nm[0]) || !(k.torque_breaks_nm[1] < 1e5))
        n->fail("torque_breaks_nm", "needs 2 entries [T1, T2] with 0 < T1 < T2 < 1e5 Nm");
      k.reference_stiffness_nm_per_rad = n->get_in_range("reference_stiffness_nm_per_rad", 0.0, 1e9, 0.0);
      k.hysteresis_nm = n->get_in_range("hysteresis_nm", 0.0, 1e3, 0.0);
      k.hysteresis_twist_rad = n->get_in_range("hysteresis_twist_rad", 1e-7, 0.1, k.hysteresis_twist_rad);
      k.lost_motion_rad = n->get_in_range("lost_motion_rad", 0.0, 0.1, 0.0);
      n->finish();
    }
  }
  if (auto n = g.optional_child("friction")) {
    if (!n->raw().IsNull()) {
      if (!n->is_map()) n->fail("expected a map (coulomb_nm, static_nm, stribeck_speed_rps, ...)");
      FrictionConfig& f = gc.friction;
      f.enabled = true;
      f.coulomb_nm = n->get_in_range("coulomb_nm", 0.0, 1e3, 0.0);
      f.static_nm = n->get_in_range("static_nm", 0.0, 1e3, f.coulomb_nm);
      if (f.static_nm < f.coulomb_nm) n->fail("static_nm", "must be >= coulomb_nm");
      f.stribeck_speed_rps = n->get_in_range("stribeck_speed_rps", 1e-4, 100.0, f.stribeck_speed_rps);
      f.viscous_nm_s_per_rad = n->get_in_range("viscous_nm_s_per_rad", 0.0, 100.0, 0.0);
      f.bristle_stiffness_nm_per_rad =
          n->get_in_range("bristle_stiffness_nm_per_rad", 1e-3, 1e6, f.bristle_stiffness_nm_per_rad);
      f.bristle_damping_nm_s_per_rad =
          n->get_in_range("bristle_damping_nm_s_per_rad", 0.0, 1e4, f.bristle_damping_nm_s_per_rad);
      n->finish();
    }
  }
  if (auto n = g.optional_child("transmission_error")) {
    if (!n->raw().IsNull()) {
      if (!n->is_map()) n->fail("expected a map (torque_ref_nm, exponent, harmonics)");
      TransmissionErrorConfig& t = gc.transmission_error;
      t.torque_ref_nm = n->get_in_range("torque_ref_nm", 1e-3, 1e5, t.torque_ref_nm);
      t.exponent = n->get_in_range("exponent", 0.1, 5.0, t.exponent);
      if (auto hs = n->optional_child("harmonics")) {
        if (!hs->raw().IsNull()) {
          for (auto& h : hs->elements()) {
            if (!h.is_map()) h.fail("expected a map (order, amplitude_nm, torque_gain, phase_rad)");
            TeHarmonicConfig hc;
            hc.order = static_cast<int>(h.get_int_in_range("order", 1, 1000));
            hc.amplitude_nm = h.get_in_range("amplitude_nm", 0.0, 1000.0, 0.0);
            hc.torque_gain = h.get_in_range("torque_gain", 0.0, 1000.0, 0.0);
            hc.phase_rad = h.get_in_range("phase_rad", -100.0, 100.0, 0.0);
            h.finish();
            t.harmonics.push_back(hc);
          }
        }
      }
      n->finish();
    }
  }
  if (auto n = g.optional_child("sensor")) {
    if (!n->raw().IsNull()) {
      if (!n->is_map()) n->fail("expected a map (lowpass_hz, offset_nm, offset_drift_nm, gain_drift, drift_time_s)");
      SensorDynamicsConfig& sd = gc.sensor;
      sd.lowpass_hz = n->get_in_range("lowpass_hz", 0.0, 1e5, 0.0);
      sd.offset_nm = n->get_in_range("offset_nm", -1e3, 1e3, 0.0);
      sd.offset_drift_nm = n->get_in_range("offset_drift_nm", -1e3, 1e3, 0.0);
      sd.gain_drift = n->get_in_range("gain_drift", -0.5, 0.5, 0.0);
      sd.drift_time_s = n->get_in_range("drift_time_s", 1e-3, 1e7, sd.drift_time_s);
      n->finish();
    }
  }
  g.finish();
  for (const auto& [field, reason] : problems(c)) {
    if (field.rfind("gear.", 0) != 0) continue;
    const std::string rest = field.substr(5);
    const auto dot = rest.find('.');
    if (dot == std::string::npos) {
      g.fail(rest, reason);
    } else if (auto sub = g.optional_child(rest.substr(0, dot))) {
      sub->fail(rest.substr(dot + 1), reason);
    } else {
      g.fail(reason);
    }
  }
}

// Controllable canonical form of num/den on the time scale 1/omega0 (as Plant::build_model_non_rt).
StateSpace realise(const std::vector<double>& num, const std::vector<double>& den, double omega0) {
  const std::size_t n = den.size() - 1;
  const auto ni = static_cast<Eigen::Index>(n);
  std::vector<double> a(n + 1), b(n + 1, 0.0);
  const std::size_t pad = n + 1 - num.size();
  for (std::size_t i = 0; i <= n; ++i) {
    const double w = std::pow(omega0, -static_cast<double>(i));
    a[i] = den[i] / den[0] * w;
    if (i >= pad) b[i] = num[i - pad] / den[0] * w;
  }
  StateSpace ss;
  ss.a = Mat::Zero(ni, ni);
  ss.b = Vec::Zero(ni);
  ss.c = RowVec::Zero(ni);
  for (Eigen::Index i = 0; i + 1 < ni; ++i) ss.a(i, i + 1) = omega0;
  for (Eigen::Index j = 0; j < ni; ++j) {
    const auto k = n - static_cast<std::size_t>(j);
    ss.a(ni - 1, j) = -omega0 * a[k];
    ss.c(j) = b[k] - a[k] * b[0];
  }
  if (ni > 0) ss.b(ni - 1) = omega0;
  ss.d = b[0];
  return ss;
}

void discretise_ss(const StateSpace& ss, double h, Mat& ad, Vec& bd) {
  const Eigen::Index n = ss.a.rows();
  AugMat m = AugMat::Zero(n + 1, n + 1);
  m.topLeftCorner(n, n) = ss.a * h;
  m.topRightCorner(n, 1) = ss.b * h;
  expm_in_place(m);
  ad = m.topLeftCorner(n, n);
  bd = m.topRightCorner(n, 1);
}

}  // namespace

std::vector<PolePair> pole_pairs(const std::vector<double>& den) {
  std::vector<PolePair> pairs;
  if (den.size() < 2 || den[0] == 0.0) return pairs;
  for (const auto& p : roots_of(den))
    if (is_complex_root(p) && p.imag() > 0) pairs.push_back({std::abs(p), -p.real() / std::abs(p)});
  std::sort(pairs.begin(), pairs.end(),
            [](const PolePair& a, const PolePair& b) { return a.wn_rad_s < b.wn_rad_s; });
  return pairs;
}

void validate_plant_config(const PlantConfig& cfg) {
  const auto p = problems(cfg);
  if (!p.empty()) throw std::invalid_argument("plant." + p.front().first + ": " + p.front().second);
}

PlantConfig load_plant_config(hdtorque::ConfigNode& plant) {
  PlantConfig c;
  if (!plant.raw().IsDefined() || plant.raw().IsNull()) return c;  // (IsDefined first: no throw)
  if (!plant.is_map()) plant.fail("expected a map of plant parameters");

  if (auto m = plant.optional_child("model")) {
    if (!m->raw().IsNull()) {
      if (!m->is_map()) m->fail("expected a map (num, den, resonance_scale, damping_scale)");
      c.num = m->get_doubles("num", c.num);
      c.den = m->get_doubles("den", c.den);
      c.resonance_scale = m->get_doubles("resonance_scale", {});
      c.damping_scale = m->get_doubles("damping_scale", {});
      m->finish();
      // Structural checks located at the offending key.
      for (const auto& [field, reason] : problems(c)) {
        const std::string key = field.substr(field.find('.') + 1);
        if (field.rfind("model.", 0) == 0) m->fail(key, reason);
      }
    }
  }
  c.substep_s = plant.get_in_range("substep_s", 1e-7, 1e-2, c.substep_s);
  c.torque_limit_nm = plant.get_in_range("torque_limit_nm", 0.0, 1e4, c.torque_limit_nm);

  if (auto l = plant.optional_child("load")) {
    if (!l->raw().IsNull()) {
      if (!l->is_map()) l->fail("expected a map");
      c.inertia_kg_m2 = l->get_in_range("inertia_kg_m2", 1e-6, 1e6, c.inertia_kg_m2);
      c.gravity_torque_nm = l->get_in_range("gravity_torque_nm", -1e4, 1e4, c.gravity_torque_nm);
      c.gear_ratio = l->get_in_range("gear_ratio", 1e-3, 1e4, c.gear_ratio);
      c.viscous_nm_s_per_rad = l->get_in_range("viscous_nm_s_per_rad", 0.0, 1e6, c.viscous_nm_s_per_rad);
      c.initial_speed_rps = l->get_in_range("initial_speed_rps", -1e3, 1e3, c.initial_speed_rps);
      c.initial_theta_m_rad = l->get_in_range("initial_theta_m_rad", -1e9, 1e9, c.initial_theta_m_rad);
      c.locked = l->get<bool>("locked", c.locked);
      l->finish();
    }
  }

  if (auto r = plant.optional_child("ripple")) {
    if (!r->raw().IsNull()) {
      if (!r->is_map()) r->fail("expected a map (scale, speed_ref_rps, harmonics)");
      c.ripple_scale = r->get_in_range("scale", 0.0, 100.0, c.ripple_scale);
      c.ripple_speed_ref_rps = r->get_in_range("speed_ref_rps", 1e-3, 1e4, c.ripple_speed_ref_rps);
      if (auto hs = r->optional_child("harmonics")) {
        c.harmonics.clear();
        if (!hs->raw().IsNull()) {
          for (auto& h : hs->elements()) {
            if (!h.is_map()) h.fail("expected a map (order, amplitude_nm, speed_gain, phase_rad)");
            HarmonicConfig hc;
            hc.order = static_cast<int>(h.get_int_in_range("order", 1, 1000));
            hc.amplitude_nm = h.get_in_range("amplitude_nm", 0.0, 1000.0);
            hc.speed_gain = h.get_in_range("speed_gain", 0.0, 100.0, 0.0);
            hc.phase_rad = h.get_in_range("phase_rad", -100.0, 100.0, 0.0);
            h.finish();
            c.harmonics.push_back(hc);
          }
        }
      }
      r->finish();
    }
  }

  if (auto s = plant.optional_child("sensor")) {
    if (!s->raw().IsNull()) {
      if (!s->is_map()) s->fail("expected a map");
      c.noise_std_nm = s->get_in_range("noise_std_nm", 0.0, 1e3, c.noise_std_nm);
      c.sensor_range_nm = s->get_in_range("range_nm", 1e-3, 1e5, c.sensor_range_nm);
      c.adc_bits = static_cast<int>(s->get_int_in_range("adc_bits", 0, 24, c.adc_bits));
      s->finish();
    }
  }

  if (auto e = plant.optional_child("encoder")) {
    if (!e->raw().IsNull()) {
      if (!e->is_map()) e->fail("expected a map");
      c.counts_per_rev = e->get_int_in_range("counts_per_rev", 1, 1 << 30, c.counts_per_rev);
      c.encoder_offset_counts = e->get_int_in_range("offset_counts", -(1LL << 40), 1LL << 40,
                                                    c.encoder_offset_counts);
      e->finish();
    }
  }
  if (auto g = plant.optional_child("gear")) {
    if (!g->raw().IsNull()) load_gear_section(*g, c);
  }
  plant.finish();
  const auto p = problems(c);
  if (!p.empty()) plant.fail(p.front().first, p.front().second);
  return c;
}

// ------------------------------------------------------------------------------------------------

Plant::Plant(const PlantConfig& cfg, std::uint64_t seed) : cfg_(cfg), seed_(seed) {
  validate_plant_config(cfg_);
  wn_scale_ = cfg_.resonance_scale;
  zeta_scale_ = cfg_.damping_scale;
  const std::size_t npairs = pole_pairs(cfg_.den).size();
  wn_scale_.resize(npairs, 1.0);
  zeta_scale_.resize(npairs, 1.0);
  // Time scale of the realisation, from the nominal den(s).
  const std::size_t n = cfg_.den.size() - 1;
  const double an = std::abs(cfg_.den[n] / cfg_.den[0]);
  omega0_ = an > 0 ? std::pow(an, 1.0 / static_cast<double>(n)) : 1.0;
  ripple_scale_ = cfg_.ripple_scale;
  noise_std_ = cfg_.noise_std_nm;
  torque_limit_ = cfg_.torque_limit_nm;
  gravity_ = cfg_.gravity_torque_nm;
  gear_ = cfg_.gear.any();
  if (cfg_.gear.compliance.enabled) {
    const ComplianceConfig& k = cfg_.gear.compliance;
    const double kref = k.reference_stiffness_nm_per_rad > 0.0 ? k.reference_stiffness_nm_per_rad
                                                                 : k.stiffness_nm_per_rad[2];
    const double th1 = k.torque_breaks_nm[0] / k.stiffness_nm_per_rad[0];
    const double th2 = th1 + (k.torque_breaks_nm[1] - k.torque_breaks_nm[0]) / k.stiffness_nm_per_rad[1];
    breaks_phi_[0] = kref * th1;
    breaks_phi_[1] = kref * th2;
    for (int i = 0; i < 3; ++i) slopes_[i] = k.stiffness_nm_per_rad[static_cast<std::size_t>(i)] / kref;
  }
  build_model_non_rt();
  reset();
}

void Plant::build_model_non_rt() {
  std::vector<double> den = cfg_.den;
  std::vector<double> num = cfg_.num;
  if (!all_ones(wn_scale_) || !all_ones(zeta_scale_)) {
    den = scaled_den(cfg_.den, wn_scale_, zeta_scale_);
    // Keep the static gain: num(0)/den(0) unchanged.
    const double k = den.back() / cfg_.den.back();
    for (double& v : num) v *= k;
  }
  const std::size_t n = den.size() - 1;
  const auto ni = static_cast<Eigen::Index>(n);
  std::vector<double> a(n + 1), b(n + 1, 0.0);
  const std::size_t pad = n + 1 - num.size();
  for (std::size_t i = 0; i <= n; ++i) {
    const double w = std::pow(omega0_, -static_cast<double>(i));
    a[i] = den[i] / den[0] * w;
    if (i >= pad) b[i] = num[i - pad] / den[0] * w;
  }
  ss_.a = Mat::Zero(ni, ni);
  ss_.b = Vec::Zero(ni);
  ss_.c = RowVec::Zero(ni);
  for (Eigen::Index i = 0; i + 1 < ni; ++i) ss_.a(i, i + 1) = omega0_;
  for (Eigen::Index j = 0; j < ni; ++j) {
    const auto k = n - static_cast<std::size_t>(j);  // coefficient of σ^j
    ss_.a(ni - 1, j) = -omega0_ * a[k];
    ss_.c(j) = b[k] - a[k] * b[0];
  }
  ss_.b(ni - 1) = omega0_;
  ss_.d = b[0];
  ad_ = Mat::Identity(ni, ni);
  bd_ = Vec::Zero(ni);
  disc_h_ = -1.0;
  if (st_.x.size() != ni) st_.x = Vec::Zero(ni);
  if (cfg_.gear.compliance.enabled) {
    // Split off the lowest complex pole pair (the gear's torsional mode):
    // P(s) = P_r(s)·ωn1²/(s² + 2ζ1ωn1 s + ωn1²), P_r = num / (ωn1²·den_r).
    const auto roots = roots_of(den);
    std::complex<double> p0{0.0, 0.0};
    bool found = false;
    for (const auto& r : roots)
      if (is_complex_root(r) && r.imag() > 0 && (!found || std::abs(r) < std::abs(p0))) {
        p0 = r;
        found = true;
      }
    wn1_ = std::abs(p0);
    zeta1_ = -p0.real() / wn1_;
    std::vector<double> den_r{den[0]};
    bool skipped = false;
    for (const auto& r : roots) {
      if (is_complex_root(r)) {
        if (r.imag() <= 0) continue;
        if (!skipped && r == p0) {
          skipped = true;
          continue;
        }
        den_r = poly_mul(den_r, {1.0, -2.0 * r.real(), std::norm(r)});
      } else {
        den_r = poly_mul(den_r, {1.0, -r.real()});
      }
    }
    for (double& v : den_r) v *= wn1_ * wn1_;
    const std::size_t nr = den_r.size() - 1;
    const double an = nr > 0 ? std::abs(den_r[nr] / den_r[0]) : 1.0;
    omega_r_ = an > 0 && nr > 0 ? std::pow(an, 1.0 / static_cast<double>(nr)) : 1.0;
    ssr_ = realise(num, den_r, omega_r_);
    const auto nri = static_cast<Eigen::Index>(nr);
    adr_ = Mat::Identity(nri, nri);
    bdr_ = Vec::Zero(nri);
    disc_hr_ = -1.0;
    if (st_.xr.size() != nri) st_.xr = Vec::Zero(nri);
  }
}

void Plant::discretise(double h) {
  const Eigen::Index n = ss_.a.rows();
  AugMat m = AugMat::Zero(n + 1, n + 1);
  m.topLeftCorner(n, n) = ss_.a * h;
  m.topRightCorner(n, 1) = ss_.b * h;
  expm_in_place(m);
  ad_ = m.topLeftCorner(n, n);
  bd_ = m.topRightCorner(n, 1);
  disc_h_ = h;
}

void Plant::reset() {
  st_ = PlantState{};
  st_.x = Vec::Zero(ss_.a.rows());
  st_.xr = Vec::Zero(ssr_.a.rows());
  hist_n_ = 0;
  hist_head_ = 0;
  st_.theta_load_rad = cfg_.initial_theta_m_rad / cfg_.gear_ratio;
  st_.omega_load_rad_s = cfg_.locked ? 0.0 : cfg_.initial_speed_rps * kTwoPi / cfg_.gear_ratio;
  pending_spike_ = 0.0;
  have_last_ = false;
  last_sensor_ = 0.0;
  last_counts_ = 0;
  // splitmix64 → xoshiro256** state.
  std::uint64_t z = seed_;
  for (auto& s : rng_) {
    z += 0x9E3779B97F4A7C15ULL;
    std::uint64_t t = z;
    t = (t ^ (t >> 30)) * 0xBF58476D1CE4E5B9ULL;
    t = (t ^ (t >> 27)) * 0x94D049BB133111EBULL;
    s = t ^ (t >> 31);
  }
  has_cached_gauss_ = false;
  cached_gauss_ = 0.0;
}

double Plant::gauss() {
  if (has_cached_gauss_) {
    has_cached_gauss_ = false;
    return cached_gauss_;
  }
  auto next = [this]() {
    const auto rotl = [](std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); };
    const std::uint64_t result = rotl(rng_[1] * 5, 7) * 9;
    const std::uint64_t t = rng_[1] << 17;
    rng_[2] ^= rng_[0];
    rng_[3] ^= rng_[1];
    rng_[1] ^= rng_[2];
    rng_[0] ^= rng_[3];
    rng_[2] ^= t;
    rng_[3] = rotl(rng_[3], 45);
    return result;
  };
  constexpr double kScale = 1.0 / 9007199254740992.0;  // 2^-53
  const double u1 = static_cast<double>((next() >> 11) + 1) * kScale;  // (0, 1]
  const double u2 = static_cast<double>(next() >> 11) * kScale;        // [0, 1)
  const double r = std::sqrt(-2.0 * std::log(u1));
  cached_gauss_ = r * std::sin(kTwoPi * u2);
  has_cached_gauss_ = true;
  return r * std::cos(kTwoPi * u2);
}

double Plant::ripple_nm(double theta_m, double omega_m) const {
  if (ripple_scale_ == 0.0) return 0.0;
  const double w_ref = cfg_.ripple_speed_ref_rps * kTwoPi;
  double d = 0.0;
  for (const auto& h : cfg_.harmonics) {
    const double amp = h.amplitude_nm * (1.0 + h.speed_gain * std::abs(omega_m) / w_ref);
    d += amp * std::cos(static_cast<double>(h.order) * theta_m + h.phase_rad);
  }
  return ripple_scale_ * d;
}

double Plant::output_torque() const {
  if (gear_) return st_.y;
  return ss_.c.dot(st_.x) + ss_.d * (st_.applied_u_nm + st_.last_ripple_nm);
}

double Plant::dc_gain() const {
  // y/w at s = 0: −C A^-1 B + D (A is invertible: all poles are stable).
  const Mat a = ss_.a;
  const Vec sol = a.partialPivLu().solve(ss_.b);
  return -ss_.c.dot(sol) + ss_.d;
}

void Plant::advance(double u_nm, double dt_s) {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) return;
  double u = std::isfinite(u_nm) ? u_nm : 0.0;
  u = std::clamp(u, -torque_limit_, torque_limit_);
  const double steps_f = std::ceil(dt_s / cfg_.substep_s - 1e-9);
  const int steps = steps_f < 1.0 ? 1 : (steps_f > 1e6 ? 1000000 : static_cast<int>(steps_f));
  const double h = dt_s / static_cast<double>(steps);
  if (h != disc_h_) discretise(h);
  if (gear_) {
    advance_gear(u, dt_s, steps, h);
    return;
  }
  const double n = cfg_.gear_ratio;
  for (int i = 0; i < steps; ++i) {
    const double theta_m = n * st_.theta_load_rad;
    const double omega_m = n * st_.omega_load_rad_s;
    const double d = ripple_nm(theta_m + 0.5 * h * omega_m, omega_m);
    const double w = u + d;
    const double y0 = ss_.c.dot(st_.x) + ss_.d * w;
    const double y1 = linear_step(w);
    integrate_load(y0, y1, h);
    st_.last_ripple_nm = d;
  }
  st_.applied_u_nm = u;
  st_.time_s += dt_s;
}

double Plant::linear_step(double w) {
  st_.x = ad_ * st_.x + bd_ * w;
  return ss_.c.dot(st_.x) + ss_.d * w;
}

void Plant::integrate_load(double y0, double y1, double h) {
  if (cfg_.locked) return;
  const double torque = 0.5 * (y0 + y1) + gravity_ * std::sin(st_.theta_load_rad) -
                        cfg_.viscous_nm_s_per_rad * st_.omega_load_rad_s;
  st_.omega_load_rad_s += h * torque / cfg_.inertia_kg_m2;
  st_.theta_load_rad += h * st_.omega_load_rad_s;
}

double Plant::te_ripple_nm(double theta_m, double transmitted_nm) const {
  const TransmissionErrorConfig& t = cfg_.gear.transmission_error;
  if (t.harmonics.empty() || ripple_scale_ == 0.0) return 0.0;
  const double load = std::pow(std::abs(transmitted_nm) / t.torque_ref_nm, t.exponent);
  double d = 0.0;
  for (const auto& hc : t.harmonics)
    d += (hc.amplitude_nm + hc.torque_gain * load) * std::cos(static_cast<double>(hc.order) * theta_m + hc.phase_rad);
  return ripple_scale_ * d;
}

double Plant::spring_nm(double phi) const {
  const double a = std::abs(phi);
  double t = 0.0;
  if (a <= breaks_phi_[0]) t = slopes_[0] * a;
  else if (a <= breaks_phi_[1]) t = slopes_[0] * breaks_phi_[0] + slopes_[1] * (a - breaks_phi_[0]);
  else
    t = slopes_[0] * breaks_phi_[0] + slopes_[1] * (breaks_phi_[1] - breaks_phi_[0]) +
        slopes_[2] * (a - breaks_phi_[1]);
  return phi < 0.0 ? -t : t;
}

double Plant::sensor_offset_nm(double t) const {
  const SensorDynamicsConfig& s = cfg_.gear.sensor;
  return s.offset_nm + s.offset_drift_nm * -std::expm1(-t / s.drift_time_s);
}

double Plant::sensor_gain_error(double t) const {
  const SensorDynamicsConfig& s = cfg_.gear.sensor;
  return s.gain_drift * -std::expm1(-t / s.drift_time_s);
}

double Plant::delayed_command(double t) const {
  // Newest command that started at or before t (0 before the first one).
  for (int i = 0; i < hist_n_; ++i) {
    const int j = (hist_head_ - 1 - i + 2 * kHist) % kHist;
    if (hist_t_[j] <= t + 1e-12) return hist_u_[j];
  }
  return 0.0;
}

// Current loop: dead time (u_del is the delayed command), then first-order lag (midpoint of the exact
// solution for a held input).
double Plant::current_loop_step(double u_del, double wc, double ec_half, double ec) {
  double i_mid = u_del;
  if (wc > 0.0) {
    i_mid = u_del + (st_.current - u_del) * ec_half;
    st_.current = u_del + (st_.current - u_del) * ec;
  } else {
    st_.current = u_del;
  }
  return i_mid;
}

// Motor friction (LuGre), motor speed held over the sub-step; z integrated exactly.
double Plant::friction_step(double omega_m, double h) {
  const FrictionConfig& f = cfg_.gear.friction;
  const double ws_rad = kTwoPi * f.stribeck_speed_rps;
  const double q = omega_m / ws_rad;
  const double gv = f.coulomb_nm + (f.static_nm - f.coulomb_nm) * std::exp(-q * q);
  const double z0 = st_.z;
  const double a = gv > 0.0 ? f.bristle_stiffness_nm_per_rad * std::abs(omega_m) / gv : 0.0;
  if (a * h < 1e-12) {
    st_.z = z0 + omega_m * h;
  } else {
    const double zss = omega_m / a;
    st_.z = zss + (z0 - zss) * std::exp(-a * h);
  }
  if (gv == 0.0) st_.z = 0.0;
  const double zdot = (st_.z - z0) / h;
  return f.bristle_stiffness_nm_per_rad * 0.5 * (z0 + st_.z) + f.bristle_damping_nm_s_per_rad * zdot +
         f.viscous_nm_s_per_rad * omega_m;
}

// Compliance: the rigid part P_r moves v, the torsional mode (φ, φ', τh) follows it.
double Plant::torsion_step(double w, double h) {
  const ComplianceConfig& k = cfg_.gear.compliance;
  const double kref = k.reference_stiffness_nm_per_rad > 0.0 ? k.reference_stiffness_nm_per_rad
                                                             : k.stiffness_nm_per_rad[2];
  const double half_play = 0.5 * k.lost_motion_rad * kref;  // in φ units
  const double hyst = k.hysteresis_nm;
  const double hyst_rate = hyst > 0.0 ? hyst / (k.hysteresis_twist_rad * kref) : 0.0;  // dτh/dφ at τh = 0
  const double w2 = wn1_ * wn1_;
  const double c1 = 2.0 * zeta1_ * wn1_;
  const double v0 = ssr_.c.dot(st_.xr) + ssr_.d * w;
  st_.xr = adr_ * st_.xr + bdr_ * w;
  const double v1 = ssr_.c.dot(st_.xr) + ssr_.d * w;
  // Torsional mode, RK4 on (φ, φ', τh) with v linear over the sub-step; lost motion is a dead zone
  // of the spring (no torque inside the play).
  auto dead_zone = [half_play](double phi) {
    return phi > half_play ? phi - half_play : (phi < -half_play ? phi + half_play : 0.0);
  };
  auto deriv = [&](double phi, double dphi, double th, double v, double out[3]) {
    const double ts = spring_nm(dead_zone(phi)) + th;
    out[0] = dphi;
    out[1] = w2 * (v - ts) - c1 * dphi;
    out[2] = hyst > 0.0 ? hyst_rate * dphi * (1.0 - (dphi >= 0.0 ? th : -th) / hyst) : 0.0;
  };
  double k1[3], k2[3], k3[3], k4[3];
  const double ph = st_.phi, dp = st_.dphi, th = st_.tau_h;
  const double vm = 0.5 * (v0 + v1);
  deriv(ph, dp, th, v0, k1);
  deriv(ph + 0.5 * h * k1[0], dp + 0.5 * h * k1[1], th + 0.5 * h * k1[2], vm, k2);
  deriv(ph + 0.5 * h * k2[0], dp + 0.5 * h * k2[1], th + 0.5 * h * k2[2], vm, k3);
  deriv(ph + h * k3[0], dp + h * k3[1], th + h * k3[2], v1, k4);
  st_.phi = ph + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
  st_.dphi = dp + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
  st_.tau_h = th + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]);
  if (hyst > 0.0) st_.tau_h = std::clamp(st_.tau_h, -hyst, hyst);
  st_.play = dead_zone(st_.phi);
  return spring_nm(st_.play) + st_.tau_h;
}

// Per sub-step h: current loop, friction, ripple and transmission error into the gear, the gear's
// torque (linear plant or compliance), the torque sensor's low-pass, the load motion.
void Plant::advance_gear(double u, double dt_s, int steps, double h) {
  const GearConfig& g = cfg_.gear;
  const bool comp = g.compliance.enabled;
  if (comp && h != disc_hr_) {
    discretise_ss(ssr_, h, adr_, bdr_);
    disc_hr_ = h;
  }
  hist_t_[hist_head_] = st_.time_s;
  hist_u_[hist_head_] = u;
  hist_head_ = (hist_head_ + 1) % kHist;
  if (hist_n_ < kHist) ++hist_n_;

  const double n = cfg_.gear_ratio;
  const double tau_d = g.current_loop.delay_s;
  const double wc = kTwoPi * g.current_loop.bandwidth_hz;
  const double ec_half = wc > 0.0 ? std::exp(-0.5 * wc * h) : 0.0;
  const double ec = ec_half * ec_half;
  const double ws = kTwoPi * g.sensor.lowpass_hz;
  const double es = ws > 0.0 ? std::exp(-ws * h) : 0.0;

  for (int i = 0; i < steps; ++i) {
    const double t0 = st_.time_s + static_cast<double>(i) * h;
    const double theta_m = n * st_.theta_load_rad;
    const double omega_m = n * st_.omega_load_rad_s;
    const double theta_mid = theta_m + 0.5 * h * omega_m;
    const double u_del = tau_d > 0.0 ? delayed_command(t0 + 0.5 * h - tau_d) : u;
    const double i_mid = current_loop_step(u_del, wc, ec_half, ec);
    const double fr = g.friction.enabled ? friction_step(omega_m, h) : 0.0;
    const double d = ripple_nm(theta_mid, omega_m);
    const double dte = te_ripple_nm(theta_mid, st_.y);
    const double w = i_mid + d + dte - fr;
    const double y0 = st_.y;
    const double y1 = comp ? torsion_step(w, h) : linear_step(w);
    st_.y = y1;
    if (ws > 0.0) {
      const double ym = 0.5 * (y0 + y1);
      st_.sensor_lp = ym + (st_.sensor_lp - ym) * es;
    } else {
      st_.sensor_lp = y1;
    }
    integrate_load(y0, y1, h);
    st_.last_ripple_nm = d;
    st_.last_w = w;
    st_.friction = fr;
    st_.te_ripple = dte;
  }
  st_.applied_u_nm = u;
  st_.time_s += dt_s;
}

PlantOutputs Plant::peek() const {
  PlantOutputs o;
  o.torque_nm = output_torque();
  o.theta_m_rad = cfg_.gear_ratio * st_.theta_load_rad;
  o.omega_m_rad_s = cfg_.gear_ratio * st_.omega_load_rad_s;
  o.ripple_nm = ripple_nm(o.theta_m_rad, o.omega_m_rad_s);
  o.applied_u_nm = st_.applied_u_nm;
  o.time_s = st_.time_s;
  o.sensor_torque_nm = o.torque_nm;
  if (gear_) {
    o.current_nm = st_.current;
    o.friction_nm = st_.friction;
    o.te_ripple_nm = te_ripple_nm(o.theta_m_rad, st_.y);
    o.sensor_lp_nm = st_.sensor_lp;
    o.sensor_torque_nm = (1.0 + sensor_gain_error(st_.time_s)) * st_.sensor_lp + sensor_offset_nm(st_.time_s);
  }
  // floor() of the exact count; the 1e-7 guard keeps e.g. −0.25 rev from rounding to −1501.
  const double counts =
      std::floor(o.theta_m_rad * static_cast<double>(cfg_.counts_per_rev) / kTwoPi + 1e-7);
  std::int64_t c = cfg_.encoder_offset_counts;
  if (std::isfinite(counts) && std::abs(counts) < 9.0e18) c += static_cast<std::int64_t>(counts);
  o.encoder_counts = static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::uint64_t>(c)));
  return o;
}

PlantOutputs Plant::sample() {
  PlantOutputs o = peek();
  double v = o.sensor_torque_nm + noise_std_ * gauss() + pending_spike_;
  pending_spike_ = 0.0;
  const double range = cfg_.sensor_range_nm;
  if (cfg_.adc_bits > 0) {
    const double lsb = 2.0 * range / std::ldexp(1.0, cfg_.adc_bits);
    const double half = std::ldexp(1.0, cfg_.adc_bits - 1);
    const double code = std::clamp(std::round(v / lsb), -half, half - 1.0);
    v = code * lsb;
  } else {
    v = std::clamp(v, -range, range);
  }
  if (!std::isfinite(v)) v = 0.0;
  if (sensor_stuck_ && have_last_) v = last_sensor_;
  if (encoder_stuck_ && have_last_) o.encoder_counts = last_counts_;
  o.sensor_torque_nm = v;
  last_sensor_ = v;
  last_counts_ = o.encoder_counts;
  have_last_ = true;
  ++st_.samples;
  return o;
}

void Plant::set_resonance_scale_non_rt(std::size_t pair, double wn_scale, double zeta_scale) {
  if (pair >= wn_scale_.size())
    throw std::invalid_argument("plant has " + std::to_string(wn_scale_.size()) +
                                " complex pole pairs, no pair " + std::to_string(pair));
  if (!(wn_scale > 0.0) || !(zeta_scale > 0.0) || !std::isfinite(wn_scale) || !std::isfinite(zeta_scale))
    throw std::invalid_argument("resonance/damping scale must be a finite number > 0");
  wn_scale_[pair] = wn_scale;
  zeta_scale_[pair] = zeta_scale;
  build_model_non_rt();
}

bool Plant::set_parameter_non_rt(std::string_view name, double value, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error != nullptr) *error = std::string(name) + ": " + why;
    return false;
  };
  if (!std::isfinite(value)) return fail("value must be finite");
  auto pair_index = [&](std::string_view prefix, std::size_t& idx) {
    if (name.substr(0, prefix.size()) != prefix) return false;
    const std::string rest(name.substr(prefix.size()));
    if (rest.empty() || rest.find_first_not_of("0123456789") != std::string::npos) return false;
    idx = static_cast<std::size_t>(std::stoul(rest));
    return true;
  };
  std::size_t idx = 0;
  if (name == "ripple_scale") {
    if (value < 0) return fail("must be >= 0");
    set_ripple_scale(value);
  } else if (name == "noise_std_nm") {
    if (value < 0) return fail("must be >= 0");
    set_noise_std(value);
  } else if (name == "torque_limit_nm") {
    if (value < 0) return fail("must be >= 0");
    set_torque_limit(value);
  } else if (name == "gravity_torque_nm") {
    set_gravity_torque(value);
  } else if (name == "sensor_stuck") {
    set_sensor_stuck(value != 0.0);
  } else if (name == "sensor_spike_nm") {
    add_sensor_spike(value);
  } else if (name == "encoder_stuck") {
    set_encoder_stuck(value != 0.0);
  } else if (pair_index("resonance_scale.", idx) || pair_index("damping_scale.", idx)) {
    const bool wn = name.substr(0, 9) == "resonance";
    if (idx >= wn_scale_.size())
      return fail("no complex pole pair " + std::to_string(idx) + " (plant has " +
                  std::to_string(wn_scale_.size()) + ")");
    if (!(value > 0)) return fail("must be > 0");
    set_resonance_scale_non_rt(idx, wn ? value : wn_scale_[idx], wn ? zeta_scale_[idx] : value);
  } else {
    return fail(
        "unknown plant parameter (known: ripple_scale, noise_std_nm, torque_limit_nm, gravity_torque_nm, "
        "sensor_stuck, sensor_spike_nm, encoder_stuck, resonance_scale.<i>, damping_scale.<i>)");
  }
  return true;
}

}  // namespace hdtorque::plant
