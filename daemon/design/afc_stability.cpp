#include "daemon/design/afc_stability.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>

namespace hdtorque::control {

namespace {

constexpr double kRho = 1.0 + 1e-8;  // radius of the winding-number contour
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kLowSpeeds = 4;        // speeds checked below check.speed_min_rps, down to min_speed_rad_s

// Fixed-point with `digits` decimals ("%.<digits>f").
std::string fmt(int digits, double v) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

}  // namespace

// ---- AfcLoopModel ----------------------------------------------------------------------------

AfcLoopModel::AfcLoopModel(const ControllerConfig& cfg, AfcMode mode, const ContinuousTf* true_plant)
    : cfg_(cfg), mode_(mode), T_(cfg.period_s), ctl_(design_torque_controller([&] {
        ControllerConfig c = cfg;
        c.afc.mode = mode;
        return c;
      }())) {
  const ContinuousTf& tp = true_plant ? *true_plant : cfg.plant_model;
  Zpk p;
  try {
    p = to_zpk(tp);
  } catch (const DesignError& e) {
    throw DesignError("plant_model." + e.field(), std::string("true plant: ") + e.what());
  }
  const std::size_t n = p.poles.size();
  if (n == 0) throw DesignError("plant_model.den", "the plant has no poles");
  // Repeated poles: separated by a relative 1e-5 (residues then cancel to ~1e-11 of the response).
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (std::abs(p.poles[i] - p.poles[j]) < 1e-6 * std::max(1.0, std::abs(p.poles[i])))
        p.poles[i] *= 1.0 + 1e-5 * static_cast<double>(i + 1);
  for (std::size_t i = 0; i < n; ++i) {
    const cplx pi = p.poles[i];
    cplx num = p.gain;
    for (const auto& z : p.zeros) num *= pi - z;
    cplx den = 1.0;
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      den *= pi - p.poles[j];
    }
    const cplx r = num / den;
    const cplx e = std::exp(pi * T_);
    zoh_poles_.push_back(e);
    zoh_coef_.push_back(r * (e - 1.0) / pi);
  }
  zoh_direct_ = p.zeros.size() == n ? p.gain : 0.0;
}

void AfcLoopModel::f_and_n_g(cplx z, cplx& f_out, cplx& n_out) const {
  const cplx zi = 1.0 / z;
  const double D = cfg_.model_delay_cycles;
  const double nD = std::floor(D), fD = D - nD;
  auto ipow = [](cplx x, double e) {
    cplx r = 1.0;
    for (int i = 0; i < static_cast<int>(e); ++i) r *= x;
    return r;
  };
  const cplx zn = ipow(zi, nD);
  const cplx delta = (1.0 - fD) * zn + fD * zn * zi;
  cplx pz = zoh_direct_ * zi;
  for (std::size_t i = 0; i < zoh_poles_.size(); ++i) pz += zoh_coef_[i] / (z - zoh_poles_[i]);
  const double L = cfg_.loop_delay_cycles;
  const cplx h = (L == std::floor(L) ? ipow(zi, L) : std::pow(z, -L)) * pz;
  const cplx cq = sos_response_at(ctl_.imc_controller(), zi);
  const cplx s_im = 1.0 - cq * sos_response_at(ctl_.model(), zi) * delta;  // 1 − Q_d Δ
  f_out = s_im + cq * h;
  if (mode_ == AfcMode::conventional) n_out = h * s_im;
  else n_out = h * (sos_response_at(ctl_.dob_inverse(), zi) * s_im + sos_response_at(ctl_.dob_filter(), zi) * delta * cq);
}

cplx AfcLoopModel::f(cplx z) const {
  cplx fv, nv;
  f_and_n_g(z, fv, nv);
  return fv;
}

cplx AfcLoopModel::n_g(cplx z) const {
  cplx fv, nv;
  f_and_n_g(z, fv, nv);
  return nv;
}

cplx AfcLoopModel::g(cplx z) const { return n_g(z) / f(z); }
cplx AfcLoopModel::g_at(double w) const { return g(std::polar(1.0, w * T_)); }

