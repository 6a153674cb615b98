#include "daemon/ident/fit.h"

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace hdtorque::ident {

namespace {

using cplx = std::complex<double>;

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// Exact ZOH discretisation of a ContinuousTf (see fit.h), evaluated at many frequencies.
class SampledModel {
 public:
  SampledModel(const control::ContinuousTf& tf, double period_s, int loop_delay) : t_(period_s), l_(loop_delay) {
    if (!(std::isfinite(period_s) && period_s > 0.0))
      throw IdentError("sampled_response: period_s " + num(period_s) + " is not positive");
    std::vector<double> nm = strip(tf.num), dn = strip(tf.den);
    if (dn.empty()) throw IdentError("sampled_response: den is zero");
    if (nm.empty()) nm = {0.0};
    for (double v : nm)
      if (!std::isfinite(v)) throw IdentError("sampled_response: num has a non-finite coefficient");
    for (double v : dn)
      if (!std::isfinite(v)) throw IdentError("sampled_response: den has a non-finite coefficient");
    const std::size_t n = dn.size() - 1;
    if (nm.size() > dn.size()) throw IdentError("sampled_response: improper model (deg num > deg den)");
    if (n == 0) {
      d_ = nm[0] / dn[0];
      return;
    }
    const double a0 = dn[0];
    double w0 = std::pow(std::fabs(dn[n] / a0), 1.0 / static_cast<double>(n));
    if (!(w0 > 0.0) || !std::isfinite(w0)) w0 = 1.0;
    std::vector<double> a(n + 1), b(n + 1, 0.0);
    const std::size_t off = dn.size() - nm.size();
    for (std::size_t i = 0; i <= n; ++i) {
      a[i] = dn[i] / (a0 * std::pow(w0, static_cast<double>(i)));
      if (i >= off) b[i] = nm[i - off] / (a0 * std::pow(w0, static_cast<double>(i)));
    }
    const Eigen::Index ni = static_cast<Eigen::Index>(n);
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(ni + 1, ni + 1);
    for (Eigen::Index j = 0; j < ni; ++j) m(0, j) = -a[static_cast<std::size_t>(j) + 1];
    for (Eigen::Index i = 1; i < ni; ++i) m(i, i - 1) = 1.0;
    m(0, ni) = 1.0;  // B = e1
    c_.resize(ni);
    d_ = b[0];
    for (Eigen::Index j = 0; j < ni; ++j) {
      const std::size_t js = static_cast<std::size_t>(j) + 1;
      c_(j) = b[js] - b[0] * a[js];
    }
    const Eigen::MatrixXd e = (m * (w0 * period_s)).exp();
    ad_ = e.topLeftCorner(ni, ni);
    bd_ = e.topRightCorner(ni, 1);
    if (!ad_.allFinite() || !bd_.allFinite()) throw IdentError("sampled_response: discretisation is not finite");
  }

  cplx operator()(double w) const {
    const cplx z = std::polar(1.0, w * t_);
    cplx h = d_;
    if (ad_.size() > 0) {
      const Eigen::Index n = ad_.rows();
      Eigen::MatrixXcd m = -ad_.cast<cplx>();
      for (Eigen::Index i = 0; i < n; ++i) m(i, i) += z;
      const Eigen::VectorXcd x = m.partialPivLu().solve(bd_.cast<cplx>());
      h += (c_.cast<cplx>().transpose() * x)(0);
    }
    return h * std::pow(z, -l_);
  }

 private:
  static std::vector<double> strip(const std::vector<double>& v) {
    std::size_t i = 0;
    while (i < v.size() && v[i] == 0.0) ++i;
    return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(i), v.end());
  }
  double t_;
  int l_;
  Eigen::MatrixXd ad_;
  Eigen::VectorXd bd_;
  Eigen::VectorXd c_;
  double d_ = 0.0;
};

// Polynomial product (descending coefficients).
std::vector<double> polymul(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> r(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}

// Parameter vector θ = (log ω_i, log ζ_i)_{i<q}, [log a], c_0..c_m.
struct Layout {
  int q = 0;       // quadratics
  int r = 0;       // real poles (0 or 1)
  int m = 0;       // numerator order
  double ws = 1.0; // numerator frequency scale
  int size() const { return 2 * q + r + m + 1; }
};

control::ContinuousTf to_tf(const Layout& lay, const Eigen::VectorXd& th) {
  std::vector<double> den{1.0};
  double k = 1.0;
  for (int i = 0; i < lay.q; ++i) {
    const double w = std::exp(th(2 * i)), z = std::exp(th(2 * i + 1));
    den = polymul(den, {1.0, 2.0 * z * w, w * w});
    k *= w * w;
  }
  if (lay.r) {
    const double a = std::exp(th(2 * lay.q));
    den = polymul(den, {1.0, a});
    k *= a;
  }
  const int c0 = 2 * lay.q + lay.r;
  std::vector<double> nm(static_cast<std::size_t>(lay.m) + 1);
  for (int j = 0; j <= lay.m; ++j)
    nm[static_cast<std::size_t>(lay.m - j)] = k * th(c0 + j) / std::pow(lay.ws, j);
  return {nm, den};
}

struct Line {
  double w;
  cplx h;
  double sigma;
};

void residuals(const Layout& lay, const Eigen::VectorXd& th, const std::vector<Line>& d, double t, int l,
               Eigen::VectorXd& r) {
  const SampledModel sm(to_tf(lay, th), t, l);
  r.resize(static_cast<Eigen::Index>(2 * d.size()));
  for (std::size_t k = 0; k < d.size(); ++k) {
    const cplx e = (sm(d[k].w) - d[k].h) / d[k].sigma;
    r(static_cast<Eigen::Index>(2 * k)) = e.real();
    r(static_cast<Eigen::Index>(2 * k + 1)) = e.imag();
  }
}

// Polynomial value, descending coefficients.
cplx polyval(const Eigen::VectorXd& c, cplx s) {
  cplx v = 0.0;
  for (Eigen::Index i = 0; i < c.size(); ++i) v = v * s + c(i);
  return v;
}

// Weighted linear least squares with column equilibration.
Eigen::VectorXd solve_ls(Eigen::MatrixXd a, Eigen::VectorXd b) {
  Eigen::VectorXd sc(a.cols());
  for (Eigen::Index j = 0; j < a.cols(); ++j) {
    const double nrm = a.col(j).norm();
    sc(j) = nrm > 0.0 ? 1.0 / nrm : 1.0;
    a.col(j) *= sc(j);
  }
  Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
  return x.cwiseProduct(sc);
}

}  // namespace

cplx sampled_response(const control::ContinuousTf& tf, double w_rad_s, double period_s, int loop_delay_cycles) {
  return SampledModel(tf, period_s, loop_delay_cycles)(w_rad_s);
}

namespace {

void check_fit_options(const Frf& frf, const FitOptions& opt) {
  if (opt.den_order < 1 || opt.den_order > 8)
    throw IdentError("fit.den_order: " + std::to_string(opt.den_order) + " is outside [1, 8]");
  if (opt.num_order < 0 || opt.num_order > opt.den_order)
    throw IdentError("fit.num_order: " + std::to_string(opt.num_order) + " is outside [0, den_order = " +
                     std::to_string(opt.den_order) + "]");
  if (opt.sk_iterations < 0 || opt.lm_iterations < 0)
    throw IdentError("fit: sk_iterations and lm_iterations must be >= 0");
  if (!(frf.period_s > 0.0)) throw IdentError("fit: FRF period_s is not positive");
}

// The fit's data: the usable lines, their delay/hold-corrected responses and the layout of θ.
struct FitData {
  Layout lay;
  int n = 0, m = 0, params = 0;
  double t = 0.0;
  int l = 0;
  std::vector<Line> d;
  double wmax = 0.0;
  Eigen::Index kn = 0;
  std::vector<cplx> hc, sk;  // corrected response, s̃ = s/ws
};

FitData usable_lines(const Frf& frf, const FitOptions& opt) {
  FitData fd;
  fd.t = frf.period_s;
  fd.l = frf.loop_delay_cycles;
  fd.n = opt.den_order;
  fd.m = opt.num_order;
  fd.lay.q = fd.n / 2;
  fd.lay.r = fd.n % 2;
  fd.lay.m = fd.m;
  fd.params = fd.lay.size();
  const int need = std::max(kMinLines, fd.params);

  std::vector<Line>& d = fd.d;
  for (const auto& fl : frf.lines) {
    if (!fl.usable) continue;
    const double w = 2.0 * 3.14159265358979323846 * fl.f_hz;
    d.push_back({w, fl.h, std::max(fl.h_std, opt.rel_noise_floor * std::abs(fl.h))});
    if (!(d.back().sigma > 0.0) || !std::isfinite(d.back().sigma) || !std::isfinite(std::abs(fl.h)))
      throw IdentError("fit: line at " + num(fl.f_hz) + " Hz has a zero or non-finite response");
  }
  if (static_cast<int>(d.size()) < need)
    throw IdentError("too little excitation for the noise: " + std::to_string(d.size()) + " of " +
                     std::to_string(frf.lines.size()) + " lines usable, need " + std::to_string(need) +
                     " for a model with num_order " + std::to_string(fd.m) + ", den_order " + std::to_string(fd.n));
  double wmax = 0.0;
  for (const auto& x : d) wmax = std::max(wmax, x.w);
  fd.lay.ws = wmax;
  fd.wmax = wmax;
  fd.kn = static_cast<Eigen::Index>(d.size());
  return fd;
}

// Delay/hold correction of the data for the continuous-time stage 1.
void correct_for_delay_and_hold(FitData& fd) {
  const auto& d = fd.d;
  fd.hc.resize(d.size());
  fd.sk.resize(d.size());
  for (std::size_t k = 0; k < d.size(); ++k) {
    const double x = d[k].w * fd.t / 2.0;
    const double sinc = std::sin(x) / x;
    fd.hc[k] = d[k].h * std::polar(1.0, d[k].w * (fd.l + 0.5) * fd.t) / sinc;
    fd.sk[k] = cplx(0.0, d[k].w / fd.wmax);
  }
}

// Stage 1: Levy + Sanathanan–Koerner on the corrected data. Returns the monic denominator,
// descending in s̃; counts the iterations done into sk_done.
Eigen::VectorXd sk_denominator(const FitData& fd, int sk_iterations, int& sk_done) {
  const int n = fd.n, m = fd.m;
  const Eigen::Index kn = fd.kn;
  const auto& d = fd.d;
  const auto& hc = fd.hc;
  const auto& sk = fd.sk;
  Eigen::VectorXd den_c = Eigen::VectorXd::Unit(n + 1, 0);  // monic, descending in s̃
  Eigen::VectorXd prev = den_c;
  for (int it = 0; it <= sk_iterations; ++it) {  // it = 0: Levy
    Eigen::MatrixXd a(2 * kn, n + m + 1);
    Eigen::VectorXd b(2 * kn);
    for (Eigen::Index k = 0; k < kn; ++k) {
      const std::size_t ks = static_cast<std::size_t>(k);
      const double wgt = 1.0 / (d[ks].sigma * std::abs(polyval(den_c, sk[ks])));
      // unknowns: d_1..d_n (den), e_0..e_m (num, descending)
      for (int i = 1; i <= n; ++i) {
        const cplx v = -hc[ks] * std::pow(sk[ks], n - i) * wgt;
        a(2 * k, i - 1) = v.real();
        a(2 * k + 1, i - 1) = v.imag();
      }
      for (int j = 0; j <= m; ++j) {
        const cplx v = std::pow(sk[ks], m - j) * wgt;
        a(2 * k, n + j) = v.real();
        a(2 * k + 1, n + j) = v.imag();
      }
      const cplx rhs = hc[ks] * std::pow(sk[ks], n) * wgt;
      b(2 * k) = rhs.real();
      b(2 * k + 1) = rhs.imag();
    }
    const Eigen::VectorXd x = solve_ls(a, b);
    if (!x.allFinite()) break;
    prev = den_c;
    den_c.tail(n) = x.head(n);
    ++sk_done;
    if (it > 0 && (den_c - prev).norm() <= 1e-10 * den_c.norm()) break;
  }
  return den_c;
}

// Poles (in s) of the stage-1 denominator, reflected into the left half plane, grouped into
// quadratics (+ one real pole): the denominator part of θ.
Eigen::VectorXd theta_from_denominator(const FitData& fd, const Eigen::VectorXd& den_c) {
  const Layout& lay = fd.lay;
  const double wmax = fd.wmax;
  std::vector<double> dvec(den_c.data(), den_c.data() + den_c.size());
  std::vector<cplx> poles = control::polynomial_roots(dvec);
  std::vector<std::pair<double, double>> quads;  // (ω, ζ)
  std::vector<double> reals;
  for (cplx p : poles) {
    p *= wmax;
    double re = -std::fabs(p.real());
    if (re > -1e-3 * std::abs(p)) re = -1e-3 * std::max(std::abs(p), 1e-3 * wmax);
    p = cplx(re, p.imag());
    if (p.imag() > 1e-9 * std::abs(p)) quads.push_back({std::abs(p), -p.real() / std::abs(p)});
    else if (p.imag() >= -1e-9 * std::abs(p)) reals.push_back(-p.real());
  }
  std::sort(reals.begin(), reals.end());
  while (static_cast<int>(quads.size()) > lay.q) {  // cannot happen for a real polynomial; be safe
    reals.push_back(quads.back().first);
    reals.push_back(quads.back().first);
    quads.pop_back();
  }
  std::size_t ri = 0;
  while (static_cast<int>(quads.size()) < lay.q && ri + 1 < reals.size()) {
    const double a1 = reals[ri], a2 = reals[ri + 1];
    quads.push_back({std::sqrt(a1 * a2), (a1 + a2) / (2.0 * std::sqrt(a1 * a2))});
    ri += 2;
  }
  while (static_cast<int>(quads.size()) < lay.q) quads.push_back({wmax, 1.0});
  double single = ri < reals.size() ? reals[ri] : wmax;
  std::sort(quads.begin(), quads.end());

  Eigen::VectorXd th(fd.params);
  for (int i = 0; i < lay.q; ++i) {
    th(2 * i) = std::log(quads[static_cast<std::size_t>(i)].first);
    th(2 * i + 1) = std::log(std::clamp(quads[static_cast<std::size_t>(i)].second, 1e-4, 1e3));
  }
  if (lay.r) th(2 * lay.q) = std::log(single);
  return th;
}

// Numerator by linear least squares for the fixed denominator (on the corrected data).
void numerator_ls(const FitData& fd, Eigen::VectorXd& tv) {
  const Layout& lay = fd.lay;
  const int m = fd.m;
  const Eigen::Index kn = fd.kn;
  const auto& d = fd.d;
  const auto& hc = fd.hc;
  tv.tail(m + 1).setZero();
  tv(2 * lay.q + lay.r) = 1.0;
  const control::ContinuousTf base = to_tf(lay, tv);  // numerator = K·1
  const Eigen::VectorXd den_e =
      Eigen::Map<const Eigen::VectorXd>(base.den.data(), static_cast<Eigen::Index>(base.den.size()));
  const double kk = base.num.back();
  Eigen::MatrixXd a(2 * kn, m + 1);
  Eigen::VectorXd b(2 * kn);
  for (Eigen::Index k = 0; k < kn; ++k) {
    const std::size_t ks = static_cast<std::size_t>(k);
    const cplx s(0.0, d[ks].w);
    const cplx g = kk / polyval(den_e, s) / d[ks].sigma;
    for (int j = 0; j <= m; ++j) {
      const cplx v = g * std::pow(s / fd.wmax, j);
      a(2 * k, j) = v.real();
      a(2 * k + 1, j) = v.imag();
    }
    b(2 * k) = hc[ks].real() / d[ks].sigma;
    b(2 * k + 1) = hc[ks].imag() / d[ks].sigma;
  }
  const Eigen::VectorXd c = solve_ls(a, b);
  if (c.allFinite()) tv.tail(m + 1) = c;
}

// The second start (in case noise misled SK): first pair at the largest |H_c| with ζ = 0.05,
// further pairs log-spaced up to 2·ω_max with ζ = 0.5.
Eigen::VectorXd peak_start(const FitData& fd) {
  const Layout& lay = fd.lay;
  const auto& d = fd.d;
  const auto& hc = fd.hc;
  const double wmax = fd.wmax;
  std::size_t ipk = 0;
  for (std::size_t k = 0; k < d.size(); ++k)
    if (std::abs(hc[k]) > std::abs(hc[ipk])) ipk = k;
  Eigen::VectorXd tp(fd.params);
  const double w1 = d[ipk].w;
  for (int i = 0; i < lay.q; ++i) {
    tp(2 * i) = std::log(w1 * std::pow(2.0 * wmax / w1, static_cast<double>(i) / lay.q));
    tp(2 * i + 1) = std::log(i == 0 ? 0.05 : 0.5);
  }
  if (lay.r) tp(2 * lay.q) = std::log(2.0 * wmax);
  numerator_ls(fd, tp);
  return tp;
}

// Stage 2: weighted Levenberg–Marquardt against the exact sampled model.
class Refiner {
  const FitData& fd_;
  int lm_iterations_;
  Eigen::VectorXd r_new_;

 public:
  Refiner(const FitData& fd, int lm_iterations)
      : fd_(fd), lm_iterations_(lm_iterations), jac(2 * fd.kn, fd.params) {}

  // Forward-difference Jacobian of the residuals at tv (rv = residuals at tv) into jac.
  void jacobian(const Eigen::VectorXd& tv, const Eigen::VectorXd& rv) {
    for (int p = 0; p < fd_.params; ++p) {
      Eigen::VectorXd tp = tv;
      const double h = 1e-7 * std::max(1.0, std::fabs(tv(p)));
      tp(p) += h;
      residuals(fd_.lay, tp, fd_.d, fd_.t, fd_.l, r_new_);
      jac.col(p) = (r_new_ - rv) / h;
    }
  }

  // Refines tv in place; rv gets its residuals. Returns the weighted cost.
  double refine(Eigen::VectorXd& tv, Eigen::VectorXd& rv) {
    residuals(fd_.lay, tv, fd_.d, fd_.t, fd_.l, rv);
    double cost = rv.squaredNorm();
    double lambda = 1e-3;
    for (int it = 0; it < lm_iterations_; ++it) {
      jacobian(tv, rv);
      const Eigen::MatrixXd jtj = jac.transpose() * jac;
      const Eigen::VectorXd g = jac.transpose() * rv;
      Eigen::VectorXd dg = jtj.diagonal().cwiseMax(1e-12 * std::max(1.0, jtj.diagonal().maxCoeff()));
      double step_norm = 0.0;
      const bool accepted = damped_step(jtj, g, dg, tv, rv, cost, lambda, step_norm);
      ++lm_done;
      if (!accepted || step_norm < 1e-10) break;
    }
    return cost;
  }

  int lm_done = 0;
  Eigen::MatrixXd jac;

 private:
  // One LM step: raises lambda until a step lowers the cost (at most 12 tries).
  bool damped_step(const Eigen::MatrixXd& jtj, const Eigen::VectorXd& g, const Eigen::VectorXd& dg,
                   Eigen::VectorXd& tv, Eigen::VectorXd& rv, double& cost, double& lambda, double& step_norm) {
    const Layout& lay = fd_.lay;
    for (int tries = 0; tries < 12; ++tries) {
      Eigen::MatrixXd a = jtj;
      a.diagonal() += lambda * dg;
      const Eigen::VectorXd delta = a.ldlt().solve(-g);
      if (!delta.allFinite()) {
        lambda *= 10.0;
        continue;
      }
      Eigen::VectorXd tn = tv + delta;
      bool ok = tn.allFinite();
      for (int i = 0; ok && i < 2 * lay.q + lay.r; ++i) ok = std::fabs(tn(i)) < 50.0;
      double cn = 0.0;
      if (ok) {
        try {
          residuals(lay, tn, fd_.d, fd_.t, fd_.l, r_new_);
          cn = r_new_.squaredNorm();
          ok = std::isfinite(cn);
        } catch (const IdentError&) {
          ok = false;
        }
      }
      if (ok && cn < cost) {
        step_norm = delta.norm();
        const double rel = (cost - cn) / cost;
        tv = tn;
        rv = r_new_;
        cost = cn;
        lambda = std::max(lambda / 3.0, 1e-12);
        if (rel < 1e-12) step_norm = 0.0;
        return true;
      }
      lambda *= 4.0;
    }
    return false;
  }
};

// Refines every finite start; th and r get the best one. Returns its cost.
double refine_best(Refiner& refiner, std::vector<Eigen::VectorXd>& starts, Eigen::VectorXd& th,
                   Eigen::VectorXd& r) {
  double cost = HUGE_VAL;
  for (auto& st : starts) {
    if (!st.allFinite()) continue;
    Eigen::VectorXd rv;
    double c = HUGE_VAL;
    try {
      c = refiner.refine(st, rv);
    } catch (const IdentError&) {
      continue;
    }
    if (std::isfinite(c) && c < cost) {
      cost = c;
      th = st;
      r = rv;
    }
  }
  return cost;
}

// Standard deviations of θ at the optimum from JᵀJ, scaled by the reduced cost (>= 1).
Eigen::VectorXd theta_std(const Eigen::MatrixXd& jtj, int params, double reduced) {
  Eigen::VectorXd sd = Eigen::VectorXd::Constant(params, HUGE_VAL);
  // Equilibrated inverse: cov = S (S JᵀJ S)⁻¹ S, S = diag(JᵀJ)^(-1/2).
  const Eigen::VectorXd sc = jtj.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd jn = sc.asDiagonal() * jtj * sc.asDiagonal();
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(jn);
  const Eigen::MatrixXd inv = ldlt.solve(Eigen::MatrixXd::Identity(params, params));
  if (ldlt.info() == Eigen::Success && inv.allFinite() && ldlt.vectorD().minCoeff() > 1e-14) {
    const Eigen::VectorXd var = (sc.asDiagonal() * inv * sc.asDiagonal()).diagonal() * std::max(1.0, reduced);
    sd = var.cwiseMax(0.0).cwiseSqrt();
  }
  return sd;
}

// The model, its modes and real poles with their spreads, and the per-line errors.
void describe_fit(const FitData& fd, const Eigen::VectorXd& th, const Eigen::VectorXd& sd, FitResult& out) {
  const Layout& lay = fd.lay;
  out.model = to_tf(lay, th);
  out.dc_gain_std = sd(2 * lay.q + lay.r);
  out.dc_gain = th(2 * lay.q + lay.r);
  for (int i = 0; i < lay.q; ++i) {
    const double w = std::exp(th(2 * i)), z = std::exp(th(2 * i + 1));
    if (z < 1.0) {
      out.modes.push_back({w, z, w * sd(2 * i), z * sd(2 * i + 1)});
    } else {
      const double s = std::sqrt(z * z - 1.0);
      out.real_poles.push_back(w * (z - s));
      out.real_poles.push_back(w * (z + s));
    }
  }
  if (lay.r) out.real_poles.push_back(std::exp(th(2 * lay.q)));
  std::sort(out.modes.begin(), out.modes.end(),
            [](const ModeEstimate& a, const ModeEstimate& b) { return a.wn_rad_s < b.wn_rad_s; });
  std::sort(out.real_poles.begin(), out.real_poles.end());
  const SampledModel sm(out.model, fd.t, fd.l);
  double se = 0.0;
  for (const auto& x : fd.d) {
    const double e = std::abs(sm(x.w) - x.h) / std::abs(x.h);
    out.line_error.push_back(e);
    se += e * e;
  }
  out.rms_error = std::sqrt(se / static_cast<double>(fd.d.size()));
}

// Rejects a fit the data do not support.
void check_fit_quality(const FitResult& out, double reduced, std::size_t lines, const FitOptions& opt) {
  if (reduced > opt.max_reduced_cost)
    throw IdentError("fit: the model does not explain the data: residuals are " + num(std::sqrt(reduced)) +
                     " times the measured noise (reduced cost " + num(reduced) + " > " + num(opt.max_reduced_cost) +
                     "); try another den_order/num_order or check the record");
  if (!(out.dc_gain > 0.0) || !(out.dc_gain_std <= opt.max_rel_std * out.dc_gain))
    throw IdentError("fit: the data do not determine the DC gain (" + num(out.dc_gain) + " +- " +
                     num(out.dc_gain_std) + ", " + std::to_string(lines) +
                     " usable lines): too little excitation for the noise at low frequencies");
  if (!out.modes.empty() && !(out.modes[0].wn_std <= opt.max_rel_std * out.modes[0].wn_rad_s))
    throw IdentError("fit: the data do not determine the first resonance (wn " + num(out.modes[0].wn_rad_s) +
                     " +- " + num(out.modes[0].wn_std) + " rad/s, " + std::to_string(lines) +
                     " usable lines): too little excitation for the noise");
}

}  // namespace

FitResult fit_plant(const Frf& frf, const FitOptions& opt) {
  check_fit_options(frf, opt);
  FitData fd = usable_lines(frf, opt);

  // ---- stage 1: Levy + Sanathanan–Koerner on delay/hold-corrected data, s̃ = s/ws ----
  correct_for_delay_and_hold(fd);
  int sk_done = 0;
  const Eigen::VectorXd den_c = sk_denominator(fd, opt.sk_iterations, sk_done);
  Eigen::VectorXd th = theta_from_denominator(fd, den_c);

  // ---- stage 2: weighted Levenberg–Marquardt against the exact sampled model ----
  Refiner refiner(fd, opt.lm_iterations);
  // Starts: the SK result, and one from the response peak.
  std::vector<Eigen::VectorXd> starts;
  numerator_ls(fd, th);
  starts.push_back(th);
  starts.push_back(peak_start(fd));
  Eigen::VectorXd r;
  const double cost = refine_best(refiner, starts, th, r);
  if (!std::isfinite(cost)) throw IdentError("fit: no start of the optimiser gave a finite model");
  if (!th.allFinite()) throw IdentError("fit: the optimiser produced non-finite parameters");

  // Covariance of θ at the optimum.
  refiner.jacobian(th, r);
  const int dof = std::max(1, 2 * static_cast<int>(fd.d.size()) - fd.params);
  const double reduced = cost / dof;
  const Eigen::MatrixXd jtj = refiner.jac.transpose() * refiner.jac;
  const Eigen::VectorXd sd = theta_std(jtj, fd.params, reduced);

  FitResult out;
  out.reduced_cost = reduced;
  describe_fit(fd, th, sd, out);
  out.weighted_cost = cost;
  out.iterations = sk_done + refiner.lm_done;
  check_fit_quality(out, reduced, fd.d.size(), opt);
  return out;
}

}  // namespace hdtorque::ident
