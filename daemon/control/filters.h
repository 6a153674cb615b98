// Real-time filter primitives: biquad cascades, a (fractional) delay line, a first-order low-pass.
// Everything here is fixed-size; step() never allocates, throws or blocks. The sample period is
// whatever the coefficients were designed for (see daemon/design/lti.h); nothing here knows about time.
//
// Biquad (transposed direct form II), per section i:
//     y[k]  = b0 x[k] + s1[k-1]
//     s1[k] = b1 x[k] - a1 y[k] + s2[k-1]
//     s2[k] = b2 x[k] - a2 y[k]
// i.e. H_i(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2); sections run in cascade.
//
// DelayLine with delay D = n + f (n integer, 0 <= f < 1), linear interpolation:
//     y[k] = (1 - f) x[k - n] + f x[k - n - 1]
// D = 1.5 gives (x[k-1] + x[k-2]) / 2, a half-sample delay matched to the zero-order hold.
//
// FirstOrderLowPass (bilinear, pre-warped at fc):  y[k] = c (x[k] + x[k-1]) + d y[k-1].
#pragma once

#include <array>
#include <cmath>
#include <cstddef>

namespace hdtorque::control {

struct Biquad {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0, a1 = 0.0, a2 = 0.0;
};

// Coefficients of a cascade (plain data; designed by daemon/design/lti.h).
struct SosCascade {
  static constexpr std::size_t kMaxSections = 6;
  std::array<Biquad, kMaxSections> sections{};
  std::size_t count = 0;  // 0: identity
};

class SosFilter {
 public:
  struct State {
    std::array<double, SosCascade::kMaxSections> s1{};
    std::array<double, SosCascade::kMaxSections> s2{};
  };

  SosFilter() = default;
  explicit SosFilter(const SosCascade& c) : c_(c) {}

  // RT-safe.
  double step(double x) noexcept {
    for (std::size_t i = 0; i < c_.count; ++i) {
      const Biquad& q = c_.sections[i];
      const double y = q.b0 * x + st_.s1[i];
      st_.s1[i] = q.b1 * x - q.a1 * y + st_.s2[i];
      st_.s2[i] = q.b2 * x - q.a2 * y;
      x = y;
    }
    return x;
  }
  // Sets the state to the steady state for a constant input x (DC gain must be finite).
  void reset(double x = 0.0) noexcept;
  const State& state() const noexcept { return st_; }
  const SosCascade& coefficients() const noexcept { return c_; }
  double dc_gain() const noexcept;

 private:
  SosCascade c_{};
  State st_{};
};

class DelayLine {
 public:
  static constexpr std::size_t kCapacity = 32;  // max delay is kCapacity - 2 cycles

  DelayLine() = default;
  // delay_cycles in [0, kCapacity - 2]; the caller validates (loader does).
  explicit DelayLine(double delay_cycles) noexcept { set_delay(delay_cycles); }
  void set_delay(double delay_cycles) noexcept {
    n_ = static_cast<std::size_t>(std::floor(delay_cycles));
    f_ = delay_cycles - static_cast<double>(n_);
  }
  double delay() const noexcept { return static_cast<double>(n_) + f_; }

  // RT-safe: pushes x[k] and returns the delayed value y[k] (any delay >= 0).
  double step(double x) noexcept {
    push(x);
    return read(0);
  }
  // RT-safe: pushes x[k] without reading.
  void push(double x) noexcept {
    head_ = (head_ + 1) % kCapacity;
    buf_[head_] = x;
  }
  // RT-safe: the value step() will return at the next push, x[k+1-D], computed before x[k+1] is
  // known; valid for a delay >= 1 (the internal model's case: no algebraic loop).
  double peek() const noexcept { return read(1); }
  void reset(double x = 0.0) noexcept { buf_.fill(x); }

 private:
  double read(std::size_t ahead) const noexcept {
    // Index of x[k + ahead - n] with head_ at x[k].
    const std::size_t i0 = (head_ + kCapacity + ahead - n_) % kCapacity;
    const double a = buf_[i0];
    if (f_ == 0.0) return a;
    const double b = buf_[(i0 + kCapacity - 1) % kCapacity];
    return (1.0 - f_) * a + f_ * b;
  }

  std::array<double, kCapacity> buf_{};
  std::size_t head_ = 0;
  std::size_t n_ = 0;
  double f_ = 0.0;
};

class FirstOrderLowPass {
 public:
  FirstOrderLowPass() = default;
  // cutoff_hz > 0 and below Nyquist (the caller validates).
  FirstOrderLowPass(double cutoff_hz, double period_s) noexcept {
    const double k = std::tan(M_PI * cutoff_hz * period_s);
    c_ = k / (1.0 + k);
    d_ = (1.0 - k) / (1.0 + k);
  }
  double step(double x) noexcept {
    y_ = c_ * (x + x_) + d_ * y_;
    x_ = x;
    return y_;
  }
  void reset(double x = 0.0) noexcept { x_ = y_ = x; }
  double value() const noexcept { return y_; }

 private:
  double c_ = 0.5, d_ = 0.0, x_ = 0.0, y_ = 0.0;  // default: two-tap average
};

}  // namespace hdtorque::control
