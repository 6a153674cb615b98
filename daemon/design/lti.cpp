#include "daemon/design/lti.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

namespace hdtorque::control {

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string fmt(cplx v) {
  std::ostringstream os;
  os << v.real() << (v.imag() < 0 ? " - " : " + ") << std::abs(v.imag()) << "j";
  return os.str();
}

cplx poly_eval(const std::vector<double>& c, cplx x) {
  cplx acc = 0.0;
  for (double a : c) acc = acc * x + a;
  return acc;
}

cplx poly_deriv_eval(const std::vector<double>& c, cplx x) {
  cplx acc = 0.0;
  const std::size_t n = c.size() - 1;
  for (std::size_t i = 0; i < n; ++i) acc = acc * x + c[i] * static_cast<double>(n - i);
  return acc;
}

std::vector<double> strip(const std::vector<double>& c) {
  std::size_t i = 0;
  while (i < c.size() && c[i] == 0.0) ++i;
  return {c.begin() + static_cast<std::ptrdiff_t>(i), c.end()};
}

}  // namespace

std::vector<cplx> polynomial_roots(const std::vector<double>& coeffs_desc) {
  const std::vector<double> c = strip(coeffs_desc);
  if (c.size() <= 1) return {};
  const std::size_t n = c.size() - 1;
  // Scale s = sigma x so the monic polynomial's coefficients are of comparable size.
  const double a0 = c[0];
  double sigma = std::pow(std::abs(c[n] / a0), 1.0 / static_cast<double>(n));
  if (!(sigma > 0.0) || !std::isfinite(sigma)) sigma = 1.0;
  Eigen::MatrixXd comp = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    comp(0, static_cast<Eigen::Index>(i)) =
        -c[i + 1] / a0 / std::pow(sigma, static_cast<double>(i + 1));
    if (i + 1 < n) comp(static_cast<Eigen::Index>(i + 1), static_cast<Eigen::Index>(i)) = 1.0;
  }
  Eigen::EigenSolver<Eigen::MatrixXd> es(comp, false);
  std::vector<cplx> roots;
  roots.reserve(n);
  for (Eigen::Index i = 0; i < es.eigenvalues().size(); ++i) {
    cplx r = es.eigenvalues()[i] * sigma;
    // Newton polishing on the original polynomial.
    for (int it = 0; it < 4; ++it) {
      const cplx d = poly_deriv_eval(c, r);
      if (std::abs(d) == 0.0) break;
      const cplx step = poly_eval(c, r) / d;
      if (!std::isfinite(step.real()) || !std::isfinite(step.imag())) break;
      r -= step;
    }
    roots.push_back(r);
  }
  // Make conjugate pairs exact.
  for (auto& r : roots) {
    if (std::abs(r.imag()) <= 1e-12 * std::max(1.0, std::abs(r))) r = {r.real(), 0.0};
  }
  return roots;
}

Zpk to_zpk(const ContinuousTf& tf) {
  for (double v : tf.num)
    if (!std::isfinite(v)) throw DesignError("num", "numerator coefficient " + fmt(v) + " is not finite");
  for (double v : tf.den)
    if (!std::isfinite(v)) throw DesignError("den", "denominator coefficient " + fmt(v) + " is not finite");
  const auto num = strip(tf.num);
  const auto den = strip(tf.den);
  if (num.empty()) throw DesignError("num", "numerator is zero");
  if (den.empty()) throw DesignError("den", "denominator is zero");
  if (num.size() > den.size())
    throw DesignError("num", "improper transfer function: numerator degree " + std::to_string(num.size() - 1) +
                                 " exceeds denominator degree " + std::to_string(den.size() - 1));
  Zpk h;
  h.zeros = polynomial_roots(num);
  h.poles = polynomial_roots(den);
  h.gain = num[0] / den[0];
  for (const auto& p : h.poles) {
    if (!(p.real() < 0.0))
      throw DesignError("den", "unstable or marginally stable pole at s = " + fmt(p) +
                                   " (all poles must have negative real part)");
  }
  return h;
}

Zpk inverse(const Zpk& h) {
  if (h.gain == 0.0) throw DesignError("num", "cannot invert a zero transfer function");
  for (const auto& z : h.zeros) {
    if (!(z.real() < 0.0))
      throw DesignError("num", "non-minimum-phase zero at s = " + fmt(z) + " cannot be inverted");
  }
  return Zpk{h.poles, h.zeros, 1.0 / h.gain};
}

