#include "daemon/law/guard_log.h"

#include <cstdarg>
#include <cstdio>
#include <string>

namespace hdtorque::daemon {

namespace {

// Non-RT: printf into a string of exactly the length the text needs.
__attribute__((format(printf, 1, 2))) std::string format_non_rt(const char* fmt, ...) {
  std::va_list args;
  va_start(args, fmt);
  std::va_list again;
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, fmt, args);
  va_end(args);
  std::string s(n > 0 ? static_cast<std::size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(s.data(), s.size() + 1, fmt, again);
  va_end(again);
  return s;
}

// Non-RT: what a trip of e.reason reports after the common prefix: the values it was decided on.
std::string guard_trip_detail(const GuardEvent& e) {
  using control::GuardReason;
  switch (e.reason) {
    case GuardReason::residual_growth:
      return format_non_rt("window residual %.4f Nm > limit %.4f Nm, estimate |X| %.4f Nm before zeroing (trip %u)",
                           e.residual_nm, e.limit_nm, e.amplitude_nm, e.trips);
    case GuardReason::estimate_wander:
      return format_non_rt("estimate wandered %.4f Nm rms in one window > limit %.4f Nm (|X| %.4f Nm before "
                           "zeroing, residual %.4f Nm; trip %u)",
                           e.wander_nm, e.limit_nm, e.amplitude_nm, e.residual_nm, e.trips);
    case GuardReason::residual_creep:
      return format_non_rt("mean residual of the last windows %.4f Nm > limit %.4f Nm (crept above its level "
                           "before the AFC acted), estimate |X| %.4f Nm before zeroing (trip %u)",
                           e.residual_nm, e.limit_nm, e.amplitude_nm, e.trips);
    case GuardReason::amplitude_bound:
      return format_non_rt("estimate |X| %.4f Nm held at the bound %.4f Nm for %.3f s, last window residual "
                           "%.4f Nm (trip %u)",
                           e.amplitude_nm, e.limit_nm, e.at_bound_s, e.residual_nm, e.trips);
    default:  // none, non_finite and any reason without a detail of its own
      break;
  }
  return format_non_rt("last window residual %.4g Nm, estimate |X| %.4g Nm (trip %u)", e.residual_nm,
                       e.amplitude_nm, e.trips);
}

}  // namespace

std::string describe_guard_event(const std::string& axis_name, const GuardEvent& e) {
  if (e.rearmed && e.automatic) {
    return format_non_rt("axis %s: AFC harmonic %d re-armed automatically (afc.guard.rearm_after_s; estimate "
                         "zeroed, guard restarted; re-arm %u, %u of them automatic, trips %u)",
                         axis_name.c_str(), e.harmonic, e.rearms, e.auto_rearms, e.trips);
  }
  if (e.rearmed) {
    return format_non_rt("axis %s: AFC harmonic %d re-armed (estimate zeroed, guard restarted; re-arm %u, trips %u)",
                         axis_name.c_str(), e.harmonic, e.rearms, e.trips);
  }
  return format_non_rt("axis %s: AFC harmonic %d frozen by the divergence guard (%s): ", axis_name.c_str(),
                       e.harmonic, control::to_string(e.reason)) +
         guard_trip_detail(e);
}

}  // namespace hdtorque::daemon
