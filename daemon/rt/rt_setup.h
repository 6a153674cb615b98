// Real-time thread setup as small steps that each report success or why not (non-RT: call once,
// from the thread that is about to become real-time, before its loop starts).
//
// Steps: SCHED_FIFO priority, mlockall(MCL_CURRENT|MCL_FUTURE), a pre-faulted stack, CPU affinity,
// thread name, signals blocked. Each returns an RtStep{ok, message}; apply_rt_setup_non_rt() runs
// the configured steps and either warns-and-continues or refuses, per RtSetupConfig::require_realtime.
//
// RtThread: the RT thread itself, with an explicit stack size (rt.stack_kib) and every
// asynchronous signal blocked from its first instruction on (rt_thread_signal_mask()), so that
// SIGTERM/SIGINT/SIGPIPE/... are handled by the non-RT threads and never interrupt a cycle.
#pragma once

#include <pthread.h>
#include <signal.h>

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace hdtorque::rt {

struct RtStep {
  std::string name;     // "priority", "mlockall", "stack", "affinity", "name"
  bool ok = false;
  std::string message;  // what was done, or why it could not be (errno text, the hint to fix it)
};

struct RtSetupConfig {
  int priority = 80;               // SCHED_FIFO 1..99; 0 = leave SCHED_OTHER
  int cpu = -1;                    // CPU to pin to; -1 = no affinity change
  bool lock_memory = true;         // mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t prefault_stack_bytes = 256 * 1024;  // 0 = skip
  bool block_signals = true;       // pthread_sigmask(SIG_BLOCK, rt_thread_signal_mask())
  std::string thread_name = "hdt-rt";             // at most 15 characters are kept
  bool require_realtime = false;   // true: any failed step is fatal
};

RtStep set_fifo_priority_non_rt(int priority);
RtStep lock_memory_non_rt();
// Touches `bytes` of stack below the caller; fails (touching nothing) when the calling thread's
// stack has less than that (+ 32 KiB for the touching itself) left below the caller.
RtStep prefault_stack_non_rt(std::size_t bytes);
// Bytes of stack below the caller's frame on the calling thread (0 when it cannot be told).
std::size_t stack_left_non_rt() noexcept;
RtStep set_cpu_affinity_non_rt(int cpu);
RtStep set_thread_name_non_rt(const std::string& name);
// Blocks rt_thread_signal_mask() on the calling thread (already so on an RtThread).
RtStep block_signals_non_rt();

// The signals the RT thread blocks: every signal except the ones a fault raises on the faulting
// thread itself (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGTRAP, SIGSYS): blocking those would not stop
// them, only make the kernel kill the process without a handler running.
sigset_t rt_thread_signal_mask() noexcept;
// The signal mask of the calling thread.
sigset_t current_signal_mask() noexcept;

// A joinable thread with a stack of `stack_bytes` (rounded up to the page size, at least
// PTHREAD_STACK_MIN) that starts with rt_thread_signal_mask() blocked: the creating thread blocks
// the mask around pthread_create (the new thread inherits it) and then restores its own. Non-RT:
// construct, join and destroy from a non-RT thread. Throws std::system_error when the thread cannot
// be created. Like std::thread, a joinable RtThread must be joined before it is destroyed.
class RtThread {
 public:
  RtThread() = default;
  RtThread(std::size_t stack_bytes, std::function<void()> body);
  RtThread(RtThread&& o) noexcept;
  RtThread& operator=(RtThread&& o) noexcept;
  RtThread(const RtThread&) = delete;
  RtThread& operator=(const RtThread&) = delete;
  ~RtThread();

  bool joinable() const noexcept { return started_; }
  void join();
  // The stack size the thread was created with (after rounding).
  std::size_t stack_bytes() const noexcept { return stack_bytes_; }

 private:
  pthread_t th_{};
  bool started_ = false;
  std::size_t stack_bytes_ = 0;
};

struct RtSetupResult {
  std::vector<RtStep> steps;
  bool all_ok() const;
  // One line per failed step, "priority: sched_setscheduler(SCHED_FIFO, 80): Operation not
  // permitted (needs CAP_SYS_NICE or an rtprio limit)".
  std::string failures() const;
};

// Runs the configured steps on the calling thread. Never throws.
RtSetupResult apply_rt_setup_non_rt(const RtSetupConfig& cfg);

}  // namespace hdtorque::rt