double AfcLoopModel::phase_advance_rad(double w0) const { return ctl_.afc().phase_advance_rad(w0); }

cplx AfcLoopModel::resonator(int order, double gain, double omega_m, cplx z) const {
  const double w0 = static_cast<double>(order) * omega_m;
  const double lead = cfg_.afc.predict_angle ? cfg_.loop_delay_cycles + 0.5 : 0.0;
  const cplx c = std::polar(1.0, phase_advance_rad(w0) + w0 * lead * T_);
  const cplx a = std::polar(1.0, -w0 * T_);
  const cplx za = z * a, zb = z * std::conj(a);
  return 0.5 * gain * T_ * (c * za / (za - 1.0) + std::conj(c) * zb / (zb - 1.0));
}

int AfcLoopModel::imc_unstable_poles() const {
  // Winding of F over |z| = ρ (F's poles are those of stable blocks: all inside).
  const int n = 20000;
  double phase = 0.0;
  cplx prev = f(cplx(kRho, 0.0));
  for (int k = 1; k <= n; ++k) {
    const cplx cur = f(std::polar(kRho, M_PI * k / n));
    phase += std::arg(cur / prev);
    prev = cur;
  }
  return static_cast<int>(-std::lround(phase / M_PI));
}

// ---- the check ---------------------------------------------------------------------------------

namespace {

struct Harm {
  int order;
  double gain;
};

// Per speed: the frequency grid with F and N_G precomputed (independent of the gains).
struct SpeedGrid {
  double omega_m = 0.0;
  std::vector<cplx> c, a;         // per harmonic (config index): c = R e^{j w0 p T}, a = e^{-j w0 T}
  std::vector<std::size_t> idx;   // harmonics whose pole is below Nyquist (adapt at this speed)
  std::vector<double> w;          // unit-circle grid on [0, Nyquist]
  std::vector<cplx> f_u, n_u;     // on z = e^{jwT}
};

class Checker {
 public:
  Checker(const ControllerConfig& cfg, AfcMode mode, const ContinuousTf* tp)
      : cfg_(cfg), mode_(mode), model_(cfg, mode, tp) {
    const AfcCheckConfig& ck = cfg.afc.check;
    const double T = cfg.period_s, wn = M_PI / T;
    const int ns = std::max(1, ck.speeds);
    std::vector<double> speeds;
    // The AFC adapts from min_speed_rad_s on: below speed_min_rps the check adds kLowSpeeds speeds,
    // log-spaced from there (the margins are nearly flat at low speed).
    const double lowest_rps = cfg.afc.min_speed_rad_s / (2.0 * M_PI) * (1.0 + 1e-9);
    if (lowest_rps < ck.speed_min_rps)
      for (int s = 0; s < kLowSpeeds; ++s)
        speeds.push_back(lowest_rps * std::pow(ck.speed_min_rps / lowest_rps, static_cast<double>(s) / kLowSpeeds));
    for (int s = 0; s < ns; ++s) {
      const double frac = ns == 1 ? 0.0 : static_cast<double>(s) / static_cast<double>(ns - 1);
      speeds.push_back(ck.speed_min_rps * std::pow(ck.speed_max_rps / ck.speed_min_rps, frac));
    }
    for (const double rps : speeds) {
      SpeedGrid g;
      g.omega_m = 2.0 * M_PI * rps;
      for (const auto& h : cfg.afc.harmonics) {
        // The resonator at unit gain: C_h(z) / g = (T/2) [c z a / (z a − 1) + c* z a* / (z a* − 1)].
        const double w0 = h.order * g.omega_m;
        const double lead = cfg.afc.predict_angle ? cfg.loop_delay_cycles + 0.5 : 0.0;
        g.c.push_back(std::polar(1.0, model_.phase_advance_rad(w0) + w0 * lead * T));
        g.a.push_back(std::polar(1.0, -w0 * T));
      }
      std::vector<double> poles;
      if (g.omega_m >= cfg.afc.min_speed_rad_s) {
        for (std::size_t i = 0; i < cfg.afc.harmonics.size(); ++i) {
          const double w0 = cfg.afc.harmonics[i].order * g.omega_m;
          if (w0 < wn) {
            g.idx.push_back(i);
            poles.push_back(w0);
          }
        }
      }
      constexpr int kUniform = 800;
      for (int i = 0; i <= kUniform; ++i) g.w.push_back(wn * i / kUniform);
      for (double p : poles) {
        for (int k = 0; k <= 180; ++k) {
          const double d = wn * std::pow(10.0, -k / 18.0);
          if (p + d < wn) g.w.push_back(p + d);
          if (p - d > 0.0) g.w.push_back(p - d);
        }
      }
      std::sort(g.w.begin(), g.w.end());
      g.w.erase(std::unique(g.w.begin(), g.w.end()), g.w.end());
      for (double w : g.w) {
        // F and N_G have no pole near the unit circle: their values on |z| = ρ equal those on
        // |z| = 1 to O(ρ − 1); only the resonators are evaluated on both contours.
        const cplx zu = std::polar(1.0, w * T);
        cplx fv, nv;
        model_.f_and_n_g(zu, fv, nv);
        g.f_u.push_back(fv);
        g.n_u.push_back(nv);
      }
      grids_.push_back(std::move(g));
    }
  }

