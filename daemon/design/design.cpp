#include "daemon/design/design.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

namespace hdtorque::control {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kGainSafety = 1.25;  // designed gain = largest passing gain / this (≈ 2 dB)
constexpr double kGainFloor = 10.0;
constexpr double kMaxGain = 100.0;  // per harmonic (1/s)
constexpr double kMaxCancelZeta = 0.3;  // the input-disturbance IMC only for a first mode below this damping   // DOB-AFC gain below which Q_do's cut-off is lowered

std::string num(double v) {
  char b[64];
  const auto r = std::to_chars(b, b + sizeof b, v);
  return std::string(b, r.ptr);
}

std::string fixed(double v, int digits) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

std::vector<double> poly_from_roots(const std::vector<cplx>& roots) {
  std::vector<cplx> c{1.0};
  for (const auto& r : roots) {
    std::vector<cplx> n(c.size() + 1, 0.0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      n[i] += c[i];
      n[i + 1] -= c[i] * r;
    }
    c = n;
  }
  std::vector<double> out;
  for (const auto& x : c) out.push_back(x.real());
  return out;
}

// Peak over (0, Nyquist) of |G_conv| on `plant` = the input-disturbance response (1 − Q_d Δ) H / F.
double disturbance_peak(const ControllerConfig& cfg, const ContinuousTf& plant) {
  const AfcLoopModel m(cfg, AfcMode::conventional, &plant);
  double peak = 0.0;
  const int n = 3000;
  const double wn = M_PI / cfg.period_s;
  for (int i = 1; i < n; ++i) {
    const double w = wn * std::pow(1e-3, 1.0 - static_cast<double>(i) / n);
    peak = std::max(peak, std::abs(m.g_at(w)));
  }
  return peak;
}

double qim_peak(const ControllerConfig& cfg) {
  const TorqueController c(design_torque_controller(cfg));
  double peak = 0.0;
  const double wn = M_PI / cfg.period_s;
  for (int i = 1; i < 2000; ++i) {
    const double w = wn * i / 2000.0;
    peak = std::max(peak, std::abs(freq_response(c.imc_controller(), w, cfg.period_s) *
                                   freq_response(c.model(), w, cfg.period_s)));
  }
  return peak;
}

}  // namespace

ContinuousTf perturb_mode(const ContinuousTf& model, std::size_t pair, double wn_scale, double zeta_scale) {
  Zpk p = to_zpk(model);
  std::vector<std::size_t> upper;
  for (std::size_t i = 0; i < p.poles.size(); ++i)
    if (p.poles[i].imag() > 0.0) upper.push_back(i);
  std::sort(upper.begin(), upper.end(), [&](std::size_t a, std::size_t b) { return std::abs(p.poles[a]) < std::abs(p.poles[b]); });
  if (pair >= upper.size()) throw DesignError("plant_model.den", "the model has no complex pole pair " + std::to_string(pair));
  const cplx old = p.poles[upper[pair]];
  const double wn = std::abs(old), zeta = -old.real() / wn;
  const double wn2 = wn * wn_scale, z2 = std::min(zeta * zeta_scale, 0.999);
  const cplx neu(-z2 * wn2, wn2 * std::sqrt(1.0 - z2 * z2));
  std::vector<cplx> poles;
  for (std::size_t i = 0; i < p.poles.size(); ++i) {
    if (std::abs(p.poles[i] - old) < 1e-9 * wn) poles.push_back(neu);
    else if (std::abs(p.poles[i] - std::conj(old)) < 1e-9 * wn) poles.push_back(std::conj(neu));
    else poles.push_back(p.poles[i]);
  }
  ContinuousTf out;
  out.den = poly_from_roots(poles);
  const std::vector<double> n0 = poly_from_roots(p.zeros);
  const double dc_old = freq_response(p, 0.0).real();
  const double dc_new = n0.back() / out.den.back();
  for (double c : n0) out.num.push_back(c * dc_old / dc_new);
  return out;
}

