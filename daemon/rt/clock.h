// The absolute-time periodic wait of the RT loop, on the one clock monotonic_ns() (common/clock.h).
//
// t_k = t0 + k·T on CLOCK_MONOTONIC, waited for with clock_nanosleep(TIMER_ABSTIME) (EINTR is
// resumed). A cycle that wakes up after t_{k+1} is an overrun; the schedule skips the periods
// that were missed entirely rather than bursting to catch up.
#pragma once

#include <cstdint>

#include "common/clock.h"

namespace hdtorque::rt {

// The one clock (common/clock.h), also under this name for the daemon's callers.
using ::hdtorque::monotonic_ns;

// Sleeps until the absolute CLOCK_MONOTONIC time `t_ns` (RT-safe: the loop's own wait).
void sleep_until_ns_from_rt(std::int64_t t_ns) noexcept;

class PeriodicSchedule {
 public:
  PeriodicSchedule(std::int64_t t0_ns, std::int64_t period_ns) noexcept
      : next_ns_(t0_ns), period_ns_(period_ns) {}

  std::int64_t next_ns() const noexcept { return next_ns_; }
  std::int64_t period_ns() const noexcept { return period_ns_; }

  // After waking at `now_ns` for the deadline next_ns(): returns the lateness (now - deadline) and
  // advances to the next deadline in the future. `skipped` receives the number of whole periods
  // that were skipped because the wake-up came later than one period.
  std::int64_t advance(std::int64_t now_ns, std::uint64_t& skipped) noexcept {
    const std::int64_t late = now_ns - next_ns_;
    next_ns_ += period_ns_;
    skipped = 0;
    if (now_ns >= next_ns_) {
      const std::int64_t missed = (now_ns - next_ns_) / period_ns_ + 1;
      next_ns_ += missed * period_ns_;
      skipped = static_cast<std::uint64_t>(missed);
    }
    return late;
  }

 private:
  std::int64_t next_ns_;
  std::int64_t period_ns_;
};

}  // namespace hdtorque::rt
