#include "daemon/design/design_torque_controller.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <utility>

namespace hdtorque::control {

namespace {

// Discrete series connection that cancels coincident pole/zero pairs (the z = -1 roots that
// P_d^-1 and a pre-warped Q_do share), so Q_do,d · P_d^-1 stays exactly consistent with the
// discrete internal model P_d.
Zpk series_cancel(const Zpk& a, const Zpk& b) {
  Zpk r = series(a, b);
  for (std::size_t i = 0; i < r.poles.size();) {
    bool cancelled = false;
    for (std::size_t j = 0; j < r.zeros.size(); ++j) {
      if (std::abs(r.poles[i] - r.zeros[j]) < 1e-9) {
        r.zeros.erase(r.zeros.begin() + static_cast<std::ptrdiff_t>(j));
        r.poles.erase(r.poles.begin() + static_cast<std::ptrdiff_t>(i));
        cancelled = true;
        break;
      }
    }
    if (!cancelled) ++i;
  }
  return r;
}

Zpk discrete_inverse(const Zpk& d) { return Zpk{d.poles, d.zeros, 1.0 / d.gain}; }

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

struct Design {
  SosCascade model, qim_pinv, qdo_pinv, qdo;
  Afc::Tables tables;
  double qim_group_delay_s = 0.0;  // of the continuous Q_im at DC
};

// −d arg H(jω)/dω at ω = 0 of a zpk without roots at the origin: Σ Re(1/z) − Σ Re(1/p).
double dc_group_delay_s(const Zpk& h) {
  double tau = 0.0;
  for (const auto& z : h.zeros) tau += std::real(1.0 / z);
  for (const auto& p : h.poles) tau -= std::real(1.0 / p);
  return tau;
}

// Period, delays and torque limit.
void check_timing(const ControllerConfig& c) {
  const double T = c.period_s;
  if (!(T > 0.0) || !std::isfinite(T)) throw DesignError("period_s", "must be positive, got " + num(T));
  if (!(c.loop_delay_cycles >= 0.0) || c.loop_delay_cycles > 20.0)
    throw DesignError("loop_delay_cycles", "must be in [0, 20], got " + num(c.loop_delay_cycles));
  if (!(c.model_delay_cycles >= 1.0) || c.model_delay_cycles > static_cast<double>(DelayLine::kCapacity - 2))
    throw DesignError("model_delay_cycles", "must be in [1, " + std::to_string(DelayLine::kCapacity - 2) +
                                                "] (the internal model has direct feedthrough), got " +
                                                num(c.model_delay_cycles));
  if (!(c.torque_limit_nm > 0.0) || !std::isfinite(c.torque_limit_nm))
    throw DesignError("torque_limit_nm", "must be positive, got " + num(c.torque_limit_nm));
}

// The plant model in zpk form, every pole below the Nyquist frequency w_nyq.
Zpk plant_zpk(const ControllerConfig& c, double w_nyq) {
  Zpk p;
  try {
    p = to_zpk(c.plant_model);
  } catch (const DesignError& e) {
    throw DesignError("plant_model." + e.field(), e.what());
  }
  for (const auto& pole : p.poles) {
    if (std::abs(pole) >= w_nyq)
      throw DesignError("period_s", "plant_model pole at |s| = " + num(std::abs(pole)) +
                                        " rad/s is above the Nyquist frequency " + num(w_nyq) +
                                        " rad/s of period " + num(c.period_s) + " s");
  }
  return p;
}

// The input-disturbance Q_im: cancels the least damped complex pole pair of the model (the first
// resonance) through the delay D at its discrete image.
Zpk input_disturbance_qim(const ControllerConfig& c, const Zpk& p, int rdeg) {
  const double T = c.period_s;
  if (c.imc.order < rdeg + 2)
    throw DesignError("order", "the input-disturbance design needs order >= relative degree + 2 = " +
                                   std::to_string(rdeg + 2));
  // The least damped complex pole pair of the model (the first resonance).
  cplx pole{};
  double zeta = 2.0;
  for (const auto& q : p.poles) {
    if (q.imag() <= 0.0) continue;
    const double z = -q.real() / std::abs(q);
    if (z < zeta) {
      zeta = z;
      pole = q;
    }
  }
  if (zeta >= 1.0) throw DesignError("design", "the plant model has no resonance to cancel");
  const double K = 2.0 / T;
  const cplx z1 = (K + pole) / (K - pole);
  const double D = c.model_delay_cycles;
  const double nD = std::floor(D), fD = D - nD;
  const cplx delay = (1.0 - fD) * std::pow(z1, -nD) + fD * std::pow(z1, -nD - 1.0);
  return imc_filter_input_disturbance(c.imc.wc_rad_s, c.imc.order, pole, delay);
}

// The IMC filter Q_im (continuous).
Zpk design_qim(const ControllerConfig& c, const Zpk& p, int rdeg, double w_nyq) {
  if (c.imc.order < rdeg)
    throw DesignError("imc.order", "Q_im of order " + std::to_string(c.imc.order) +
                                       " makes Q_im P^-1 improper: the plant model has relative degree " +
                                       std::to_string(rdeg));
  if (!(c.imc.wc_rad_s > 0.0) || c.imc.wc_rad_s >= w_nyq)
    throw DesignError("imc.wc_rad_s", "must be in (0, Nyquist = " + num(w_nyq) + " rad/s), got " + num(c.imc.wc_rad_s));
  try {
    if (c.imc.design == ImcDesign::standard) return imc_filter(c.imc.wc_rad_s, c.imc.order);
    return input_disturbance_qim(c, p, rdeg);
  } catch (const DesignError& e) {
    throw DesignError("imc." + e.field(), e.what());
  }
}

// The DOB filter Q_do (continuous Butterworth).
Zpk design_qdo(const ControllerConfig& c, int rdeg) {
  const double T = c.period_s;
  if (c.dob.order < rdeg)
    throw DesignError("dob.order", "Q_do of order " + std::to_string(c.dob.order) +
                                       " makes Q_do P^-1 improper: the plant model has relative degree " +
                                       std::to_string(rdeg));
  const double fnyq = 0.5 / T;
  if (!(c.dob.cutoff_hz > 0.0) || c.dob.cutoff_hz >= fnyq)
    throw DesignError("dob.cutoff_hz", "cut-off " + num(c.dob.cutoff_hz) + " Hz must be below the Nyquist frequency " +
                                           num(fnyq) + " Hz of period " + num(T) + " s");
  try {
    return butterworth_lowpass(c.dob.order, 2.0 * M_PI * c.dob.cutoff_hz);
  } catch (const DesignError& e) {
    throw DesignError("dob." + e.field(), e.what());
  }
}

// Loop phases for the AFC's phase advance, tabulated on [0, w_nyq] (d.model and d.qdo designed).
void afc_tables(const ControllerConfig& c, const Zpk& p, const Zpk& qimd, double w_nyq, Design& d) {
  const double T = c.period_s;
  const std::size_t n = Afc::kPhaseTable;
  d.tables.w_max_rad_s = w_nyq;
  d.tables.dob.resize(n);
  d.tables.conventional.resize(n);
  d.tables.dob_response.resize(n);
  // The mode the switch-on must not excite (afc.h): the model's least damped pole pair, which the
  // standard IMC leaves in the disturbance response (the input-disturbance design cancels it).
  if (c.imc.design == ImcDesign::standard) {
    double zmin = 0.3;  // only a lightly damped mode rings long enough to matter
    for (const auto& q : p.poles) {
      if (q.imag() <= 0.0) continue;
      const double z = -q.real() / std::abs(q);
      if (z < zmin) {
        zmin = z;
        d.tables.mode_w_rad_s = q.imag();
        d.tables.mode_decay_per_s = -q.real();
      }
    }
  }
  const double lead = c.afc.predict_angle ? 0.0 : c.loop_delay_cycles + 0.5;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = w_nyq * static_cast<double>(i) / static_cast<double>(n - 1);
    const cplx residual = std::polar(1.0, -w * lead * T);
    const cplx gd = freq_response(d.qdo, w, T) * residual;
    const cplx s_im = 1.0 - freq_response(to_sos(qimd), w, T) * std::polar(1.0, -w * c.model_delay_cycles * T);
    const cplx gc = s_im * freq_response(d.model, w, T) * residual;
    d.tables.dob_response[i] = gd;
    d.tables.dob[i] = std::abs(gd) > 1e-12 ? std::conj(gd) / std::abs(gd) : cplx(1.0, 0.0);
    d.tables.conventional[i] = std::abs(gc) > 1e-12 ? std::conj(gc) / std::abs(gc) : cplx(1.0, 0.0);
  }
}

// The bilinear cascades of P, Q_im P^-1, Q_do, Q_do P^-1 and the AFC's tables.
void discretise_blocks(const ControllerConfig& c, const Zpk& p, const Zpk& pinv, const Zpk& qim, const Zpk& qdo_a,
                       double w_nyq, Design& d) {
  const double T = c.period_s;
  try {
    const Zpk pd = bilinear(p, T);
    const Zpk qimd = bilinear(qim, T);
    const Zpk qdod = bilinear(qdo_a, T, c.dob.prewarp ? 2.0 * M_PI * c.dob.cutoff_hz : 0.0);
    d.model = to_sos(pd);
    d.qim_pinv = to_sos(bilinear(series(qim, pinv), T));
    d.qdo = to_sos(qdod);
    d.qdo_pinv = to_sos(series_cancel(qdod, discrete_inverse(pd)));
    afc_tables(c, p, qimd, w_nyq, d);
  } catch (const DesignError& e) {
    throw DesignError(e.field() == "prewarp" ? "dob.cutoff_hz" : "period_s",
                      std::string("cannot be discretised at period ") + num(T) + " s: " + e.what());
  }
}

// The AFC's harmonics, bounds and guard.
void check_afc(const ControllerConfig& c) {
  const double T = c.period_s;
  const AfcConfig& a = c.afc;
  if (a.harmonics.size() > Afc::kMaxHarmonics)
    throw DesignError("afc.harmonics", "at most " + std::to_string(Afc::kMaxHarmonics) + " harmonics are supported");
  for (std::size_t i = 0; i < a.harmonics.size(); ++i) {
    const auto& h = a.harmonics[i];
    const std::string where = "afc.harmonics[" + std::to_string(i) + "]";
    if (h.order < 1 || h.order > 64) throw DesignError(where + ".order", "must be in [1, 64], got " + std::to_string(h.order));
    if (!(h.gain_dob >= 0.0) || !std::isfinite(h.gain_dob))
      throw DesignError(where + ".gain_dob", "must be finite and >= 0, got " + num(h.gain_dob));
    if (!(h.gain_conventional >= 0.0) || !std::isfinite(h.gain_conventional))
      throw DesignError(where + ".gain_conventional", "must be finite and >= 0, got " + num(h.gain_conventional));
    // Sanity bound only; the stability of the loop is checked by the loader (afc_stability.h).
    if (h.gain_dob * T > 1.0 || h.gain_conventional * T > 1.0)
      throw DesignError(where + (h.gain_dob * T > 1.0 ? ".gain_dob" : ".gain_conventional"),
                        "gain times period exceeds 1: the adaptation would overshoot in one step");
  }
  if (!(a.max_amplitude_nm > 0.0) || !std::isfinite(a.max_amplitude_nm))
    throw DesignError("afc.max_amplitude_nm", "must be positive, got " + num(a.max_amplitude_nm));
  if (!(a.min_speed_rad_s >= 0.0) || !std::isfinite(a.min_speed_rad_s))
    throw DesignError("afc.min_speed_rad_s", "must be >= 0, got " + num(a.min_speed_rad_s));
  if (!(a.guard.growth_ratio > 1.0)) throw DesignError("afc.guard.growth_ratio", "must be > 1");
  if (a.guard.warmup_windows < 0) throw DesignError("afc.guard.warmup_windows", "must be >= 0");
  if (!(a.guard.floor_nm >= 0.0)) throw DesignError("afc.guard.floor_nm", "must be >= 0");
  if (!(a.guard.hold_s > 0.0)) throw DesignError("afc.guard.hold_s", "must be positive");
  if (a.guard.confirm_windows < 1) throw DesignError("afc.guard.confirm_windows", "must be >= 1");
  if (!(a.guard.wander_ratio > 0.0)) throw DesignError("afc.guard.wander_ratio", "must be positive");
}

Design design(const ControllerConfig& c) {
  check_timing(c);
  const double w_nyq = M_PI / c.period_s;
  const Zpk p = plant_zpk(c, w_nyq);
  const int rdeg = relative_degree(p);
  Zpk pinv;
  try {
    pinv = inverse(p);
  } catch (const DesignError& e) {
    throw DesignError("plant_model." + e.field(), e.what());
  }
  const Zpk qim = design_qim(c, p, rdeg, w_nyq);
  const Zpk qdo_a = design_qdo(c, rdeg);
  Design d;
  d.qim_group_delay_s = dc_group_delay_s(qim);
  discretise_blocks(c, p, pinv, qim, qdo_a, w_nyq, d);
  check_afc(c);
  return d;
}

}  // namespace

ControllerDesign design_torque_controller(const ControllerConfig& cfg) {
  Design d = design(cfg);
  ControllerDesign out;
  out.config = cfg;
  out.model = d.model;
  out.qim_pinv = d.qim_pinv;
  out.qdo_pinv = d.qdo_pinv;
  out.qdo = d.qdo;
  out.afc_tables = std::move(d.tables);
  out.settle_cycles = static_cast<std::uint32_t>(std::ceil(2.0 / (cfg.dob.cutoff_hz * cfg.period_s)));
  out.reference_delay_cycles = d.qim_group_delay_s / cfg.period_s + cfg.loop_delay_cycles;
  return out;
}

void validate(const ControllerConfig& cfg) { (void)design(cfg); }

}  // namespace hdtorque::control
