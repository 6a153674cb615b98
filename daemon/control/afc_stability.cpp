#include "daemon/control/afc_stability.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace hdtorque::control {

namespace {

constexpr double kRho = 1.0 + 1e-8;  // radius of the winding-number contour
constexpr double kInf = std::numeric_limits<double>::infinity();

cplx eval_sos(const SosCascade& c, cplx zi) {
  const cplx zi2 = zi * zi;
  cplx acc = 1.0;
  for (std::size_t i = 0; i < c.count; ++i) {
    const Biquad& q = c.sections[i];
    acc *= (q.b0 + q.b1 * zi + q.b2 * zi2) / (1.0 + q.a1 * zi + q.a2 * zi2);
  }
  return acc;
}

double wrap_pi(double a) {
  while (a > M_PI) a -= 2.0 * M_PI;
  while (a <= -M_PI) a += 2.0 * M_PI;
  return a;
}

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
    : cfg_(cfg), mode_(mode), T_(cfg.period_s), ctl_([&] {
        ControllerConfig c = cfg;
        c.afc.mode = mode;
        return c;
      }()) {
  const ContinuousTf& tp = true_plant ? *true_plant : cfg.plant_model;
  Zpk p;
  try {
    p = to_zpk(tp);
  } catch (const DesignError& e) {
    throw DesignError("plant_model." + e.field(), std::string("true plant: ") + e.what());
  }
  const std::size_t n = p.poles.size();
  if (n == 0) throw DesignError("plant_model.den", "the plant has no poles");
  for (std::size_t i = 0; i < n; ++i) {
    const cplx pi = p.poles[i];
    cplx num = p.gain;
    for (const auto& z : p.zeros) num *= pi - z;
    cplx den = 1.0;
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      if (std::abs(pi - p.poles[j]) < 1e-7 * std::max(1.0, std::abs(pi)))
        throw DesignError("plant_model.den", "repeated poles are not supported by the AFC stability check");
      den *= pi - p.poles[j];
    }
    const cplx r = num / den;
    const cplx e = std::exp(pi * T_);
    zoh_poles_.push_back(e);
    zoh_coef_.push_back(r * (e - 1.0) / pi);
  }
  zoh_direct_ = p.zeros.size() == n ? p.gain : 0.0;
}

cplx AfcLoopModel::f(cplx z) const {
  const cplx zi = 1.0 / z;
  const double D = cfg_.model_delay_cycles;
  const double nD = std::floor(D), fD = D - nD;
  const cplx delta = (1.0 - fD) * std::pow(zi, nD) + fD * std::pow(zi, nD + 1.0);
  cplx pz = zoh_direct_ * zi;
  for (std::size_t i = 0; i < zoh_poles_.size(); ++i) pz += zoh_coef_[i] / (z - zoh_poles_[i]);
  const cplx h = std::pow(z, -cfg_.loop_delay_cycles) * pz;
  const cplx cq = eval_sos(ctl_.imc_controller(), zi);
  const cplx qd = cq * eval_sos(ctl_.model(), zi);
  return 1.0 - qd * delta + cq * h;
}

cplx AfcLoopModel::n_g(cplx z) const {
  const cplx zi = 1.0 / z;
  const double D = cfg_.model_delay_cycles;
  const double nD = std::floor(D), fD = D - nD;
  const cplx delta = (1.0 - fD) * std::pow(zi, nD) + fD * std::pow(zi, nD + 1.0);
  cplx pz = zoh_direct_ * zi;
  for (std::size_t i = 0; i < zoh_poles_.size(); ++i) pz += zoh_coef_[i] / (z - zoh_poles_[i]);
  const cplx h = std::pow(z, -cfg_.loop_delay_cycles) * pz;
  const cplx cq = eval_sos(ctl_.imc_controller(), zi);
  const cplx qd = cq * eval_sos(ctl_.model(), zi);
  if (mode_ == AfcMode::conventional) return h * (1.0 - qd * delta);
  return h * (eval_sos(ctl_.dob_inverse(), zi) * (1.0 - qd * delta) + eval_sos(ctl_.dob_filter(), zi) * delta * cq);
}

cplx AfcLoopModel::g(cplx z) const { return n_g(z) / f(z); }
cplx AfcLoopModel::g_at(double w) const { return g(std::polar(1.0, w * T_)); }

cplx AfcLoopModel::resonator(int order, double gain, double omega_m, cplx z) const {
  const double w0 = static_cast<double>(order) * omega_m;
  const double lead = cfg_.afc.predict_angle ? cfg_.loop_delay_cycles + 0.5 : 0.0;
  const cplx c = std::polar(1.0, ctl_.afc().phase_advance_rad(w0) + w0 * lead * T_);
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
  std::vector<std::size_t> idx;   // harmonics whose pole is below Nyquist (adapt at this speed)
  std::vector<double> w;          // unit-circle grid on [0, Nyquist]
  std::vector<cplx> f_u, n_u;     // on z = e^{jwT}
  std::vector<cplx> f_r, n_r;     // on z = ρ e^{jwT}
};