Zpk series(const Zpk& a, const Zpk& b) {
  Zpk r;
  r.zeros = a.zeros;
  r.zeros.insert(r.zeros.end(), b.zeros.begin(), b.zeros.end());
  r.poles = a.poles;
  r.poles.insert(r.poles.end(), b.poles.begin(), b.poles.end());
  r.gain = a.gain * b.gain;
  return r;
}

int relative_degree(const Zpk& h) { return static_cast<int>(h.poles.size()) - static_cast<int>(h.zeros.size()); }

cplx freq_response(const Zpk& h, double w) {
  const cplx s(0.0, w);
  cplx acc = h.gain;
  for (const auto& z : h.zeros) acc *= (s - z);
  for (const auto& p : h.poles) acc /= (s - p);
  return acc;
}

Zpk imc_filter(double wc, int order) {
  if (!(wc > 0.0) || !std::isfinite(wc)) throw DesignError("wc_rad_s", "must be positive, got " + fmt(wc));
  if (order < 1 || order > 12) throw DesignError("order", "must be in [1, 12], got " + std::to_string(order));
  Zpk h;
  h.poles.assign(static_cast<std::size_t>(order), cplx(-wc, 0.0));
  h.gain = std::pow(wc, order);
  return h;
}

Zpk imc_filter_input_disturbance(double wc, int order, cplx p, cplx delay) {
  if (!(wc > 0.0) || !std::isfinite(wc)) throw DesignError("wc_rad_s", "must be positive, got " + fmt(wc));
  if (order < 3 || order > 12) throw DesignError("order", "must be in [3, 12], got " + std::to_string(order));
  if (!(p.imag() > 0.0)) throw DesignError("plant_model.den", "the plant model has no resonance to cancel");
  const double n0 = std::pow(wc, order);
  const cplx c = std::pow(p + wc, order) / delay;
  const cplx p2 = p * p;
  // n2 p^2 + n1 p = c - n0 (real and imaginary parts).
  const double a11 = p2.real(), a12 = p.real(), a21 = p2.imag(), a22 = p.imag();
  const double det = a11 * a22 - a12 * a21;
  if (std::abs(det) < 1e-300) throw DesignError("order", "degenerate resonance for the input-disturbance design");
  const double r1 = c.real() - n0, r2 = c.imag();
  const double n2 = (r1 * a22 - a12 * r2) / det;
  const double n1 = (a11 * r2 - r1 * a21) / det;
  Zpk h;
  h.poles.assign(static_cast<std::size_t>(order), cplx(-wc, 0.0));
  if (n2 != 0.0) {
    h.zeros = polynomial_roots({n2, n1, n0});
    h.gain = n2;
  } else if (n1 != 0.0) {
    h.zeros = {cplx(-n0 / n1, 0.0)};
    h.gain = n1;
  } else {
    h.gain = n0;
  }
  return h;
}

Zpk butterworth_lowpass(int order, double wc) {
  if (!(wc > 0.0) || !std::isfinite(wc)) throw DesignError("cutoff_hz", "must be positive, got " + fmt(wc));
  if (order < 1 || order > 12) throw DesignError("order", "must be in [1, 12], got " + std::to_string(order));
  Zpk h;
  const double n = static_cast<double>(order);
  for (int k = 1; k <= order; ++k) {
    const double th = M_PI * (2.0 * k + n - 1.0) / (2.0 * n);
    cplx p = wc * cplx(std::cos(th), std::sin(th));
    if (std::abs(p.imag()) < 1e-12 * wc) p = {p.real(), 0.0};
    h.poles.push_back(p);
  }
  h.gain = std::pow(wc, order);
  return h;
}

Zpk bilinear(const Zpk& a, double T, double prewarp) {
  if (!(T > 0.0) || !std::isfinite(T)) throw DesignError("period_s", "sample period must be positive, got " + fmt(T));
  double K = 2.0 / T;
  if (prewarp > 0.0) {
    const double half = prewarp * T / 2.0;
    if (half >= M_PI / 2.0 * (1.0 - 1e-9))
      throw DesignError("prewarp", "pre-warp frequency " + fmt(prewarp / (2.0 * M_PI)) +
                                       " Hz is at or above the Nyquist frequency " + fmt(0.5 / T) + " Hz");
    K = prewarp / std::tan(half);
  }
  if (a.zeros.size() > a.poles.size()) throw DesignError("num", "improper transfer function cannot be discretised");
  Zpk d;
  cplx g = a.gain;
  for (const auto& z : a.zeros) {
    d.zeros.push_back((K + z) / (K - z));
    g *= (K - z);
  }
  for (const auto& p : a.poles) {
    d.poles.push_back((K + p) / (K - p));
    g /= (K - p);
  }
  while (d.zeros.size() < d.poles.size()) d.zeros.emplace_back(-1.0, 0.0);
  d.gain = g.real();
  return d;
}