  AfcStabilityReport run(const std::vector<double>& gains) const {
    AfcStabilityReport rep;
    rep.mode = mode_;
    rep.min_phase_margin_deg = cfg_.afc.check.min_phase_margin_deg;
    rep.max_sensitivity_db = cfg_.afc.check.max_sensitivity_db;
    rep.worst_margin_deg = kInf;
    for (const SpeedGrid& g : grids_) run_speed(g, gains, rep);
    // The worst row: the smallest relative slack to the two bounds (unstable rows first).
    const AfcCheckConfig& ck = cfg_.afc.check;
    auto slack = [&](const AfcMarginRow& r) {
      if (!r.stable) return -1e9 + r.phase_margin_deg;
      const double a = (r.phase_margin_deg - ck.min_phase_margin_deg) / std::max(ck.min_phase_margin_deg, 1.0);
      const double b = (ck.max_sensitivity_db - r.sensitivity_db) / std::max(ck.max_sensitivity_db, 1.0);
      return std::min(a, b);
    };
    const AfcMarginRow* w = nullptr;
    for (const auto& r : rep.rows)
      if (!w || slack(r) < slack(*w)) w = &r;
    if (w) {
      rep.worst_margin_deg = w->phase_margin_deg;
      rep.worst_order = w->order;
      rep.worst_speed_rps = w->speed_rps;
      rep.worst_unstable = !w->stable;
      rep.worst_sensitivity_db = w->sensitivity_db;
    }
    return rep;
  }

 private:
  cplx sum_c(const SpeedGrid& g, const std::vector<double>& gains, cplx z) const {
    cplx s = 0.0;
    for (std::size_t i : g.idx) {
      if (!(gains[i] > 0.0)) continue;
      const cplx za = z * g.a[i], zb = z * std::conj(g.a[i]);
      s += gains[i] * (g.c[i] * za / (za - 1.0) + std::conj(g.c[i]) * zb / (zb - 1.0));
    }
    return 0.5 * cfg_.period_s * s;
  }
  cplx loop_u(const SpeedGrid& g, const std::vector<double>& gains, double w) const {
    const cplx z = std::polar(1.0, w * cfg_.period_s);
    cplx fv, nv;
    model_.f_and_n_g(z, fv, nv);
    return nv * sum_c(g, gains, z) / fv;
  }
  cplx q_r(const SpeedGrid& g, const std::vector<double>& gains, double w) const {
    const cplx z = std::polar(kRho, w * cfg_.period_s);
    cplx fv, nv;
    model_.f_and_n_g(z, fv, nv);
    return fv + nv * sum_c(g, gains, z);
  }

