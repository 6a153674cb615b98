#include "daemon/control/afc_map.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "daemon/control/afc.h"

namespace hdtorque::control {

namespace {
constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kMeanRevolutions = 1.0;  // the time constant of an entry's mean (AfcMap::step_from_rt)
}

AfcMap::AfcMap(const AfcMapConfig& cfg, const std::vector<int>& orders, double period_s)
    : cfg_(cfg), T_(period_s > 0.0 ? period_s : 1e-3) {
  n_speed_ = std::min(cfg_.speed_edges_rps.size(), kMaxSpeedBins - 1) + 1;
  for (std::size_t i = 0; i + 1 < n_speed_; ++i) speed_edges_[i] = kTwoPi * cfg_.speed_edges_rps[i];
  n_load_ = std::min(cfg_.load_edges_nm.size(), kMaxLoadBins - 1) + 1;
  for (std::size_t i = 0; i + 1 < n_load_; ++i) load_edges_[i] = cfg_.load_edges_nm[i];
  n_h_ = std::min(orders.size(), kMaxHarmonics);
  for (std::size_t i = 0; i < n_h_; ++i) orders_[i] = orders[i];
  entries_.assign(entry_count(), AfcMapEntry{});
  snapshot_.assign(entry_count(), AfcMapEntry{});
}

std::size_t AfcMap::speed_bin_of(double omega) const noexcept {
  const double w = std::abs(omega);
  std::size_t b = 0;
  while (b + 1 < n_speed_ && w >= speed_edges_[b]) ++b;
  return b;
}

std::size_t AfcMap::load_bin_of(double load) const noexcept {
  std::size_t b = 0;
  while (b + 1 < n_load_ && load >= load_edges_[b]) ++b;
  return b;
}

std::size_t AfcMap::bin_with_hysteresis_from_rt(double w, double load) const noexcept {
  std::size_t sb = speed_bin_of(w), lb = load_bin_of(load);
  if (bin_ < n_speed_ * n_load_) {
    const std::size_t cs = bin_ / n_load_, cl = bin_ % n_load_;
    const double h = std::max(cfg_.hysteresis, 0.0);
    // One bin over an edge: only once past it by the margin.
    if (sb == cs + 1 && !(w > speed_edges_[cs] * (1.0 + h))) sb = cs;
    if (cs > 0 && sb + 1 == cs && !(w < speed_edges_[cs - 1] * (1.0 - h))) sb = cs;
    const auto margin = [&](double edge) { return h * std::max(std::abs(edge), 1e-3); };
    if (lb == cl + 1 && !(load > load_edges_[cl] + margin(load_edges_[cl]))) lb = cl;
    if (cl > 0 && lb + 1 == cl && !(load < load_edges_[cl - 1] - margin(load_edges_[cl - 1]))) lb = cl;
  }
  return sb * n_load_ + lb;
}

void AfcMap::on_reset_from_rt() noexcept {
  warm_pending_ = true;
  pending_rad_ = 0.0;
  bin_ = static_cast<std::size_t>(-1);
  checking_ = false;
}

void AfcMap::clear_from_rt() noexcept {
  if (!ready_.load(std::memory_order_acquire)) return;  // the table is the non-RT side's until ready
  for (AfcMapEntry& e : entries_) e = AfcMapEntry{};
  checking_ = false;
}

void AfcMap::service_from_rt() noexcept {
  if (!ready_.load(std::memory_order_acquire)) return;
  const std::uint32_t c = clear_req_.load(std::memory_order_acquire);
  if (c != clear_done_) {
    clear_done_ = c;
    clear_from_rt();
  }
  const std::uint32_t r = snap_req_.load(std::memory_order_acquire);
  if (r != snap_done_.load(std::memory_order_relaxed)) {
    std::copy(entries_.begin(), entries_.end(), snapshot_.begin());
    snap_done_.store(r, std::memory_order_release);
  }
}

bool AfcMap::take_snapshot_non_rt(int timeout_ms) {
  if (!ready_from_any()) return false;
  const std::uint32_t r = snap_req_.fetch_add(1, std::memory_order_acq_rel) + 1;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (snap_done_.load(std::memory_order_acquire) != r) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

void AfcMap::publish_from_rt(const AfcMapEvent& e) noexcept {
  event_ = e;
  event_seq_.fetch_add(1, std::memory_order_acq_rel);
}

void AfcMap::step_from_rt(Afc& afc, double eps_dob, double theta, double omega, bool adapt) noexcept {
  if (!ready_.load(std::memory_order_acquire)) return;
  if (!adapt) {
    checking_ = false;  // the check is not complete at a speed the AFC adapts at: no verdict
    return;
  }
  const double w = std::abs(omega);
  const std::size_t b = bin_with_hysteresis_from_rt(w, load_nm_);
  const bool changed = b != bin_;
  bin_ = b;
  if (changed && checking_) checking_ = false;  // another bin before the verdict: no verdict
  const bool apply = warm_pending_ || changed;
  const std::size_t n = std::min(n_h_, afc.harmonic_count());
  bool applied_any = false;
  for (std::size_t i = 0; i < n; ++i) {
    const AfcHarmonicState& h = afc.harmonic(i);
    AfcMapEntry& e = entries_[b * n_h_ + i];
    if (h.guard_events != seen_trips_[i]) {  // tripped: this bin's entry is not to be trusted
      seen_trips_[i] = h.guard_events;
      e = AfcMapEntry{};
      continue;
    }
    if (h.frozen) continue;
    if (checking_ && checked_[i]) {
      // Held at the map until the verdict (the gain ramp restarts every cycle, so the adaptation
      // begins with the verdict): the check sees the map itself, not what the adaptation made of it.
      afc.set_estimate_from_rt(i, hold_a_[i], hold_b_[i], true);
      continue;
    }
    if (apply && e.valid) {
      // After a reset the DOB and the IMC settle: ξ carries their transient, which the full gain
      // would integrate; the gain rises as after a seed. At a bin change ξ is the residual.
      afc.set_estimate_from_rt(i, e.a_nm, e.b_nm, warm_pending_);
      if (warm_pending_) {
        checked_[i] = true;
        hold_a_[i] = e.a_nm;
        hold_b_[i] = e.b_nm;
        applied_any = true;
      }
      continue;
    }
    if (warm_pending_) checked_[i] = false;
    if (changed) continue;  // a bin without an entry: recorded from the next cycle on
    if (h.ramp_left > 0 || !(h.gain > 0.0)) continue;
    // The entry is the estimate's exponential mean over kMeanRevolutions (the estimate itself moves
    // with ξ's noise and with the other harmonics' residuals within a revolution); its first
    // sample starts the mean.
    const double dr = w * T_ / kTwoPi;
    const double f = e.revolutions > 0.0 ? std::min(1.0, dr / kMeanRevolutions) : 1.0;
    e.a_nm += f * (h.a_nm - e.a_nm);
    e.b_nm += f * (h.b_nm - e.b_nm);
    e.revolutions += dr;
    if (e.revolutions >= cfg_.min_revolutions) e.valid = true;
  }
  if (warm_pending_) {
    // Pending until a harmonic starts from the map: the speed estimate rises through bins without
    // entries after a reset.
    pending_rad_ += w * T_;
    if (!applied_any) {
      if (pending_rad_ > kTwoPi) warm_pending_ = false;  // no entry within a revolution: a cold start
      return;
    }
    warm_pending_ = false;
    if (applied_any && afc.mode() == AfcMode::dob && std::isfinite(eps_dob)) {
      checking_ = true;
      check_wait_ = true;
      for (Sums& s : sums_) s = Sums{};
      check_theta0_ = theta;
      check_omega_sum_ = 0.0;
      check_n_ = 0;
    }
    return;  // the estimates of this cycle are the map's: the check starts with the next sample
  }
  if (checking_) check_from_rt(afc, eps_dob, theta, omega);
}

void AfcMap::check_from_rt(Afc& afc, double xi, double theta, double omega) noexcept {
  if (!std::isfinite(xi) || afc.mode() != AfcMode::dob) {
    checking_ = false;
    return;
  }
  if (check_wait_) {  // the first revolution after the start holds the settling of the enable
    if (std::abs(theta - check_theta0_) >= kTwoPi) {
      check_wait_ = false;
      for (Sums& q : sums_) q = Sums{};
      check_theta0_ = theta;
      check_omega_sum_ = 0.0;
      check_n_ = 0;
    }
    return;
  }
  const std::size_t n = std::min(n_h_, afc.harmonic_count());
  accumulate_check_from_rt(afc, xi, theta, n);
  check_omega_sum_ += omega;
  ++check_n_;
  const double min_speed = std::max(afc.config().min_speed_rad_s, 1e-3);
  if (static_cast<double>(check_n_) > kTwoPi / (min_speed * T_)) {  // too slow for one revolution
    checking_ = false;
    return;
  }
  if (std::abs(theta - check_theta0_) < kTwoPi) return;
  checking_ = false;
  judge_check_from_rt(afc, n);
}

// The sums of the revolution's least-squares fit of ξ (and of the mean estimates) per checked harmonic.
void AfcMap::accumulate_check_from_rt(const Afc& afc, double xi, double theta, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    if (!checked_[i]) continue;
    const double ht = static_cast<double>(orders_[i]) * theta;
    const double c = std::cos(ht), s = std::sin(ht);
    Sums& q = sums_[i];
    q.x += xi;
    q.xc += xi * c;
    q.xs += xi * s;
    q.c += c;
    q.s += s;
    q.cc += c * c;
    q.ss += s * s;
    q.cs += c * s;
    q.xa += afc.harmonic(i).a_nm;
    q.xb += afc.harmonic(i).b_nm;
  }
}

// The verdict on the completed revolution: the fit's residual of each checked harmonic against the
// level the map's estimate promised; a residual over the discard bound discards the map.
void AfcMap::judge_check_from_rt(Afc& afc, std::size_t n) noexcept {
  // Least squares of ξ onto (1, cos hθ, sin hθ) over the revolution (Cramer's rule).
  const double m00 = static_cast<double>(check_n_);
  const double om = check_omega_sum_ / m00;
  AfcMapEvent worst;
  worst.verdict = AfcMapVerdict::accepted;
  worst.speed_rps = std::abs(om) / kTwoPi;
  double worst_ratio = -1.0;
  bool discard = false;
  for (std::size_t i = 0; i < n; ++i) {
    if (!checked_[i]) continue;
    const Sums& q = sums_[i];
    const double m01 = q.c, m02 = q.s, m11 = q.cc, m12 = q.cs, m22 = q.ss;
    const double det = m00 * (m11 * m22 - m12 * m12) - m01 * (m01 * m22 - m12 * m02) + m02 * (m01 * m12 - m11 * m02);
    if (!(std::abs(det) > 1e-9 * m00 * m00 * m00)) continue;
    const double ca = (m00 * (q.xc * m22 - m12 * q.xs) - q.x * (m01 * m22 - m12 * m02) + m02 * (m01 * q.xs - q.xc * m02)) / det;
    const double cb = (m00 * (m11 * q.xs - q.xc * m12) - m01 * (m01 * q.xs - q.xc * m02) + q.x * (m01 * m12 - m11 * m02)) / det;
    const std::complex<double> xi_res(ca, -cb);                    // ξ ≈ c0 + Re(Ξ e^{jhθ})
    const std::complex<double> x_mean(q.xa / m00, -q.xb / m00);   // X̄ = ā − j b̄
    const std::complex<double> g = afc.dob_loop_response_from_rt(static_cast<double>(orders_[i]) * om);
    const double res = std::abs(xi_res), lvl = std::abs(xi_res + g * x_mean);
    if (!std::isfinite(res) || !std::isfinite(lvl)) continue;
    const double ratio = res / std::max(lvl, 1e-12);
    const bool worse = res > std::max(cfg_.discard_ratio * lvl, cfg_.discard_floor_nm);
    // The harmonic reported: the first that discards the map, else the one closest to it.
    if ((worse && !discard) || (!discard && ratio > worst_ratio)) {
      worst.order = orders_[i];
      worst.residual_nm = res;
      worst.level_nm = lvl;
      worst_ratio = ratio;
    }
    discard = discard || worse;
  }
  if (worst_ratio < 0.0) return;  // nothing could be fitted: no verdict
  if (discard) {
    worst.verdict = AfcMapVerdict::discarded;
    for (std::size_t i = 0; i < afc.harmonic_count(); ++i)
      if (!afc.harmonic(i).frozen) afc.set_estimate_from_rt(i, 0.0, 0.0);
    clear_from_rt();
    discards_.fetch_add(1, std::memory_order_relaxed);
  }
  publish_from_rt(worst);
}

}  // namespace hdtorque::control
