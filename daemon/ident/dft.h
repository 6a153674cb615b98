// Dft: the discrete Fourier transform of one length N (any N >= 1) in O(N log N), non-RT.
//
//     forward:  X[k] = Σ_n x[n] e^{−j 2π k n / N}        inverse:  x[n] = Σ_k X[k] e^{+j 2π k n / N}
// (no 1/N factor either way). A power-of-two N is transformed in place by an iterative radix-2
// FFT; any other N by Bluestein's chirp-z identity k n = (k² + n² − (k − n)²) / 2, which turns the
// DFT into a circular convolution of length M = the power of two >= 2N − 1, done with the radix-2
// FFT. The twiddles and the convolution kernel's transform are computed once per Dft (the chirp's
// exponent k² mod 2N in integers, so it stays exact for N up to 2³¹). Accuracy: about 1e-15 · log2 M
// relative to the largest |X[k]|.
#pragma once

#include <complex>
#include <cstddef>
#include <vector>

namespace hdtorque::ident {

class Dft {
 public:
  explicit Dft(std::size_t n);
  std::size_t size() const { return n_; }
  // x.size() must be size().
  void forward(std::vector<std::complex<double>>& x) const { transform(x, false); }
  void inverse(std::vector<std::complex<double>>& x) const { transform(x, true); }

 private:
  void transform(std::vector<std::complex<double>>& x, bool inverse) const;
  std::size_t n_ = 0, m_ = 0;                      // m_: radix-2 length (n_ itself, or Bluestein's M)
  std::vector<std::complex<double>> tw_;           // e^{−j 2π i / m_}, i < m_/2
  std::vector<std::complex<double>> chirp_;        // Bluestein: e^{−j π k² / n_}, k < n_
  std::vector<std::complex<double>> kernel_fft_;   // Bluestein: FFT of conj(chirp) wrapped to m_
  mutable std::vector<std::complex<double>> work_; // Bluestein: the convolution buffer
  void fft_pow2(std::complex<double>* a, bool inverse) const;
};

}  // namespace hdtorque::ident