  // Phase change of q_r over [w0, w1], subdividing where a step turns by more than 0.5 rad.
  double arc(const SpeedGrid& g, const std::vector<double>& gains, double w0, cplx q0, double w1, cplx q1,
             int depth) const {
    const double d = std::arg(q1 / q0);
    if (std::abs(d) < 0.5 || depth > 40) return d;
    const double wm = 0.5 * (w0 + w1);
    const cplx qm = q_r(g, gains, wm);
    return arc(g, gains, w0, q0, wm, qm, depth + 1) + arc(g, gains, wm, qm, w1, q1, depth + 1);
  }

  // Closed-loop stability at this speed: the winding number of F + N_G ΣC over the ρ circle is 0.
  bool stable_at(const SpeedGrid& g, const std::vector<double>& gains) const {
    const double T = cfg_.period_s;
    const std::size_t n = g.w.size();
    // Winding number of F + N_G ΣC over the ρ circle (twice the half circle, real symmetry).
    std::vector<cplx> q(n);
    for (std::size_t k = 0; k < n; ++k) {
      const cplx zr = std::polar(kRho, g.w[k] * T);
      q[k] = g.f_u[k] + g.n_u[k] * sum_c(g, gains, zr);
    }
    double phase = 0.0;
    for (std::size_t k = 0; k + 1 < n; ++k) phase += arc(g, gains, g.w[k], q[k], g.w[k + 1], q[k + 1], 0);
    const long winding = std::lround(phase / M_PI);
    return winding == 0;
  }

  // Phase margin (gain crossovers) and gain margin (phase crossovers) of L over the segment [lo, hi].
  void margins(const SpeedGrid& g, const std::vector<double>& gains, const std::vector<cplx>& L, double lo, double hi,
               double& pm, double& gm) const {
    const std::size_t n = g.w.size();
    for (std::size_t k = 0; k + 1 < n; ++k) {
      if (g.w[k] < lo || g.w[k + 1] > hi) continue;
      const double m0 = std::abs(L[k]) - 1.0, m1 = std::abs(L[k + 1]) - 1.0;

      if ((m0 > 0.0) != (m1 > 0.0)) {  // gain crossover: refine by bisection
        double wa = g.w[k], wb = g.w[k + 1];
        for (int it = 0; it < 28; ++it) {
          const double wm = 0.5 * (wa + wb);
          if ((std::abs(loop_u(g, gains, wm)) - 1.0 > 0.0) == (m0 > 0.0)) wa = wm; else wb = wm;
        }
        const cplx lc = loop_u(g, gains, 0.5 * (wa + wb));
        pm = std::min(pm, 180.0 - std::abs(std::arg(lc)) * 180.0 / M_PI);
      }
      // Phase crossover: L crosses the negative real axis (refined by bisection on Im L).
      if ((L[k].imag() > 0.0) != (L[k + 1].imag() > 0.0) && (L[k].real() < 0.0 || L[k + 1].real() < 0.0)) {
        double wa = g.w[k], wb = g.w[k + 1];
        const bool pos0 = L[k].imag() > 0.0;
        for (int it = 0; it < 28; ++it) {
          const double wm = 0.5 * (wa + wb);
          if ((loop_u(g, gains, wm).imag() > 0.0) == pos0) wa = wm; else wb = wm;
        }
        const cplx lc = loop_u(g, gains, 0.5 * (wa + wb));
        if (lc.real() < 0.0 && std::abs(lc) < 1.0) gm = std::min(gm, -20.0 * std::log10(std::abs(lc)));
      }
    }
    // L is real at ω = 0 and at Nyquist: a phase crossover when negative there.
    for (std::size_t k : {std::size_t{0}, n - 1})
      if (g.w[k] >= lo && g.w[k] <= hi && L[k].real() < 0.0 && std::abs(L[k]) < 1.0)
        gm = std::min(gm, -20.0 * std::log10(std::abs(L[k])));
  }