class Checker {
 public:
  Checker(const ControllerConfig& cfg, AfcMode mode, const ContinuousTf* tp)
      : cfg_(cfg), mode_(mode), model_(cfg, mode, tp) {
    const AfcCheckConfig& ck = cfg.afc.check;
    const double T = cfg.period_s, wn = M_PI / T;
    const int ns = std::max(1, ck.speeds);
    for (int s = 0; s < ns; ++s) {
      const double frac = ns == 1 ? 0.0 : static_cast<double>(s) / static_cast<double>(ns - 1);
      const double rps = ck.speed_min_rps * std::pow(ck.speed_max_rps / ck.speed_min_rps, frac);
      SpeedGrid g;
      g.omega_m = 2.0 * M_PI * rps;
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
      constexpr int kUniform = 1200;
      for (int i = 0; i <= kUniform; ++i) g.w.push_back(wn * i / kUniform);
      for (double p : poles) {
        for (int k = 0; k <= 250; ++k) {
          const double d = wn * std::pow(10.0, -k / 25.0);
          if (p + d < wn) g.w.push_back(p + d);
          if (p - d > 0.0) g.w.push_back(p - d);
        }
      }
      std::sort(g.w.begin(), g.w.end());
      g.w.erase(std::unique(g.w.begin(), g.w.end()), g.w.end());
      for (double w : g.w) {
        const cplx zu = std::polar(1.0, w * T), zr = std::polar(kRho, w * T);
        g.f_u.push_back(model_.f(zu));
        g.n_u.push_back(model_.n_g(zu));
        g.f_r.push_back(model_.f(zr));
        g.n_r.push_back(model_.n_g(zr));
      }
      grids_.push_back(std::move(g));
    }
  }

  AfcStabilityReport run(const std::vector<double>& gains) const {
    AfcStabilityReport rep;
    rep.mode = mode_;
    rep.min_phase_margin_deg = cfg_.afc.check.min_phase_margin_deg;
    rep.worst_margin_deg = kInf;
    for (const SpeedGrid& g : grids_) run_speed(g, gains, rep);
    // The worst row: a failing one if any, then the smallest margin.
    const AfcMarginRow* w = nullptr;
    for (const auto& r : rep.rows) {
      if (!w || (w->ok && !r.ok) || (w->ok == r.ok && r.phase_margin_deg < w->phase_margin_deg)) w = &r;
    }
    if (w) {
      rep.worst_margin_deg = w->phase_margin_deg;
      rep.worst_order = w->order;
      rep.worst_speed_rps = w->speed_rps;
      rep.worst_unstable = !w->stable;
    }
    return rep;
  }

