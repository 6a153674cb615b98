// Dft against the defining sum, for power-of-two and other lengths, both directions.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <vector>

#include "daemon/ident/dft.h"

using hdtorque::ident::Dft;
using C = std::complex<double>;

TEST(IdentDft, forward_and_inverse_equal_the_defining_sum_for_any_length) {
  constexpr double kPi = 3.14159265358979323846;
  for (std::size_t n : {1u, 2u, 3u, 5u, 8u, 12u, 97u, 256u, 1000u, 1009u}) {
    std::vector<C> x(n);
    for (std::size_t i = 0; i < n; ++i) x[i] = {std::sin(0.7 * static_cast<double>(i) + 0.1), std::cos(1.3 * static_cast<double>(i))};
    const Dft dft(n);
    for (bool inverse : {false, true}) {
      std::vector<C> got = x;
      if (inverse) dft.inverse(got);
      else dft.forward(got);
      double err = 0, mag = 0;
      for (std::size_t k = 0; k < n; ++k) {
        C s{};
        for (std::size_t i = 0; i < n; ++i)
          s += x[i] * std::polar(1.0, (inverse ? 2.0 : -2.0) * kPi * static_cast<double>(k * i % n) / static_cast<double>(n));
        err = std::max(err, std::abs(got[k] - s));
        mag = std::max(mag, std::abs(s));
      }
      EXPECT_LT(err, 1e-12 * std::max(1.0, mag)) << "N " << n << (inverse ? " inverse" : " forward");
    }
  }
}
