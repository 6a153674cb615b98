#include "daemon/rt/rt_setup.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>
#include <system_error>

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

std::size_t stack_left_non_rt() noexcept {
  pthread_attr_t attr;
  if (pthread_getattr_np(pthread_self(), &attr) != 0) return 0;
  void* lo = nullptr;
  std::size_t size = 0;
  const int rc = pthread_attr_getstack(&attr, &lo, &size);
  pthread_attr_destroy(&attr);
  if (rc != 0 || lo == nullptr) return 0;
  const volatile char here = 0;
  const auto sp = reinterpret_cast<std::uintptr_t>(&here);
  const auto bottom = reinterpret_cast<std::uintptr_t>(lo);
  return sp > bottom ? static_cast<std::size_t>(sp - bottom) : 0;
}

RtStep prefault_stack_non_rt(std::size_t bytes) {
  RtStep s{"stack", true, ""};
  if (bytes == 0) {
    s.message = "stack pre-faulting skipped";
    return s;
  }
  // The touching itself needs a few frames of its own below the last chunk.
  constexpr std::size_t kSpare = 32 * 1024;
  const std::size_t left = stack_left_non_rt();
  if (left != 0 && bytes + kSpare > left) {
    s.ok = false;
    s.message = "cannot pre-fault " + std::to_string(bytes / 1024) + " KiB of stack: only " +
                std::to_string(left / 1024) + " KiB are left below this frame (thread-local storage " +
                "takes the top of a thread's stack); raise rt.stack_kib or lower rt.prefault_stack_kib";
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

sigset_t rt_thread_signal_mask() noexcept {
  sigset_t set;
  sigfillset(&set);
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGTRAP, SIGSYS}) sigdelset(&set, sig);
  return set;
}

sigset_t current_signal_mask() noexcept {
  sigset_t set;
  sigemptyset(&set);
  pthread_sigmask(SIG_BLOCK, nullptr, &set);
  return set;
}

RtStep block_signals_non_rt() {
  RtStep s{"signals", false, ""};
  const sigset_t set = rt_thread_signal_mask();
  const int rc = pthread_sigmask(SIG_BLOCK, &set, nullptr);
  if (rc != 0) {
    s.message = "pthread_sigmask(SIG_BLOCK): " + errno_text(rc);
    return s;
  }
  s.ok = true;
  s.message = "all asynchronous signals blocked (handled by the non-RT threads)";
  return s;
}

namespace {
void* rt_thread_entry(void* arg) {
  const std::unique_ptr<std::function<void()>> body(static_cast<std::function<void()>*>(arg));
  (*body)();
  return nullptr;
}
}  // namespace

RtThread::RtThread(std::size_t stack_bytes, std::function<void()> body) {
  const long page_l = sysconf(_SC_PAGESIZE);
  const std::size_t page = page_l > 0 ? static_cast<std::size_t>(page_l) : 4096;
  const long min_l = sysconf(_SC_THREAD_STACK_MIN);
  const std::size_t min = min_l > 0 ? static_cast<std::size_t>(min_l) : 16384;
  std::size_t bytes = stack_bytes < min ? min : stack_bytes;
  bytes = (bytes + page - 1) / page * page;

  pthread_attr_t attr;
  int rc = pthread_attr_init(&attr);
  if (rc != 0) throw std::system_error(rc, std::generic_category(), "pthread_attr_init");
  rc = pthread_attr_setstacksize(&attr, bytes);
  if (rc != 0) {
    pthread_attr_destroy(&attr);
    throw std::system_error(rc, std::generic_category(),
                            "pthread_attr_setstacksize(" + std::to_string(bytes) + ")");
  }
  auto* arg = new std::function<void()>(std::move(body));
  const sigset_t block = rt_thread_signal_mask();
  sigset_t old;
  pthread_sigmask(SIG_SETMASK, &block, &old);  // inherited by the new thread
  rc = pthread_create(&th_, &attr, rt_thread_entry, arg);
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  pthread_attr_destroy(&attr);
  if (rc != 0) {
    delete arg;
    throw std::system_error(rc, std::generic_category(), "pthread_create (RT thread)");
  }
  started_ = true;
  stack_bytes_ = bytes;
}

RtThread::RtThread(RtThread&& o) noexcept
    : th_(o.th_), started_(o.started_), stack_bytes_(o.stack_bytes_) {
  o.started_ = false;
}

RtThread& RtThread::operator=(RtThread&& o) noexcept {
  if (this != &o) {
    if (started_) std::terminate();  // like std::thread: a running thread is never dropped
    th_ = o.th_;
    started_ = o.started_;
    stack_bytes_ = o.stack_bytes_;
    o.started_ = false;
  }
  return *this;
}

RtThread::~RtThread() {
  if (started_) std::terminate();
}

void RtThread::join() {
  if (!started_) throw std::system_error(EINVAL, std::generic_category(), "RtThread::join: not joinable");
  const int rc = pthread_join(th_, nullptr);
  if (rc != 0) throw std::system_error(rc, std::generic_category(), "pthread_join (RT thread)");
  started_ = false;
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
  if (cfg.block_signals) r.steps.push_back(block_signals_non_rt());
  if (cfg.lock_memory) r.steps.push_back(lock_memory_non_rt());
  r.steps.push_back(prefault_stack_non_rt(cfg.prefault_stack_bytes));
  r.steps.push_back(set_cpu_affinity_non_rt(cfg.cpu));
  r.steps.push_back(set_fifo_priority_non_rt(cfg.priority));
  r.steps.push_back(set_thread_name_non_rt(cfg.thread_name));
  return r;
}

}  // namespace hdtorque::rt
