// Annotations of the real-time path, checked by the RealtimeSanitizer build (HDT_SANITIZERS=realtime,
// clang >= 20; docs/reliability.md) and empty everywhere else.
//
//   HDT_NONBLOCKING     on a function declaration, after noexcept and before override:
//                         bool try_push(const T& v) noexcept HDT_NONBLOCKING;
//                       the function runs on the RT thread. Under -fsanitize=realtime every call of
//                       it is a real-time context: an allocation, a lock, a sleep or a system call
//                       made inside it (directly or by anything it calls) is reported and the
//                       program stops. Elsewhere (gcc, older clang) it expands to nothing.
//   HDT_RT_INTENDED_SYSCALL();
//                       in the body of the few functions whose system call is the RT loop's
//                       purpose (the CAN send/receive of the cycle and its absolute-time wait): the
//                       sanitizer does not report the rest of that scope. Nothing else may use it.
#pragma once

#if defined(__clang__) && __clang_major__ >= 20
#define HDT_NONBLOCKING [[clang::nonblocking]]
#else
#define HDT_NONBLOCKING
#endif

#if defined(__has_feature)
#if __has_feature(realtime_sanitizer)
#define HDT_RTSAN 1
#endif
#endif

#if defined(HDT_RTSAN)
#include <sanitizer/rtsan_interface.h>
#define HDT_RT_INTENDED_SYSCALL() const __rtsan::ScopedDisabler hdt_rt_intended_syscall_
#else
#define HDT_RT_INTENDED_SYSCALL() static_cast<void>(0)
#endif
