#include "daemon/ident/dft.h"

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>

namespace hdtorque::ident {

namespace {
constexpr double kPi = 3.14159265358979323846;
bool is_pow2(std::size_t n) { return n != 0 && (n & (n - 1)) == 0; }
// a·b written out: std::complex's operator* handles infinities (a library call per product), which
// the finite values here never need.
inline std::complex<double> mul(std::complex<double> a, std::complex<double> b) {
  return {a.real() * b.real() - a.imag() * b.imag(), a.real() * b.imag() + a.imag() * b.real()};
}
}  // namespace

Dft::Dft(std::size_t n) : n_(n) {
  if (n == 0) throw std::invalid_argument("Dft: length 0");
  m_ = n;
  if (!is_pow2(n)) {
    m_ = 1;
    while (m_ < 2 * n - 1) m_ <<= 1;
  }
  tw_.resize(m_ / 2);
  for (std::size_t i = 0; i < m_ / 2; ++i)
    tw_[i] = std::polar(1.0, -2.0 * kPi * static_cast<double>(i) / static_cast<double>(m_));
  if (m_ == n_) return;
  chirp_.resize(n_);
  const std::uint64_t two_n = 2 * static_cast<std::uint64_t>(n_);
  for (std::size_t k = 0; k < n_; ++k) {
    const std::uint64_t kk = static_cast<std::uint64_t>(k) * static_cast<std::uint64_t>(k) % two_n;
    chirp_[k] = std::polar(1.0, -kPi * static_cast<double>(kk) / static_cast<double>(n_));
  }
  kernel_fft_.assign(m_, {0.0, 0.0});
  kernel_fft_[0] = std::conj(chirp_[0]);
  for (std::size_t k = 1; k < n_; ++k) kernel_fft_[k] = kernel_fft_[m_ - k] = std::conj(chirp_[k]);
  fft_pow2(kernel_fft_.data(), false);
  work_.resize(m_);
}

// In place, length m_; the inverse without the 1/m_ factor.
void Dft::fft_pow2(std::complex<double>* a, bool inverse) const {
  const std::size_t m = m_;
  for (std::size_t i = 1, j = 0; i < m; ++i) {  // bit-reversal permutation
    std::size_t bit = m >> 1;
    for (; (j & bit) != 0; bit >>= 1) j ^= bit;
    j ^= bit;
    if (i < j) std::swap(a[i], a[j]);
  }
  const double sign = inverse ? -1.0 : 1.0;  // the inverse's twiddles are the conjugates
  for (std::size_t len = 2; len <= m; len <<= 1) {
    const std::size_t half = len / 2, step = m / len;
    for (std::size_t s = 0; s < m; s += len) {
      for (std::size_t k = 0; k < half; ++k) {
        const std::complex<double> t = tw_[k * step];
        const std::complex<double> u = a[s + k], v = mul(a[s + k + half], {t.real(), sign * t.imag()});
        a[s + k] = u + v;
        a[s + k + half] = u - v;
      }
    }
  }
}

void Dft::transform(std::vector<std::complex<double>>& x, bool inverse) const {
  if (x.size() != n_) throw std::invalid_argument("Dft: input length differs from the transform's");
  if (m_ == n_) {
    fft_pow2(x.data(), inverse);
    return;
  }
  // X[k] = c[k] Σ_n (x[n] c[n]) conj(c[k − n]),  c[k] = e^{−jπk²/N}  (conjugated for the inverse).
  std::fill(work_.begin(), work_.end(), std::complex<double>{0.0, 0.0});
  for (std::size_t k = 0; k < n_; ++k) work_[k] = mul(x[k], inverse ? std::conj(chirp_[k]) : chirp_[k]);
  fft_pow2(work_.data(), false);
  // The inverse's kernel is c instead of conj(c); both are even in k, so its transform is the
  // conjugate of the forward kernel's.
  if (!inverse) {
    for (std::size_t i = 0; i < m_; ++i) work_[i] = mul(work_[i], kernel_fft_[i]);
  } else {
    for (std::size_t i = 0; i < m_; ++i) work_[i] = mul(work_[i], std::conj(kernel_fft_[i]));
  }
  fft_pow2(work_.data(), true);
  const double scale = 1.0 / static_cast<double>(m_);
  for (std::size_t k = 0; k < n_; ++k) x[k] = mul(work_[k] * scale, inverse ? std::conj(chirp_[k]) : chirp_[k]);
}

}  // namespace hdtorque::ident
