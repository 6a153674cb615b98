#include "daemon/rt/rt_setup.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace hdtorque::rt {
namespace {

std::string errno_text(int err) { return std::strerror(err); }

// Touches `bytes` of stack below the current frame so that later growth does not page-fault.
// noinline and a volatile buffer keep the compiler from removing it.
[[gnu::noinline]] void touch_stack(std::size_t bytes) {
  constexpr std::size_t kChunk = 16 * 1024;
  volatile unsigned char buf[kChunk];
  for (std::size_t i = 0; i < kChunk; i += 256) buf[i] = 0;
  if (bytes > kChunk) touch_stack(bytes - kChunk);
  buf[0] = buf[kChunk - 1];
}

}  // namespace

RtStep set_fifo_priority_non_rt(int priority) {
  RtStep s{"priority", false, ""};
  if (priority <= 0) {
    s.ok = true;
    s.message = "SCHED_OTHER kept (priority 0 configured)";
    return s;
  }
  const int lo = sched_get_priority_min(SCHED_FIFO);
  const int hi = sched_get_priority_max(SCHED_FIFO);
  if (priority < lo || priority > hi) {
    s.message = "SCHED_FIFO priority " + std::to_string(priority) + " outside " +
                std::to_string(lo) + ".." + std::to_string(hi);
    return s;
  }
  sched_param sp{};
  sp.sched_priority = priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (rc != 0) {
    s.message = "pthread_setschedparam(SCHED_FIFO, " + std::to_string(priority) + "): " +
                errno_text(rc) + " (needs CAP_SYS_NICE, root, or an rtprio limit in limits.conf)";
    return s;
  }
  s.ok = true;
  s.message = "SCHED_FIFO priority " + std::to_string(priority);
  return s;
}

RtStep lock_memory_non_rt() {
  RtStep s{"mlockall", false, ""};
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    const int err = errno;
    rlimit lim{};
    getrlimit(RLIMIT_MEMLOCK, &lim);
    s.message = "mlockall(MCL_CURRENT|MCL_FUTURE): " + errno_text(err) +
                " (needs CAP_IPC_LOCK or a memlock limit; current limit " +
                (lim.rlim_cur == RLIM_INFINITY ? std::string("unlimited")
                                               : std::to_string(lim.rlim_cur) + " bytes") +
                ")";
    return s;
  }
  s.ok = true;
  s.message = "memory locked";
  return s;
}

RtStep prefault_stack_non_rt(std::size_t bytes) {
  RtStep s{"stack", true, ""};
  if (bytes == 0) {
    s.message = "stack pre-faulting skipped";
    return s;
  }
  touch_stack(bytes);
  s.message = "pre-faulted " + std::to_string(bytes / 1024) + " KiB of stack";
  return s;
}

RtStep set_cpu_affinity_non_rt(int cpu) {
  RtStep s{"affinity", false, ""};
  if (cpu < 0) {
    s.ok = true;
    s.message = "no CPU affinity configured";
    return s;
  }
  const long ncpu = sysconf(_SC_NPROCESSORS_CONF);
  if (cpu >= CPU_SETSIZE || (ncpu > 0 && cpu >= ncpu)) {
    s.message = "CPU " + std::to_string(cpu) + " does not exist (" + std::to_string(ncpu) +
                " CPUs configured)";
    return s;
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<std::size_t>(cpu), &set);
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
  if (rc != 0) {
    s.message = "pthread_setaffinity_np(CPU " + std::to_string(cpu) + "): " + errno_text(rc);
    return s;
  }
  s.ok = true;
  s.message = "pinned to CPU " + std::to_string(cpu);
  return s;
}

RtStep set_thread_name_non_rt(const std::string& name) {
  RtStep s{"name", false, ""};
  const std::string shortened = name.substr(0, 15);
  const int rc = pthread_setname_np(pthread_self(), shortened.c_str());
  if (rc != 0) {
    s.message = "pthread_setname_np(\"" + shortened + "\"): " + errno_text(rc);
    return s;
  }
  s.ok = true;
  s.message = "thread name " + shortened;
  return s;
}

bool RtSetupResult::all_ok() const {
  for (const auto& s : steps)
    if (!s.ok) return false;
  return true;
}

std::string RtSetupResult::failures() const {
  std::string out;
  for (const auto& s : steps) {
    if (s.ok) continue;
    if (!out.empty()) out += "\n";
    out += s.name + ": " + s.message;
  }
  return out;
}

RtSetupResult apply_rt_setup_non_rt(const RtSetupConfig& cfg) {
  RtSetupResult r;
  if (cfg.lock_memory) r.steps.push_back(lock_memory_non_rt());
  r.steps.push_back(prefault_stack_non_rt(cfg.prefault_stack_bytes));
  r.steps.push_back(set_cpu_affinity_non_rt(cfg.cpu));
  r.steps.push_back(set_fifo_priority_non_rt(cfg.priority));
  r.steps.push_back(set_thread_name_non_rt(cfg.thread_name));
  return r;
}

}  // namespace hdtorque::rt