  // The minimum of |1 + L| over the segment [lo, hi] (1 / the sensitivity peak).
  double sensitivity_min(const SpeedGrid& g, const std::vector<double>& gains, const std::vector<cplx>& L, double lo,
                         double hi) const {
    const std::size_t n = g.w.size();
    // Sensitivity peak max |1/(1 + L)| over the segment: the grid minimum of |1 + L|, refined
    // by golden-section search between its neighbours. L(0) is real: ω = 0 belongs to the first segment.
    double mmin = kInf;
    std::size_t kmin = n;
    for (std::size_t k = 0; k < n; ++k) {
      if (g.w[k] < lo || g.w[k] > hi) continue;
      const double d = std::abs(1.0 + L[k]);
      if (d < mmin) {
        mmin = d;
        kmin = k;
      }
    }
    if (kmin < n) {
      double wa = kmin > 0 ? std::max(lo, g.w[kmin - 1]) : g.w[kmin];
      double wb = kmin + 1 < n ? std::min(hi, g.w[kmin + 1]) : g.w[kmin];
      const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
      for (int it = 0; it < 30 && wb - wa > 1e-9; ++it) {
        const double x1 = wb - phi * (wb - wa), x2 = wa + phi * (wb - wa);
        const double d1 = std::abs(1.0 + loop_u(g, gains, x1)), d2 = std::abs(1.0 + loop_u(g, gains, x2));
        mmin = std::min(mmin, std::min(d1, d2));
        if (d1 < d2) wb = x2; else wa = x1;
      }
    }
    return mmin;
  }

  void run_speed(const SpeedGrid& g, const std::vector<double>& gains_in, AfcStabilityReport& rep) const {
    const double T = cfg_.period_s;
    // afc.min_notch_q: the adaptation uses at most h ωm / Q at this speed (afc.h).
    std::vector<double> gains = gains_in;
    if (cfg_.afc.min_notch_q > 0.0)
      for (std::size_t i = 0; i < gains.size() && i < cfg_.afc.harmonics.size(); ++i)
        gains[i] = std::min(gains[i], cfg_.afc.harmonics[i].order * g.omega_m / cfg_.afc.min_notch_q);
    const std::size_t n = g.w.size();
    // Active harmonics at this speed, sorted by pole frequency.
    std::vector<std::pair<double, std::size_t>> act;
    for (std::size_t i : g.idx)
      if (gains[i] > 0.0) act.emplace_back(cfg_.afc.harmonics[i].order * g.omega_m, i);
    std::sort(act.begin(), act.end());
    const bool stable = stable_at(g, gains);
    const double rps = g.omega_m / (2.0 * M_PI);
    if (act.empty()) {
      if (!stable) {  // the IMC loop itself is unstable on this plant
        for (std::size_t i = 0; i < cfg_.afc.harmonics.size(); ++i) {
          AfcMarginRow r{cfg_.afc.harmonics[i].order, rps, cfg_.afc.harmonics[i].order * rps, 0.0, 0.0, false, false, kInf};
          add(rep, r, true);
        }
      }
      return;
    }

    // L on the unit circle.
    std::vector<cplx> L(n);
    for (std::size_t k = 0; k < n; ++k) {
      const cplx zu = std::polar(1.0, g.w[k] * T);
      L[k] = g.n_u[k] * sum_c(g, gains, zu) / g.f_u[k];
    }
    std::vector<AfcMarginRow> rows;
    for (std::size_t a = 0; a < act.size(); ++a) {
      const double p = act[a].first;
      const double lo = a == 0 ? 0.0 : 0.5 * (act[a - 1].first + p);
      const double hi = a + 1 == act.size() ? M_PI / T : 0.5 * (act[a + 1].first + p);
      double pm = kInf, gm = kInf;
      margins(g, gains, L, lo, hi, pm, gm);
      const double mmin = sensitivity_min(g, gains, L, lo, hi);
      const double sens_db = mmin > 0.0 ? -20.0 * std::log10(mmin) : kInf;
      const auto& hc = cfg_.afc.harmonics[act[a].second];
      const AfcCheckConfig& ck = cfg_.afc.check;
      AfcMarginRow r{hc.order, rps, hc.order * rps, pm, gm,
                     stable && pm >= ck.min_phase_margin_deg && sens_db <= ck.max_sensitivity_db, stable, sens_db};
      rows.push_back(r);
    }
    if (!stable) {
      auto w = std::min_element(rows.begin(), rows.end(),
                                [](const AfcMarginRow& x, const AfcMarginRow& y) { return x.phase_margin_deg < y.phase_margin_deg; });
      // Unstable: the crossover nearest to −1 has passed it; report its margin as negative.
      if (std::isfinite(w->phase_margin_deg)) w->phase_margin_deg = -w->phase_margin_deg;
      else w->phase_margin_deg = 0.0;
      for (auto& r : rows) r.ok = false;
    }
    // Report in config order.
    std::sort(rows.begin(), rows.end(), [&](const AfcMarginRow& x, const AfcMarginRow& y) {
      auto pos = [&](int o) {
        for (std::size_t i = 0; i < cfg_.afc.harmonics.size(); ++i)
          if (cfg_.afc.harmonics[i].order == o) return i;
        return std::size_t{0};
      };
      return pos(x.order) < pos(y.order);
    });
    for (const auto& r : rows) add(rep, r, !stable);
  }

