// CiA 402 0x60C2 interpolation time period: :01 value (UNSIGNED8) x 10^:02 (INTEGER8) s. The
// boot writes the cycle period there (boot.h); the daemon's configuration refuses a period
// without an exact encoding. Pure, header only.
#pragma once

#include <cstdint>
#include <optional>

namespace hdtorque::canopen {

struct InterpolationPeriod {
  std::uint8_t value = 1;
  std::int8_t index = -3;
};

// Whole milliseconds as (ms, -3), else microseconds as (us, -6) when they fit a byte, else the
// coarsest exact (x, -4) or (x, -5); nullopt for 0 and when no exact encoding exists (333 us).
constexpr std::optional<InterpolationPeriod> interpolation_period_of_us(std::uint32_t period_us) {
  if (period_us == 0) return std::nullopt;
  if (period_us % 1000 == 0 && period_us / 1000 <= 255)
    return InterpolationPeriod{static_cast<std::uint8_t>(period_us / 1000), -3};
  if (period_us <= 255) return InterpolationPeriod{static_cast<std::uint8_t>(period_us), -6};
  if (period_us % 100 == 0 && period_us / 100 <= 255)
    return InterpolationPeriod{static_cast<std::uint8_t>(period_us / 100), -4};
  if (period_us % 10 == 0 && period_us / 10 <= 255)
    return InterpolationPeriod{static_cast<std::uint8_t>(period_us / 10), -5};
  return std::nullopt;
}

}  // namespace hdtorque::canopen
