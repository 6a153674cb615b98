#include "daemon/design/ripple_metrics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

namespace hdtorque::control {

namespace {

struct Acc {
  // Normal equations of e ≈ c0 + a cos + b sin.
  std::array<double, 9> m{};
  std::array<double, 3> v{};
  std::size_t n = 0;
  double t0 = 0.0;
  void add(double c, double s, double e) {
    const double x[3] = {1.0, c, s};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) m[static_cast<std::size_t>(3 * i + j)] += x[i] * x[j];
      v[static_cast<std::size_t>(i)] += x[i] * e;
    }
    ++n;
  }
  bool solve(double& a, double& b) const {
    // Gaussian elimination with partial pivoting on the 3x3 system.
    double A[3][4];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) A[i][j] = m[static_cast<std::size_t>(3 * i + j)];
      A[i][3] = v[static_cast<std::size_t>(i)];
    }
    for (int c = 0; c < 3; ++c) {
      int p = c;
      for (int r = c + 1; r < 3; ++r)
        if (std::abs(A[r][c]) > std::abs(A[p][c])) p = r;
      if (std::abs(A[p][c]) < 1e-12) return false;
      for (int k = 0; k < 4; ++k) std::swap(A[c][k], A[p][k]);
      for (int r = 0; r < 3; ++r) {
        if (r == c) continue;
        const double f = A[r][c] / A[c][c];
        for (int k = c; k < 4; ++k) A[r][k] -= f * A[c][k];
      }
    }
    a = A[1][3] / A[1][1];
    b = A[2][3] / A[2][2];
    return true;
  }
};

}  // namespace

std::vector<RippleWindow> ripple_windows(std::span<const double> t, std::span<const double> theta,
                                         std::span<const double> e, int h, double window_rad) {
  std::vector<RippleWindow> out;
  const std::size_t n = std::min({t.size(), theta.size(), e.size()});
  if (n == 0 || !(window_rad > 0.0)) return out;
  const double th0 = theta[0];
  Acc acc;
  long cur = -1;
  auto flush = [&](long idx) {
    double a = 0.0, b = 0.0;
    if (acc.n >= 8 && acc.solve(a, b)) {
      RippleWindow w;
      w.rev_start = static_cast<double>(idx) * window_rad / (2.0 * M_PI);
      w.rev_end = static_cast<double>(idx + 1) * window_rad / (2.0 * M_PI);
      w.t_start_s = acc.t0;
      w.amplitude_nm = std::hypot(a, b);
      w.phase_rad = std::atan2(b, a);
      w.samples = acc.n;
      out.push_back(w);
    }
    acc = Acc{};
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(theta[i]) || !std::isfinite(e[i])) continue;
    const long idx = static_cast<long>(std::floor(std::abs(theta[i] - th0) / window_rad));
    if (idx != cur) {
      if (cur >= 0) flush(cur);
      cur = idx;
      acc.t0 = t[i];
    }
    const double ph = static_cast<double>(h) * theta[i];
    acc.add(std::cos(ph), std::sin(ph), e[i]);
  }
  if (cur >= 0) {
    // The last window counts only if it is (nearly) complete.
    const double covered = std::abs(theta[n - 1] - th0) - static_cast<double>(cur) * window_rad;
    if (covered > 0.9 * window_rad) flush(cur);
  }
  return out;
}

double mean_amplitude(const std::vector<RippleWindow>& w, std::size_t first, std::size_t last) {
  last = std::min(last, w.size());
  if (first >= last) return std::numeric_limits<double>::quiet_NaN();
  double s = 0.0;
  for (std::size_t i = first; i < last; ++i) s += w[i].amplitude_nm;
  return s / static_cast<double>(last - first);
}