  static void add(AfcStabilityReport& rep, AfcMarginRow r, bool unstable) {
    r.stable = !unstable;
    if (!r.ok) rep.ok = false;
    rep.rows.push_back(r);
  }

  ControllerConfig cfg_;
  AfcMode mode_;
  AfcLoopModel model_;
  std::vector<SpeedGrid> grids_;
};

std::vector<double> mode_gains(const ControllerConfig& cfg, AfcMode mode) {
  std::vector<double> g;
  for (const auto& h : cfg.afc.harmonics)
    g.push_back(mode == AfcMode::dob ? h.gain_dob : mode == AfcMode::conventional ? h.gain_conventional : 0.0);
  return g;
}

}  // namespace

std::string AfcStabilityReport::describe() const {
  std::ostringstream os;
  const std::string bound =
      "(needs >= " + fmt(0, min_phase_margin_deg) + "\u00b0, sensitivity peak <= " + fmt(1, max_sensitivity_db) + " dB)";
  if (rows.empty()) {
    os << "AFC loop (" << to_string(mode) << ") not active over the checked speed range";
    return os.str();
  }
  const std::string pm = std::isfinite(worst_margin_deg) ? fmt(1, worst_margin_deg) + "\u00b0" : "none";
  if (ok) {
    os << "AFC loop (" << to_string(mode) << ") stable, tightest at harmonic " << worst_order << ", "
       << fmt(1, worst_speed_rps) << " rps: phase margin " << pm << ", sensitivity peak "
       << (std::isfinite(worst_sensitivity_db) ? fmt(1, worst_sensitivity_db) + " dB" : std::string("inf")) << " " << bound;
  } else {
    os << (worst_unstable ? "AFC loop unstable" : "AFC loop margins too small") << " at harmonic " << worst_order
       << ", " << fmt(1, worst_speed_rps) << " rps: phase margin " << pm << ", sensitivity peak "
       << (std::isfinite(worst_sensitivity_db) ? fmt(1, worst_sensitivity_db) + " dB" : std::string("inf")) << " " << bound;
  }
  return os.str();
}

std::string margin_summary(const AfcStabilityReport& r) {
  std::ostringstream os;
  std::vector<int> orders;
  for (const auto& row : r.rows)
    if (std::find(orders.begin(), orders.end(), row.order) == orders.end()) orders.push_back(row.order);
  auto deg = [](double v) { return std::isfinite(v) ? fmt(1, v) + "\u00b0" : std::string("inf"); };
  auto db = [](double v) { return std::isfinite(v) ? fmt(1, v) + " dB" : std::string("inf"); };
  for (int o : orders) {
    const AfcMarginRow *pm = nullptr, *sm = nullptr, *gm = nullptr;
    bool ok = true, stable = true;
    for (const auto& row : r.rows) {
      if (row.order != o) continue;
      ok = ok && row.ok;
      stable = stable && row.stable;
      if (!pm || row.phase_margin_deg < pm->phase_margin_deg) pm = &row;
      if (!sm || row.sensitivity_db > sm->sensitivity_db) sm = &row;
      if (!gm || row.gain_margin_db < gm->gain_margin_db) gm = &row;
    }
    os << "  h" << o << ": phase margin " << deg(pm->phase_margin_deg) << " at " << fmt(1, pm->speed_rps)
       << " rps, sensitivity peak " << db(sm->sensitivity_db) << " at " << fmt(1, sm->speed_rps)
       << " rps, gain margin " << db(gm->gain_margin_db) << " at " << fmt(1, gm->speed_rps) << " rps"
       << (stable ? "" : ", UNSTABLE") << (ok ? "  ok" : "  FAILS") << "\n";
  }
  return os.str();
}