 private:
  cplx sum_c(const SpeedGrid& g, const std::vector<double>& gains, cplx z) const {
    cplx s = 0.0;
    for (std::size_t i : g.idx)
      if (gains[i] > 0.0) s += model_.resonator(cfg_.afc.harmonics[i].order, gains[i], g.omega_m, z);
    return s;
  }
  cplx loop_u(const SpeedGrid& g, const std::vector<double>& gains, double w) const {
    const cplx z = std::polar(1.0, w * cfg_.period_s);
    return model_.n_g(z) * sum_c(g, gains, z) / model_.f(z);
  }
  cplx q_r(const SpeedGrid& g, const std::vector<double>& gains, double w) const {
    const cplx z = std::polar(kRho, w * cfg_.period_s);
    return model_.f(z) + model_.n_g(z) * sum_c(g, gains, z);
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

  void run_speed(const SpeedGrid& g, const std::vector<double>& gains, AfcStabilityReport& rep) const {
    const double T = cfg_.period_s;
    const std::size_t n = g.w.size();
    // Active harmonics at this speed, sorted by pole frequency.
    std::vector<std::pair<double, std::size_t>> act;
    for (std::size_t i : g.idx)
      if (gains[i] > 0.0) act.emplace_back(cfg_.afc.harmonics[i].order * g.omega_m, i);
    std::sort(act.begin(), act.end());

    // Winding number of F + N_G ΣC over the ρ circle (twice the half circle, real symmetry).
    std::vector<cplx> q(n);
    for (std::size_t k = 0; k < n; ++k) {
      const cplx zr = std::polar(kRho, g.w[k] * T);
      q[k] = g.f_r[k] + g.n_r[k] * sum_c(g, gains, zr);
    }
    double phase = 0.0;
    for (std::size_t k = 0; k + 1 < n; ++k) phase += arc(g, gains, g.w[k], q[k], g.w[k + 1], q[k + 1], 0);
    const long winding = std::lround(phase / M_PI);
    const bool stable = winding == 0;

    const double rps = g.omega_m / (2.0 * M_PI);
    if (act.empty()) {
      if (!stable) {  // the IMC loop itself is unstable on this plant
        for (std::size_t i = 0; i < cfg_.afc.harmonics.size(); ++i) {
          AfcMarginRow r{cfg_.afc.harmonics[i].order, rps, cfg_.afc.harmonics[i].order * rps, 0.0, 0.0, false, false};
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
      // First grid index above the pole.
      const std::size_t up = static_cast<std::size_t>(std::upper_bound(g.w.begin(), g.w.end(), p) - g.w.begin());
      for (int side = 0; side < 2; ++side) {
        // Walk away from the pole: above (side 0) k = up, up+1, ...; below (side 1) k = up-1, up-2, ...
        const bool above = side == 0;
        if (above && up >= n) continue;
        if (!above && up == 0) continue;
        std::size_t k = above ? up : up - 1;
        double phi = std::arg(L[k]);
        while (true) {
          const std::size_t kn = above ? k + 1 : k - 1;
          if (above ? kn >= n : k == 0) break;
          if (above ? g.w[kn] > hi : g.w[kn] < lo) break;
          const double phin = phi + wrap_pi(std::arg(L[kn]) - std::arg(L[k]));
          const double m0 = std::abs(L[k]) - 1.0, m1 = std::abs(L[kn]) - 1.0;
          if ((m0 > 0.0) != (m1 > 0.0)) {
            double wa = g.w[k], wb = g.w[kn];
            for (int it = 0; it < 40; ++it) {
              const double wm = 0.5 * (wa + wb);
              const double mm = std::abs(loop_u(g, gains, wm)) - 1.0;
              if ((mm > 0.0) == (m0 > 0.0)) wa = wm; else wb = wm;
            }
            const cplx lc = loop_u(g, gains, 0.5 * (wa + wb));
            const double phic = phi + wrap_pi(std::arg(lc) - std::arg(L[k]));
            const double deg = phic * 180.0 / M_PI;
            pm = std::min(pm, above ? 180.0 + deg : 180.0 - deg);
          }
          // Phase crossover (phi passes an odd multiple of π) with |L| < 1.
          const double c0 = std::floor((phi + M_PI) / (2.0 * M_PI)), c1 = std::floor((phin + M_PI) / (2.0 * M_PI));
          if (c0 != c1) {
            const double mag = 0.5 * (std::abs(L[k]) + std::abs(L[kn]));
            if (mag < 1.0) gm = std::min(gm, -20.0 * std::log10(mag));
          }
          phi = phin;
          k = kn;
        }
      }
      const auto& hc = cfg_.afc.harmonics[act[a].second];
      AfcMarginRow r{hc.order, rps, hc.order * rps, pm, gm, stable && pm >= cfg_.afc.check.min_phase_margin_deg, stable};
      rows.push_back(r);
    }
    if (!stable) {
      auto w = std::min_element(rows.begin(), rows.end(),
                                [](const AfcMarginRow& x, const AfcMarginRow& y) { return x.phase_margin_deg < y.phase_margin_deg; });
      w->phase_margin_deg = std::min(w->phase_margin_deg, 0.0);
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
  const std::string bound = "(needs >= " + fmt(0, min_phase_margin_deg) + "\u00b0)";
  if (rows.empty()) {
    os << "AFC loop (" << to_string(mode) << ") not active over the checked speed range";
    return os.str();
  }
  const std::string pm = std::isfinite(worst_margin_deg) ? fmt(1, worst_margin_deg) + "\u00b0" : "none";
  if (ok) {
    os << "AFC loop (" << to_string(mode) << ") stable: worst phase margin " << pm << " at harmonic " << worst_order
       << ", " << fmt(1, worst_speed_rps) << " rps " << bound;
  } else {
    os << (worst_unstable ? "AFC loop unstable" : "AFC loop phase margin too small") << " at harmonic " << worst_order
       << ", " << fmt(1, worst_speed_rps) << " rps: phase margin " << pm << " " << bound;
  }
  return os.str();
}

std::string margin_summary(const AfcStabilityReport& r) {
  std::ostringstream os;
  std::vector<int> orders;
  for (const auto& row : r.rows)
    if (std::find(orders.begin(), orders.end(), row.order) == orders.end()) orders.push_back(row.order);
  for (int o : orders) {
    const AfcMarginRow* w = nullptr;
    for (const auto& row : r.rows)
      if (row.order == o && (!w || row.phase_margin_deg < w->phase_margin_deg)) w = &row;
    os << "  h" << o << "  worst " << fmt(1, w->speed_rps) << " rps (" << fmt(1, w->loop_hz)
       << " Hz): PM " << (std::isfinite(w->phase_margin_deg) ? fmt(1, w->phase_margin_deg) : std::string("inf"))
       << "\u00b0, GM " << (std::isfinite(w->gain_margin_db) ? fmt(1, w->gain_margin_db) + " dB" : std::string("inf"))
       << (w->stable ? "" : "  UNSTABLE") << "  " << (w->ok ? "ok" : "FAILS") << "\n";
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
  const Checker c(cfg, mode, true_plant);
  return c.run(mode_gains(cfg, mode));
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