double round_gain_3(double g) {
  if (!(g > 0.0)) return 0.0;
  const double k = std::floor(std::log10(g)) - 2.0;
  if (k >= 0.0) return std::floor(g / std::pow(10.0, k)) * std::pow(10.0, k);
  const double inv = std::pow(10.0, -k);  // exact for the small powers used here
  return std::floor(g * inv) / inv;
}

namespace {

// The request's period, model, delays, limit, check range and harmonics (gains 0) over the defaults.
void apply_request(ControllerConfig& c, const DesignRequest& req) {
  c.period_s = req.period_s;
  c.plant_model = req.plant;
  c.loop_delay_cycles = req.loop_delay_cycles;
  c.model_delay_cycles = std::max(1.0, req.loop_delay_cycles + 0.5);
  c.torque_limit_nm = req.torque_limit_nm;
  c.afc.check = req.check;
  c.afc.max_amplitude_nm = std::min(10.0, req.torque_limit_nm);
  c.afc.min_notch_q = req.min_notch_q;
  c.afc.harmonics.clear();
  for (int h : req.harmonics) c.afc.harmonics.push_back({h, 0.0, 0.0});
}

// Step 1: the input-disturbance IMC at 300 rad/s where it is possible and well conditioned, else
// the standard one c has (with the reason in the notes).
void choose_imc(ControllerConfig& c, const DesignRequest& req, const Zpk& pz, int rdeg, DesignProposal& prop) {
  ControllerConfig id = c;
  id.imc = ImcConfig{ImcDesign::input_disturbance, 300.0, rdeg + 2};
  ControllerConfig st = c;
  st.imc = ImcConfig{ImcDesign::standard, 300.0, rdeg + 2};
  double kappa = kInf;
  std::string why;
  bool possible = true;
  try {
    validate(id);
  } catch (const DesignError& e) {
    possible = false;
    why = e.what();
  }
  // Only a lightly damped first mode is worth cancelling (it is what rings).
  double zeta1 = 1.0;
  for (const auto& q : pz.poles)
    if (q.imag() > 0.0) zeta1 = std::min(zeta1, -q.real() / std::abs(q));
  if (possible && zeta1 >= kMaxCancelZeta) {
    possible = false;
    why = zeta1 >= 1.0 ? "the model has no resonance to cancel"
                       : "the least damped mode has zeta " + fixed(zeta1, 3) + " >= " + fixed(kMaxCancelZeta, 2);
  }
  if (possible) {
    const double qpk = qim_peak(id);
    kappa = 0.0;
    bool imc_stable = true;
    for (double ws : {0.95, 1.05, 1.0})
      for (double zs : {0.5, 2.0, 1.0}) {
        const ContinuousTf pp = perturb_mode(req.plant, 0, ws, zs);
        const AfcLoopModel lm(id, AfcMode::conventional, &pp);
        if (lm.imc_unstable_poles() != 0) imc_stable = false;
        kappa = std::max(kappa, disturbance_peak(id, pp) / disturbance_peak(st, pp));
      }
    prop.imc_conditioning = kappa;
    if (qpk > 2.0) why = "peak |Q_im| " + fixed(qpk, 2) + " > 2";
    else if (!imc_stable) why = "IMC loop unstable with the first pole moved by 5 %";
    else if (kappa > 1.0) why = "conditioning " + fixed(kappa, 2) + " > 1 (the cancellation is worse than the standard filter with the pole a few % off)";
    if (why.empty()) {
      c.imc = id.imc;
      prop.notes.push_back("imc: input_disturbance, wc 300 rad/s, order " + std::to_string(id.imc.order) +
                           ": cancels the first mode; conditioning " + fixed(kappa, 2) + " <= 1, peak |Q_im| " + fixed(qpk, 2));
    }
  } else {
    prop.imc_conditioning = kInf;
  }
  if (c.imc.design == ImcDesign::standard)
    prop.notes.push_back("imc: standard, wc 200 rad/s, order " + std::to_string(c.imc.order) +
                         " (input_disturbance not used: " + why + ")");
}


double& gain_of(AfcHarmonicConfig& h, AfcMode m) { return m == AfcMode::dob ? h.gain_dob : h.gain_conventional; }

struct PerHarmonic {
  std::vector<double> largest, gains;
  int scaled = 0;  // times the set was scaled by 0.9
};

// Per harmonic: the largest gain its own loop passes the check with (the other harmonics off),
// / kGainSafety, at most kMaxGain, rounded down to 3 significant digits; then the set is checked
// together and, while that fails, every gain is scaled by 0.9. The gains are set in cfg.
PerHarmonic per_harmonic(ControllerConfig& cfg, AfcMode m) {
  PerHarmonic r;
  for (std::size_t i = 0; i < cfg.afc.harmonics.size(); ++i) {
    ControllerConfig t = cfg;
    for (std::size_t j = 0; j < t.afc.harmonics.size(); ++j) gain_of(t.afc.harmonics[j], m) = 0.0;
    const double g = max_stable_gain(t, m, i);
    r.largest.push_back(g);
    r.gains.push_back(round_gain_3(std::min(kMaxGain, g / kGainSafety)));
  }
  auto apply = [&] {
    for (std::size_t i = 0; i < cfg.afc.harmonics.size(); ++i) gain_of(cfg.afc.harmonics[i], m) = r.gains[i];
  };
  apply();
  while (!check_afc_stability(cfg, m).ok && r.scaled < 40) {
    for (double& g : r.gains) g = round_gain_3(0.9 * g);
    ++r.scaled;
    apply();
  }
  return r;
}

double smallest(const std::vector<double>& v) {
  double m = kInf;
  for (double x : v) m = std::min(m, x);
  return v.empty() ? 0.0 : m;
}

// Steps 2 + 3: the Q_do cut-off (lowered from 180 Hz while a DOB-AFC gain would be below
// kGainFloor, down to 60 Hz) and the gains of both modes.
void choose_gains(ControllerConfig& c, DesignProposal& prop) {
  PerHarmonic pd;
  while (true) {
    pd = per_harmonic(c, AfcMode::dob);
    if (smallest(pd.gains) >= kGainFloor || c.dob.cutoff_hz <= 60.0 * 1.0001) break;
    c.dob.cutoff_hz = std::max(60.0, c.dob.cutoff_hz * 0.9);
  }
  const PerHarmonic pc = per_harmonic(c, AfcMode::conventional);
  prop.notes.push_back("dob: Butterworth order " + std::to_string(c.dob.order) + ", cut-off " + fixed(c.dob.cutoff_hz, 1) +
                       " Hz" + (c.dob.cutoff_hz < 180.0 ? " (lowered from 180 Hz: a DOB-AFC gain would be below 10)" : ""));
  for (const PerHarmonic* which : {static_cast<const PerHarmonic*>(&pd), &pc}) {
    const bool dob = which == &pd;
    for (std::size_t i = 0; i < c.afc.harmonics.size(); ++i) {
      std::string line = std::string("afc: h") + std::to_string(c.afc.harmonics[i].order) + (dob ? " gain_dob " : " gain_conventional ") +
                         fixed(which->gains[i], dob ? 1 : 2) + " (largest gain of its loop passing the check " +
                         fixed(which->largest[i], dob ? 1 : 2) + " / " + fixed(kGainSafety, 2) + ", at most " + fixed(kMaxGain, 0);
      if (which->scaled > 0) line += ", then x0.9^" + std::to_string(which->scaled) + " for the harmonics together";
      prop.notes.push_back(line + ")");
    }
  }
  const double gain_dob = smallest(pd.gains);
  if (gain_dob < kGainFloor) prop.notes.push_back("warning: the DOB-AFC gain is below 10 even at a 60 Hz cut-off: the model leaves little margin");
}

}  // namespace