AfcStabilityReport check_afc_stability(const ControllerConfig& cfg, AfcMode mode, const ContinuousTf* true_plant) {
  if (mode == AfcMode::off) {
    AfcStabilityReport r;
    r.mode = mode;
    r.min_phase_margin_deg = cfg.afc.check.min_phase_margin_deg;
    return r;
  }
  // Memo of recent results (the loader checks the same configuration again and again).
  std::ostringstream key;
  key << std::hexfloat << static_cast<int>(mode) << '|' << cfg.period_s << '|' << cfg.loop_delay_cycles << '|'
      << cfg.model_delay_cycles << '|' << static_cast<int>(cfg.imc.design) << cfg.imc.wc_rad_s << ',' << cfg.imc.order
      << '|' << cfg.dob.order << ',' << cfg.dob.cutoff_hz << ',' << cfg.dob.prewarp << '|' << cfg.afc.phase_advance
      << cfg.afc.predict_angle << ',' << cfg.afc.min_speed_rad_s << ',' << cfg.afc.min_notch_q << '|'
      << cfg.afc.check.speed_min_rps << ','
      << cfg.afc.check.speed_max_rps << ',' << cfg.afc.check.speeds << ',' << cfg.afc.check.min_phase_margin_deg << ','
      << cfg.afc.check.max_sensitivity_db << '|';
  for (const auto& h : cfg.afc.harmonics) key << h.order << ',' << h.gain_dob << ',' << h.gain_conventional << ';';
  for (const ContinuousTf* tf : {&cfg.plant_model, true_plant}) {
    key << '|';
    if (!tf) continue;
    for (double v : tf->num) key << v << ',';
    key << '/';
    for (double v : tf->den) key << v << ',';
  }
  static std::mutex mu;
  static std::vector<std::pair<std::string, AfcStabilityReport>> memo;
  {
    const std::lock_guard<std::mutex> lock(mu);
    for (const auto& e : memo)
      if (e.first == key.str()) return e.second;
  }
  const Checker c(cfg, mode, true_plant);
  AfcStabilityReport r = c.run(mode_gains(cfg, mode));
  const std::lock_guard<std::mutex> lock(mu);
  if (memo.size() >= 32) memo.erase(memo.begin());
  memo.emplace_back(key.str(), r);
  return r;
}

double max_stable_gain(const ControllerConfig& cfg, AfcMode mode, std::size_t harmonic_index,
                       const ContinuousTf* true_plant) {
  if (mode == AfcMode::off || harmonic_index >= cfg.afc.harmonics.size()) return 0.0;
  const Checker c(cfg, mode, true_plant);
  std::vector<double> g = mode_gains(cfg, mode);
  auto passes = [&](double x) {
    g[harmonic_index] = x;
    return c.run(g).ok;
  };
  if (!passes(0.0)) return 0.0;
  double hi = 1.0 / cfg.period_s;
  if (passes(hi)) return hi;
  double lo = 0.0;
  // Geometric bisection once lo > 0 (relative tolerance), linear before.
  while (hi - lo > 0.01 * std::max(lo, 1e-6 * hi)) {
    const double mid = lo > 0.0 ? std::sqrt(lo * hi) : 0.5 * hi;
    if (lo == 0.0 && hi < 1e-6 / cfg.period_s) break;
    if (passes(mid)) lo = mid; else hi = mid;
  }
  return lo;
}

}  // namespace hdtorque::control