RippleComparison compare_ripple(const std::vector<RippleWindow>& base, const std::vector<RippleWindow>& afc, int h,
                                double tail_fraction, double threshold) {
  RippleComparison c;
  c.harmonic = h;
  const std::size_t n = std::min(base.size(), afc.size());
  c.windows = n;
  if (n == 0) {
    c.baseline_nm = c.with_afc_nm = c.reduction_db = c.convergence_rev = std::numeric_limits<double>::quiet_NaN();
    return c;
  }
  const std::size_t tail = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(static_cast<double>(n) * tail_fraction)));
  c.baseline_nm = mean_amplitude(base, n - tail, n);
  c.with_afc_nm = mean_amplitude(afc, n - tail, n);
  c.reduction_db = 20.0 * std::log10(c.with_afc_nm / c.baseline_nm);
  // Last window that is not below threshold: convergence is at its end.
  std::size_t last_bad = n;  // none
  for (std::size_t i = 0; i < n; ++i) {
    // Baseline smoothed over ±2 windows (one window of a small harmonic is noisy).
    const std::size_t lo = i >= 2 ? i - 2 : 0;
    const double ref = mean_amplitude(base, lo, std::min(n, i + 3));
    if (!(afc[i].amplitude_nm < threshold * ref)) last_bad = i;
  }
  if (last_bad == n)
    c.convergence_rev = 0.0;
  else if (last_bad == n - 1)
    c.convergence_rev = std::numeric_limits<double>::quiet_NaN();
  else
    c.convergence_rev = afc[last_bad].rev_end;
  return c;
}

SteadyRipple steady_ripple(std::span<const double> theta, std::span<const double> e, const std::vector<int>& orders,
                           double tail_fraction) {
  SteadyRipple r;
  r.orders = orders;
  r.amplitude_nm.assign(orders.size(), std::numeric_limits<double>::quiet_NaN());
  r.rest_rms_nm = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = std::min(theta.size(), e.size());
  std::size_t first = n;
  for (std::size_t i = 0; i < n; ++i)
    if (std::isfinite(theta[i])) {
      first = i;
      break;
    }
  if (first == n || !(tail_fraction > 0.0)) return r;
  double travelled = 0.0;
  for (std::size_t i = first; i < n; ++i)
    if (std::isfinite(theta[i])) travelled = std::max(travelled, std::abs(theta[i] - theta[first]));
  const double from = (1.0 - std::min(tail_fraction, 1.0)) * travelled;
  std::vector<std::size_t> idx;
  double th_lo = std::numeric_limits<double>::infinity(), th_hi = -th_lo;
  for (std::size_t i = first; i < n; ++i) {
    if (!std::isfinite(theta[i]) || !std::isfinite(e[i]) || std::abs(theta[i] - theta[first]) < from) continue;
    idx.push_back(i);
    th_lo = std::min(th_lo, theta[i]);
    th_hi = std::max(th_hi, theta[i]);
  }
  const std::size_t cols = 2 + 2 * orders.size();
  r.samples = idx.size();
  r.revolutions = idx.empty() ? 0.0 : (th_hi - th_lo) / (2.0 * M_PI);
  if (idx.size() < 4 * cols || r.revolutions < 1.0) return r;
  const double mid = 0.5 * (th_lo + th_hi);
  Eigen::MatrixXd A(static_cast<Eigen::Index>(idx.size()), static_cast<Eigen::Index>(cols));
  Eigen::VectorXd b(static_cast<Eigen::Index>(idx.size()));
  for (std::size_t k = 0; k < idx.size(); ++k) {
    const auto row = static_cast<Eigen::Index>(k);
    const double th = theta[idx[k]];
    A(row, 0) = 1.0;
    A(row, 1) = th - mid;
    for (std::size_t j = 0; j < orders.size(); ++j) {
      const double ph = static_cast<double>(orders[j]) * th;
      A(row, static_cast<Eigen::Index>(2 + 2 * j)) = std::cos(ph);
      A(row, static_cast<Eigen::Index>(3 + 2 * j)) = std::sin(ph);
    }
    b(row) = e[idx[k]];
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
  for (std::size_t j = 0; j < orders.size(); ++j)
    r.amplitude_nm[j] = std::hypot(c(static_cast<Eigen::Index>(2 + 2 * j)), c(static_cast<Eigen::Index>(3 + 2 * j)));
  r.rest_rms_nm = std::sqrt((b - A * c).squaredNorm() / static_cast<double>(idx.size()));
  return r;
}

}  // namespace hdtorque::control