namespace {

// Splits roots into conjugate pairs (upper member) and real roots.
void split_roots(const std::vector<cplx>& roots, std::vector<cplx>& pairs, std::vector<double>& reals) {
  std::vector<cplx> rest = roots;
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const cplx r = rest[i];
    if (r.imag() == 0.0) {
      reals.push_back(r.real());
      continue;
    }
    if (r.imag() < 0.0) continue;
    pairs.push_back(r);
  }
  // Tolerate slightly non-exact conjugates: counts must match.
  std::size_t lower = 0;
  for (const auto& r : roots)
    if (r.imag() < 0.0) ++lower;
  if (lower != pairs.size()) throw DesignError("num", "complex roots do not come in conjugate pairs");
}

struct Quad {
  double c1 = 0.0, c2 = 0.0;  // 1 + c1 z^-1 + c2 z^-2
  cplx root{};                // a representative root (for pairing)
  int order = 2;
};

std::vector<Quad> quads(const std::vector<cplx>& roots) {
  std::vector<cplx> pairs;
  std::vector<double> reals;
  split_roots(roots, pairs, reals);
  std::vector<Quad> q;
  for (const auto& p : pairs) q.push_back({-2.0 * p.real(), std::norm(p), p, 2});
  std::sort(reals.begin(), reals.end());
  for (std::size_t i = 0; i < reals.size(); i += 2) {
    if (i + 1 < reals.size())
      q.push_back({-(reals[i] + reals[i + 1]), reals[i] * reals[i + 1], cplx(reals[i], 0.0), 2});
    else
      q.push_back({-reals[i], 0.0, cplx(reals[i], 0.0), 1});
  }
  return q;
}

}  // namespace

SosCascade to_sos(const Zpk& d) {
  for (const auto& p : d.poles) {
    if (!(std::abs(p) < 1.0))
      throw DesignError("den", "discrete pole at z = " + fmt(p) + " is not inside the unit circle");
  }
  std::vector<Quad> pq = quads(d.poles);
  std::vector<Quad> zq = quads(d.zeros);
  // Poles closest to the unit circle first; each takes the nearest remaining zero section.
  std::sort(pq.begin(), pq.end(), [](const Quad& a, const Quad& b) { return std::abs(a.root) > std::abs(b.root); });
  const std::size_t n = std::max(pq.size(), zq.size());
  if (n > SosCascade::kMaxSections)
    throw DesignError("order", "model needs " + std::to_string(n) + " second-order sections, at most " +
                                   std::to_string(SosCascade::kMaxSections) + " are supported");
  SosCascade c;
  c.count = n == 0 ? 1 : n;
  std::vector<bool> used(zq.size(), false);
  for (std::size_t i = 0; i < n; ++i) {
    Biquad b;
    if (i < pq.size()) {
      b.a1 = pq[i].c1;
      b.a2 = pq[i].c2;
    }
    std::size_t best = zq.size();
    double best_d = 0.0;
    for (std::size_t j = 0; j < zq.size(); ++j) {
      if (used[j]) continue;
      const double dist = i < pq.size() ? std::abs(zq[j].root - pq[i].root) : 0.0;
      if (best == zq.size() || dist < best_d) {
        best = j;
        best_d = dist;
      }
    }
    if (best < zq.size()) {
      used[best] = true;
      b.b0 = 1.0;
      b.b1 = zq[best].c1;
      b.b2 = zq[best].c2;
    }
    c.sections[i] = b;
  }
  c.sections[0].b0 *= d.gain;
  c.sections[0].b1 *= d.gain;
  c.sections[0].b2 *= d.gain;
  return c;
}

SosCascade discretise(const Zpk& analog, double T, double prewarp) { return to_sos(bilinear(analog, T, prewarp)); }

cplx freq_response(const SosCascade& c, double w, double T) {
  return sos_response_at(c, std::polar(1.0, -w * T));
}

cplx sos_response_at(const SosCascade& c, cplx zi) {
  const cplx zi2 = zi * zi;
  cplx acc = 1.0;
  for (std::size_t i = 0; i < c.count; ++i) {
    const Biquad& q = c.sections[i];
    acc *= (q.b0 + q.b1 * zi + q.b2 * zi2) / (1.0 + q.a1 * zi + q.a2 * zi2);
  }
  return acc;
}

}  // namespace hdtorque::control
