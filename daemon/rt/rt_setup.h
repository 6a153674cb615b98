// Real-time thread setup as small steps that each report success or why not (non-RT: call once,
// from the thread that is about to become real-time, before its loop starts).
//
// Steps: SCHED_FIFO priority, mlockall(MCL_CURRENT|MCL_FUTURE), a pre-faulted stack, CPU affinity,
// thread name. Each returns an RtStep{ok, message}; apply_rt_setup_non_rt() runs the configured
// steps and either warns-and-continues or refuses, per RtSetupConfig::require_realtime.
#pragma once

#include <cstddef>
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
  std::string thread_name = "hdt-rt";             // at most 15 characters are kept
  bool require_realtime = false;   // true: any failed step is fatal
};

RtStep set_fifo_priority_non_rt(int priority);
RtStep lock_memory_non_rt();
RtStep prefault_stack_non_rt(std::size_t bytes);
RtStep set_cpu_affinity_non_rt(int cpu);
RtStep set_thread_name_non_rt(const std::string& name);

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