DesignProposal design_controller(const DesignRequest& req) {
  DesignProposal prop;
  // A copy of the defaults: gcc 12 at -O1 with -fsanitize=undefined reports a false
  // -Wmaybe-uninitialized on a second inline default construction of ControllerConfig.
  ControllerConfig c = prop.config;
  apply_request(c, req);
  const Zpk pz = to_zpk(req.plant);
  const int rdeg = relative_degree(pz);

  // 1. IMC.
  c.imc = ImcConfig{ImcDesign::standard, 200.0, std::max(4, rdeg)};
  c.dob = DobConfig{std::max(4, rdeg), 180.0, true};
  validate(c);
  prop.notes.push_back("model: relative degree " + std::to_string(rdeg) + ", " + std::to_string(pz.poles.size()) + " poles");
  choose_imc(c, req, pz, rdeg, prop);

  // 2 + 3. Q_do cut-off and gains.
  choose_gains(c, prop);

  prop.config = c;
  prop.dob = check_afc_stability(c, AfcMode::dob);
  prop.conventional = check_afc_stability(c, AfcMode::conventional);
  return prop;
}

std::vector<std::string> config_changes(const ControllerConfig& a, const ControllerConfig& b) {
  std::vector<std::string> out;
  auto list = [](const std::vector<double>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
    return s + "]";
  };
  auto d = [&](const std::string& key, double x, double y) {
    if (x != y) out.push_back(key + ": " + num(x) + " -> " + num(y));
  };
  auto t = [&](const std::string& key, const std::string& x, const std::string& y) {
    if (x != y) out.push_back(key + ": " + x + " -> " + y);
  };
  auto bl = [](bool v) { return std::string(v ? "true" : "false"); };
  auto imc = [](ImcDesign x) { return std::string(x == ImcDesign::standard ? "standard" : "input_disturbance"); };
  t("plant_model.num", list(a.plant_model.num), list(b.plant_model.num));
  t("plant_model.den", list(a.plant_model.den), list(b.plant_model.den));
  d("loop_delay_cycles", a.loop_delay_cycles, b.loop_delay_cycles);
  d("model_delay_cycles", a.model_delay_cycles, b.model_delay_cycles);
  d("torque_limit_nm", a.torque_limit_nm, b.torque_limit_nm);
  t("imc.design", imc(a.imc.design), imc(b.imc.design));
  d("imc.wc_rad_s", a.imc.wc_rad_s, b.imc.wc_rad_s);
  d("imc.order", a.imc.order, b.imc.order);
  d("dob.order", a.dob.order, b.dob.order);
  d("dob.cutoff_hz", a.dob.cutoff_hz, b.dob.cutoff_hz);
  t("dob.prewarp", bl(a.dob.prewarp), bl(b.dob.prewarp));
  t("afc.mode", to_string(a.afc.mode), to_string(b.afc.mode));
  const std::size_t n = std::max(a.afc.harmonics.size(), b.afc.harmonics.size());
  for (std::size_t i = 0; i < n; ++i) {
    const std::string k = "afc.harmonics[" + std::to_string(i) + "]";
    if (i >= a.afc.harmonics.size()) {
      out.push_back(k + ": (none) -> order " + std::to_string(b.afc.harmonics[i].order));
      continue;
    }
    if (i >= b.afc.harmonics.size()) {
      out.push_back(k + ": order " + std::to_string(a.afc.harmonics[i].order) + " -> (none)");
      continue;
    }
    d(k + ".order", a.afc.harmonics[i].order, b.afc.harmonics[i].order);
    d(k + ".gain_dob", a.afc.harmonics[i].gain_dob, b.afc.harmonics[i].gain_dob);
    d(k + ".gain_conventional", a.afc.harmonics[i].gain_conventional, b.afc.harmonics[i].gain_conventional);
  }
  t("afc.phase_advance", bl(a.afc.phase_advance), bl(b.afc.phase_advance));
  t("afc.predict_angle", bl(a.afc.predict_angle), bl(b.afc.predict_angle));
  d("afc.max_amplitude_nm", a.afc.max_amplitude_nm, b.afc.max_amplitude_nm);
  d("afc.min_speed_rad_s", a.afc.min_speed_rad_s, b.afc.min_speed_rad_s);
  d("afc.min_notch_q", a.afc.min_notch_q, b.afc.min_notch_q);
  d("afc.check.speed_min_rps", a.afc.check.speed_min_rps, b.afc.check.speed_min_rps);
  d("afc.check.speed_max_rps", a.afc.check.speed_max_rps, b.afc.check.speed_max_rps);
  d("afc.check.speeds", a.afc.check.speeds, b.afc.check.speeds);
  d("afc.check.min_phase_margin_deg", a.afc.check.min_phase_margin_deg, b.afc.check.min_phase_margin_deg);
  d("afc.check.max_sensitivity_db", a.afc.check.max_sensitivity_db, b.afc.check.max_sensitivity_db);
  return out;
}

