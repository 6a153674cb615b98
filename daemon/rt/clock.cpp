#include "daemon/rt/clock.h"

#include <cerrno>
#include <ctime>

#include "common/rt_annotations.h"

namespace hdtorque::rt {

void sleep_until_ns_from_rt(std::int64_t t_ns) noexcept {
  HDT_RT_INTENDED_SYSCALL();  // the RT loop's absolute-time wait (clock_nanosleep)
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t_ns % 1000000000LL);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace hdtorque::rt
