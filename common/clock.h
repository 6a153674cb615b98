// monotonic_ns(): the project's one clock, CLOCK_MONOTONIC in nanoseconds.
//
// Every deadline, timestamp and period in the daemon, the drivers and the virtual drive is on this
// clock (the RT loop's absolute-time wait in daemon/rt/clock.h, the CAN receive deadlines, the
// heartbeat and SDO timeouts). Code that must be testable without real time takes a clock as an
// interface (canopen::FrameIo::now_ns, daemon::CycleIo::now_ns); their real implementations call
// this. Header-only, so that every library can use it without a link dependency. Callable from any
// thread, also the RT thread (clock_gettime on CLOCK_MONOTONIC is a vDSO call: no system call).
#pragma once

#include <time.h>

#include <cstdint>

namespace hdtorque {

inline std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}

}  // namespace hdtorque