std::string controller_yaml(const DesignProposal& p, int indent) {
  const ControllerConfig& c = p.config;
  const std::string i0(static_cast<std::size_t>(std::max(indent, 0)), ' ');
  const std::string i1 = i0 + "  ", i2 = i1 + "  ", i3 = i2 + "  ";
  auto list = [](const std::vector<double>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
    return s + "]";
  };
  std::ostringstream os;
  os << i0 << "controller:\n";
  os << i1 << "plant_model: {num: " << list(c.plant_model.num) << ", den: " << list(c.plant_model.den) << "}\n";
  os << i1 << "loop_delay_cycles: " << num(c.loop_delay_cycles) << "\n";
  os << i1 << "model_delay_cycles: " << num(c.model_delay_cycles) << "\n";
  os << i1 << "torque_limit_nm: " << num(c.torque_limit_nm) << "\n";
  os << i1 << "imc: {design: " << (c.imc.design == ImcDesign::standard ? "standard" : "input_disturbance")
     << ", wc_rad_s: " << num(c.imc.wc_rad_s) << ", order: " << c.imc.order << "}\n";
  os << i1 << "dob: {order: " << c.dob.order << ", cutoff_hz: " << num(c.dob.cutoff_hz)
     << ", prewarp: " << (c.dob.prewarp ? "true" : "false") << "}\n";
  os << i1 << "afc:\n";
  os << i2 << "mode: " << to_string(c.afc.mode) << "\n";
  os << i2 << "harmonics:\n";
  for (const auto& h : c.afc.harmonics)
    os << i3 << "- {order: " << h.order << ", gain_dob: " << num(h.gain_dob) << ", gain_conventional: "
       << num(h.gain_conventional) << "}\n";
  os << i2 << "phase_advance: " << (c.afc.phase_advance ? "true" : "false") << "\n";
  os << i2 << "predict_angle: " << (c.afc.predict_angle ? "true" : "false") << "\n";
  os << i2 << "max_amplitude_nm: " << num(c.afc.max_amplitude_nm) << "\n";
  os << i2 << "min_speed_rad_s: " << num(c.afc.min_speed_rad_s) << "\n";
  if (c.afc.min_notch_q > 0.0) os << i2 << "min_notch_q: " << num(c.afc.min_notch_q) << "\n";
  os << i2 << "check: {speed_min_rps: " << num(c.afc.check.speed_min_rps) << ", speed_max_rps: "
     << num(c.afc.check.speed_max_rps) << ", speeds: " << c.afc.check.speeds
     << ", min_phase_margin_deg: " << num(c.afc.check.min_phase_margin_deg)
     << ", max_sensitivity_db: " << num(c.afc.check.max_sensitivity_db) << "}\n";
  return os.str();
}

}  // namespace hdtorque::control
