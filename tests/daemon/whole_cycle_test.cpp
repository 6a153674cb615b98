// The whole RT cycle allocates nothing and takes no page fault once warmed up.
//
// BusCycle runs the product's TorqueLaw (made from config/hdtorqued-2axes.yaml as the daemon makes
// it, one axis with the SYNC sample counter) against two simulated CiA 402 drives on a virtual
// clock, and pushes telemetry into the ring that a consumer drains. One pass of the scenario goes
// through every path of the cycle: enable, run, statusword fault and fault reset, TPDOs missing
// (held, then stale), TPDOs late (after the deadline, and with an old sample counter), garbage on
// the bus (foreign ids, error and RTR frames, short frames, a counter frame without its TPDO), every
// run-time command (AFC on in each mode, off, reset, reference value and generator switch, gain,
// law reset), the ramp to zero, disable and off.
//
// The cycle runs on an RtThread (the daemon's RT thread: explicit stack, signals blocked) with the
// stack pre-faulted inside it after mlockall(MCL_CURRENT | MCL_FUTURE). The first pass is the
// warm-up; during the next passes this program counts
//   - calls of malloc, calloc, realloc, free, aligned_alloc, posix_memalign, memalign, valloc,
//     pvalloc (defined here, forwarding to the C library's __libc_* functions; under a sanitizer,
//     whose allocator must stay in place, its malloc/free hooks count instead) and of every form
//     of global operator new / delete (replaced here);
//   - minor page faults of the RT thread (getrusage(RUSAGE_THREAD).ru_minflt).
// Both must be zero. Without the privilege for mlockall the page-fault part is skipped, saying why.
#include <gtest/gtest.h>

#include <malloc.h>
#include <pthread.h>
#include <sys/mman.h>
#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include "common/rt_annotations.h"
#include "daemon/law/torque_law.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "daemon/config/daemon_config.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/rt/rt_setup.h"
#include "tests/support/cia402_statusword.h"

// The replacements below pair malloc with free on purpose.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

// ---- allocation hooks ------------------------------------------------------------------------

namespace {

// An index per hooked function; lower_case names would be the functions' own (malloc, free, ...).
// NOLINTBEGIN(readability-identifier-naming)
enum Fn : int {
  kMalloc, kCalloc, kRealloc, kFree, kAlignedAlloc, kPosixMemalign, kMemalign, kValloc, kPvalloc,
  kNew, kNewArray, kNewNothrow, kNewAligned, kDelete, kDeleteArray, kDeleteSized, kDeleteAligned,
  kFnCount
};
// NOLINTEND(readability-identifier-naming)
constexpr const char* kFnName[kFnCount] = {
    "malloc", "calloc", "realloc", "free", "aligned_alloc", "posix_memalign", "memalign", "valloc",
    "pvalloc", "operator new", "operator new[]", "operator new (nothrow)",
    "operator new (aligned)", "operator delete", "operator delete[]", "operator delete (sized)",
    "operator delete (aligned)"};
std::atomic<long> g_calls[kFnCount];

void count(Fn f) noexcept { g_calls[f].fetch_add(1, std::memory_order_relaxed); }

struct CallCounts {
  std::array<long, kFnCount> n{};
  static CallCounts now() noexcept {
    CallCounts c;
    for (int i = 0; i < kFnCount; ++i) c.n[static_cast<std::size_t>(i)] = g_calls[i].load();
    return c;
  }
  CallCounts operator-(const CallCounts& o) const noexcept {
    CallCounts d;
    for (std::size_t i = 0; i < n.size(); ++i) d.n[i] = n[i] - o.n[i];
    return d;
  }
  long total() const noexcept {
    long t = 0;
    for (long v : n) t += v;
    return t;
  }
  std::string describe() const {
    std::string s;
    for (std::size_t i = 0; i < n.size(); ++i)
      if (n[i] != 0) s += std::string(s.empty() ? "" : ", ") + kFnName[i] + " " + std::to_string(n[i]);
    return s.empty() ? "none" : s;
  }
};

// Three builds: plain (the C functions are defined below), RealtimeSanitizer (which intercepts
// them itself and stops the program on any call inside an HDT_NONBLOCKING function; only the
// operator new/delete replacements count here) and the other sanitizers (whose allocator serves
// the C functions: counted through its malloc/free hooks).
#if defined(HDT_RTSAN)
constexpr bool kCFunctionsInterposed = false;
constexpr bool kCFunctionsCounted = false;
#elif defined(HDT_SANITIZED)
#define HDT_COUNT_BY_SANITIZER_HOOKS 1
constexpr bool kCFunctionsInterposed = false;
constexpr bool kCFunctionsCounted = true;
void sanitizer_malloc_hook(const volatile void*, std::size_t) { count(kMalloc); }
void sanitizer_free_hook(const volatile void* p) {
  if (p != nullptr) count(kFree);
}
#else
constexpr bool kCFunctionsInterposed = true;
constexpr bool kCFunctionsCounted = true;
#endif

void* aligned_or_throw(std::size_t n, std::size_t al) {
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* plain_or_throw(std::size_t n) {
  if (void* p = std::malloc(n != 0 ? n : 1)) return p;
  throw std::bad_alloc();
}

}  // namespace

#if defined(HDT_RTSAN)
namespace {
constexpr bool kHooksInstalled = true;
}  // namespace
#elif defined(HDT_COUNT_BY_SANITIZER_HOOKS)
extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, std::size_t), void (*free_hook)(const volatile void*))
    __attribute__((weak));
namespace {
const bool kHooksInstalled = [] {
  return __sanitizer_install_malloc_and_free_hooks != nullptr &&
         __sanitizer_install_malloc_and_free_hooks(sanitizer_malloc_hook, sanitizer_free_hook) != 0;
}();
}  // namespace
#else
// The C library's own entry points behind malloc & co. (glibc exports them for this purpose).
// NOLINTBEGIN(readability-identifier-naming): glibc's names
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t n);
void __libc_free(void* p);
void* __libc_memalign(std::size_t alignment, std::size_t n);
void* __libc_valloc(std::size_t n);
void* __libc_pvalloc(std::size_t n);
// NOLINTEND(readability-identifier-naming)

void* malloc(std::size_t n) noexcept {
  count(kMalloc);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  count(kCalloc);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  count(kRealloc);
  return __libc_realloc(p, n);
}
void free(void* p) noexcept {
  if (p != nullptr) count(kFree);
  __libc_free(p);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  count(kAlignedAlloc);
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  count(kPosixMemalign);
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  void* p = __libc_memalign(alignment, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  count(kMemalign);
  return __libc_memalign(alignment, n);
}
void* valloc(std::size_t n) noexcept {
  count(kValloc);
  return __libc_valloc(n);
}
void* pvalloc(std::size_t n) noexcept {
  count(kPvalloc);
  return __libc_pvalloc(n);
}
}  // extern "C"
namespace {
constexpr bool kHooksInstalled = true;
}  // namespace
#endif

// Every replaceable form of the global allocation and deallocation functions.
void* operator new(std::size_t n) { count(kNew); return plain_or_throw(n); }
void* operator new[](std::size_t n) { count(kNewArray); return plain_or_throw(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { count(kNewNothrow); return std::malloc(n != 0 ? n : 1); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { count(kNewNothrow); return std::malloc(n != 0 ? n : 1); }
void* operator new(std::size_t n, std::align_val_t a) { count(kNewAligned); return aligned_or_throw(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { count(kNewAligned); return aligned_or_throw(n, static_cast<std::size_t>(a)); }
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  count(kNewAligned);
  const std::size_t al = static_cast<std::size_t>(a);
  return std::aligned_alloc(al, (n + al - 1) / al * al);
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  count(kNewAligned);
  const std::size_t al = static_cast<std::size_t>(a);
  return std::aligned_alloc(al, (n + al - 1) / al * al);
}
void operator delete(void* p) noexcept { count(kDelete); std::free(p); }
void operator delete[](void* p) noexcept { count(kDeleteArray); std::free(p); }
void operator delete(void* p, std::size_t) noexcept { count(kDeleteSized); std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { count(kDeleteSized); std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { count(kDelete); std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { count(kDeleteArray); std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { count(kDeleteAligned); std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { count(kDeleteAligned); std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { count(kDeleteAligned); std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { count(kDeleteAligned); std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { count(kDeleteAligned); std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { count(kDeleteAligned); std::free(p); }

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

// ---- simulated drives and bus, fixed-size (nothing here allocates either) ---------------------

struct FrameQueue {
  std::array<can::CanFrame, 64> buf{};
  std::size_t head = 0, n = 0;
  void push(const can::CanFrame& f) noexcept {
    if (n == buf.size()) return;  // a full queue loses the frame, like a bus with a full rx queue
    buf[(head + n) % buf.size()] = f;
    ++n;
  }
  bool pop(can::CanFrame& f) noexcept {
    if (n == 0) return false;
    f = buf[head];
    head = (head + 1) % buf.size();
    --n;
    return true;
  }
};

// A CiA 402 drive answering each SYNC with TPDO1 (and TPDO2 with the sample counter), applying
// RPDO1 to a torque plant that the law was not told about: a lightly damped second-order response
// of the applied torque with a ripple at twice the motor angle.
struct SimDrive {
  std::uint8_t node = 1;
  bool sample_counter = false;
  std::uint16_t sw = 0x0240;      // switch on disabled
  bool fault = false;
  bool silent = false;            // no TPDO at all
  bool deliver_late = false;      // TPDOs arrive after the deadline
  std::uint32_t counter_age = 0;  // sample counter reports a SYNC this many cycles old
  bool drop_counter_frame = false;
  double u_nm = 0.0, y = 0.0, dy = 0.0, theta = 0.0;
  double rated_nm = 35.0;
  std::int32_t counts = 0;
  std::uint64_t rpdos = 0, nonzero_rpdos = 0;

  void on_rpdo(const can::CanFrame& f) noexcept {
    ++rpdos;
    const auto cw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    const auto tq = static_cast<std::int16_t>(static_cast<std::uint16_t>(f.data[2] | (f.data[3] << 8)));
    if (tq != 0) ++nonzero_rpdos;
    u_nm = static_cast<double>(tq) * rated_nm / 1000.0;
    sw = test::cia402_statusword_after(sw, cw, fault);
  }
  void plant_step() noexcept {
    const bool torque = !fault && sw == 0x0227;
    const double u = torque ? u_nm : 0.0;
    // y'' = wn^2 (u - y) - 2 z wn y' with wn = 2 pi 60 Hz, z = 0.3, 1 ms steps (semi-implicit Euler).
    constexpr double wn = 2.0 * 3.141592653589793 * 60.0, z = 0.3, dt = 1e-3;
    dy += dt * (wn * wn * (u - y) - 2.0 * z * wn * dy);
    y += dt * dy;
    counts += 68;  // motor turning at 680 rpm at 6000 counts/rev
    theta = static_cast<double>(counts) * 2.0 * 3.141592653589793 / 6000.0;
  }
  void tpdos(std::uint8_t sync_counter, std::uint8_t overflow, FrameQueue& out) const noexcept {
    can::CanFrame f;
    f.id = 0x180u + node;
    f.len = 8;
    const std::uint16_t s = fault ? 0x0208 : sw;
    const double y_meas = y + 0.4 * std::sin(2.0 * theta);
    const auto lsb = static_cast<std::int16_t>(std::lround(std::clamp(y_meas / 0.01, -32768.0, 32767.0)));
    f.data[0] = static_cast<std::uint8_t>(s);
    f.data[1] = static_cast<std::uint8_t>(s >> 8);
    f.data[2] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(lsb));
    f.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(lsb) >> 8);
    const auto c = static_cast<std::uint32_t>(counts);
    for (int i = 0; i < 4; ++i) f.data[static_cast<std::size_t>(4 + i)] = static_cast<std::uint8_t>(c >> (8 * i));
    out.push(f);
    if (sample_counter && !drop_counter_frame) {
      can::CanFrame t;
      t.id = 0x280u + node;
      t.len = 1;
      const int ovf = overflow;
      const int aged = ((static_cast<int>(sync_counter) - 1 - static_cast<int>(counter_age)) % ovf + ovf) % ovf + 1;
      t.data[0] = static_cast<std::uint8_t>(aged);
      out.push(t);
    }
  }
};

class SimBusIo final : public CycleIo {
 public:
  std::int64_t t = 1'000'000'000;
  std::array<SimDrive, 2> drives{};
  std::uint8_t overflow = 16;
  int garbage = 0;  // garbage frames queued with the next SYNC's answers
  FrameQueue rx, late;
  std::uint64_t syncs = 0;

  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override {
    if (d > t) t = d;
  }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    t += 20'000;
    if (f.id == 0x080) {
      ++syncs;
      for (auto& d : drives) d.plant_step();
      queue_garbage();
      for (auto& d : drives) {
        if (d.silent) continue;
        d.tpdos(f.len == 1 ? f.data[0] : 0, overflow, d.deliver_late ? late : rx);
      }
      return true;
    }
    for (auto& d : drives)
      if (f.id == 0x200u + d.node) d.on_rpdo(f);
    return true;
  }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    if (rx.pop(f)) {
      t += 100'000;
      return true;
    }
    if (deadline > t) t = deadline;  // waited in vain; what was slow arrives now, after the deadline
    can::CanFrame l;
    while (late.pop(l)) rx.push(l);
    return false;
  }

 private:
  void queue_garbage() noexcept {
    for (int g = 0; g < garbage; ++g) {
      can::CanFrame f;
      switch (g % 5) {
        case 0: f.id = 0x3A5; f.len = 8; break;                    // a foreign id
        case 1: f.id = 0x181; f.len = 2; break;                    // our TPDO id, too short
        case 2: f.id = 0x181; f.len = 8; f.rtr = true; break;      // an RTR frame on our id
        case 3: f.id = 0x20000004; f.len = 8; f.error = true; break;  // an error frame
        default: f.id = 0x281; f.len = 1; f.data[0] = 3; break;    // a counter frame without TPDO1
      }
      rx.push(f);
    }
  }
};

// ---- the scenario -------------------------------------------------------------------------------

constexpr int kPassCycles = 4000;

struct Scenario {
  BusCycle& cycle;
  SimBusIo& io;
  TelemetryRing& ring;
  std::array<LawCommand, 2> slot_cmd{};   // prepared non-RT before the run (reference generator switch)
  std::array<bool, 2> slot_ready{};
  std::int64_t next = 2'000'000'000;
  std::uint64_t telemetry = 0, controlling_cycles = 0;
  double u_sum_abs = 0.0;
  // reference.type external on axis 1 (nullptr: none): a client writing into this segment between
  // cycles, through every path of the exchange (fresh, stale -> held -> safe reference, resumed by a
  // new pid, NaN and over-limit commands, AFC requests, an odd seq left by a writer that died).
  exchange::Segment* client = nullptr;  // the client's command file (claimed before the run)
  std::uint64_t token = 0;
  std::uint64_t client_seq = 0;
  std::uint32_t client_pid = 4242;

  void client_events(int k) noexcept {
    if (client == nullptr) return;
    const bool writing = (k >= 10 && k < 1400) || (k >= 1600 && k < 3500);
    if (k == 1600) {  // a new client process: new pid, sequence from 0
      client_pid = client_pid == 4242 ? 4243 : 4242;
      client_seq = 0;
    }
    if (!writing) return;
    exchange::Command c;
    c.client_pid = client_pid;
    c.token = token;
    c.client_seq = ++client_seq;
    c.reference_nm = 5.0 * std::sin(0.01 * k);
    c.feedforward_nm = k % 7 == 0 ? 0.5 : 0.0;
    c.flags = exchange::kFlagFeedforward | (k >= 1000 && k < 1200 ? exchange::kFlagAfcOn : 0u);
    if (k == 700) c.reference_nm = std::nan("");
    if (k == 701) c.reference_nm = 1e3;
    if (k == 702) c.flags = 0x80;
    if (k == 2900) {  // a writer that died mid-write: seq stays odd until the next write
      client->command.seq.store(client->command.seq.load() | 1u);
      return;
    }
    exchange::write_command(client->command, c);
  }

  void command(std::size_t axis, LawCommand::Kind kind, double a = 0.0, int harmonic = 0,
               std::int8_t afc_kind = 0) noexcept {
    LawCommand c;
    c.kind = kind;
    c.a = a;
    c.harmonic = harmonic;
    c.afc_kind = afc_kind;
    cycle.axis(axis).commands.try_push(c);
  }
  void request(AxisRequest r) noexcept {
    for (std::size_t i = 0; i < cycle.axis_count(); ++i) cycle.axis(i).request.store(r);
  }

  // The events of cycle k of a pass (what the non-RT side and the bus do between two cycles).
  void events(int k) noexcept {
    client_events(k);
    using K = LawCommand::Kind;
    SimDrive& d0 = io.drives[0];
    SimDrive& d1 = io.drives[1];
    switch (k) {
      case 0: request(AxisRequest::enable); break;
      case 20: request(AxisRequest::run); break;
      case 300: command(0, K::afc_off); command(1, K::afc_on, 0, 0, 1); break;
      case 500: command(0, K::afc_on, 0, 0, 2); command(1, K::afc_on, 0, 0, 0); break;
      case 700: command(0, K::gain, 60.0, 2); command(1, K::reference_constant, 3.0); break;
      case 800: command(0, K::afc_reset); io.garbage = 5; break;
      case 820: io.garbage = 0; break;
      case 900: d0.silent = true; break;                       // 2 missed: held
      case 902: d0.silent = false; break;
      case 1000: d1.silent = true; break;                      // 8 missed: stale, zero torque
      case 1008: d1.silent = false; break;
      case 1100: d0.deliver_late = true; d1.deliver_late = true; break;  // after the deadline
      case 1103: d0.deliver_late = false; d1.deliver_late = false; break;
      case 1200: d0.counter_age = 2; break;                    // sample counter: 2 SYNCs old
      case 1204: d0.counter_age = 0; d0.drop_counter_frame = true; break;  // TPDO1 without counter
      case 1206: d0.drop_counter_frame = false; break;
      case 1300:
        if (slot_ready[0]) cycle.axis(0).commands.try_push(slot_cmd[0]);
        command(1, K::reset);
        break;
      case 1500: d1.fault = true; break;                       // statusword fault on axis 1
      case 1510: cycle.axis(1).request.store(AxisRequest::fault_reset); break;
      case 1530: cycle.axis(1).request.store(AxisRequest::run); break;
      case 1800: command(0, K::afc_on, 0, 0, 1); command(1, K::gain, 2.0, 4); break;
      case 2000: request(AxisRequest::ramp_down); break;       // shutdown ramp (10 cycles)
      case 2300: request(AxisRequest::disable); break;
      case 2400: request(AxisRequest::run); break;             // back to control: law reset
      case 2600:
        if (slot_ready[1]) cycle.axis(1).commands.try_push(slot_cmd[1]);
        command(0, K::reference_constant, -2.0);
        break;
      case 3000: command(0, K::afc_off); command(1, K::afc_reset); io.garbage = 3; break;
      case 3050: io.garbage = 0; d0.fault = true; d1.silent = true; break;
      case 3060: request(AxisRequest::fault_reset); d1.silent = false; break;
      case 3100: request(AxisRequest::run); command(0, K::afc_on); break;
      case 3700: request(AxisRequest::ramp_down); break;
      case 3800: request(AxisRequest::off); break;             // re-configuration
      case 3900: request(AxisRequest::enable); break;
      default: break;
    }
  }

  void pass() noexcept {
    for (int k = 0; k < kPassCycles; ++k) {
      events(k);
      const std::int64_t d = next;
      io.sleep_until_ns(d);
      cycle.cycle_from_rt(d, io.now_ns());
      next += 1'000'000;
      for (std::size_t i = 0; i < cycle.axis_count(); ++i)
        if (cycle.axis(i).controlling.load(std::memory_order_relaxed)) ++controlling_cycles;
      // The telemetry writer's side of the ring.
      TelemetrySample s;
      while (ring.try_pop(s)) {
        ++telemetry;
        u_sum_abs += std::fabs(s.u_nm);
      }
    }
  }
};

long minor_faults_of_this_thread() noexcept {
  rusage ru{};
  getrusage(RUSAGE_THREAD, &ru);
  return ru.ru_minflt;
}

DaemonConfig two_axis_config() {
  DaemonConfig cfg = load_daemon_config(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued-2axes.yaml");
  cfg.shutdown.ramp_ms = 10;
  // Axis 0 with the SYNC sample counter (TPDO2), axis 1 without: both TPDO paths of the cycle.
  cfg.cycle.sync_counter_overflow = 16;
  cfg.axes[0].pdo.sample_counter_index = 0x2111;
  return cfg;
}

struct RunResult {
  bool locked = false;
  std::string lock_message;
  CallCounts warmup_calls, calls;
  long warmup_faults = 0, faults = 0;
  std::uint64_t telemetry = 0, controlling_cycles = 0;
  double u_sum_abs = 0.0;
};

}  // namespace

TEST(WholeCycle, allocation_hooks_see_every_allocation_function) {
  ASSERT_TRUE(kHooksInstalled) << "no way to count allocations in this build";
  // Each pointer escapes (clang removes an allocation whose pointer is only freed again).
  const auto escape = [](void* ptr) { __asm__ volatile("" : : "g"(ptr) : "memory"); };
  const CallCounts before = CallCounts::now();
  auto* v = new std::vector<int>(100);
  escape(v);
  delete v;
  void* p = std::malloc(64);
  escape(p);
  std::free(p);
  p = std::calloc(4, 16);
  escape(p);
  p = std::realloc(p, 256);
  escape(p);
  std::free(p);
  p = std::aligned_alloc(64, 128);
  escape(p);
  std::free(p);
  void* q = nullptr;
  ASSERT_EQ(posix_memalign(&q, 64, 128), 0);
  escape(q);
  std::free(q);
  auto* big = new (std::align_val_t{128}) double[4];
  escape(big);
  ::operator delete[](big, std::align_val_t{128});
  const CallCounts d = CallCounts::now() - before;
  EXPECT_GE(d.n[kNew], 1) << d.describe();
  EXPECT_GE(d.n[kNewAligned], 1) << d.describe();
  EXPECT_GE(d.n[kDeleteSized] + d.n[kDelete], 1) << d.describe();
  EXPECT_GE(d.n[kDeleteAligned], 1) << d.describe();
  if (kCFunctionsCounted) {
    EXPECT_GE(d.n[kFree], 5) << d.describe();
  }
  if (kCFunctionsInterposed) {
    EXPECT_GE(d.n[kMalloc], 2) << d.describe();
    EXPECT_EQ(d.n[kCalloc], 1) << d.describe();
    EXPECT_EQ(d.n[kRealloc], 1) << d.describe();
    EXPECT_GE(d.n[kAlignedAlloc], 2) << d.describe();
    EXPECT_EQ(d.n[kPosixMemalign], 1) << d.describe();
  } else if (kCFunctionsCounted) {
    EXPECT_GE(d.n[kMalloc], 5) << d.describe();  // the sanitizer's hook sees each of them
  }
}

// Axis 1 (joint2) with `reference.type: external` (the 2-axis config with its reference replaced).
DaemonConfig two_axis_config_with_external_axis() {
  std::ifstream f(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued-2axes.yaml");
  std::stringstream ss;
  ss << f.rdbuf();
  std::string text = ss.str();
  const std::string gravity = "    reference:\n      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50";
  const auto p = text.rfind(gravity);
  EXPECT_NE(p, std::string::npos) << "test bug: joint2's reference not found";
  if (p != std::string::npos)
    text.replace(p, gravity.size(),
                 "    reference:\n      type: external\n      hold_cycles: 3\n      fallback_cycles: 20\n"
                 "      ramp_ms: 50\n      safe: configured\n      safe_afc_on: true\n"
                 "      safe_reference: {type: gravity, amplitude_nm: 35.4, gear_ratio: 50}");
  DaemonConfig cfg = load_daemon_config_string(text, "hdtorqued-2axes-external.yaml");
  cfg.shutdown.ramp_ms = 10;
  cfg.cycle.sync_counter_overflow = 16;
  cfg.axes[0].pdo.sample_counter_index = 0x2111;
  return cfg;
}

void check_whole_cycle(const DaemonConfig& cfg, exchange::Segment* external_axis1) {
  ASSERT_TRUE(kHooksInstalled) << "no way to count allocations in this build";
  // Non-RT set-up, as the service does it: config, laws, cycle, telemetry ring.
  auto io = std::make_unique<SimBusIo>();
  io->overflow = cfg.cycle.sync_counter_overflow;
  io->drives[0].node = 1;
  io->drives[0].sample_counter = true;
  io->drives[1].node = 2;
  std::vector<std::unique_ptr<AxisLaw>> laws;
  std::vector<TorqueLaw*> torque_laws;
  std::vector<ReferenceSource*> sources;  // bound next to the laws, as the service does
  for (const auto& ax : cfg.axes) {
    auto law = make_torque_law_non_rt(ax);
    if (ax.external && external_axis1 != nullptr) law->attach_external_non_rt(external_axis1, ax.external->freshness);
    torque_laws.push_back(law.get());
    sources.push_back(law->external());
    laws.push_back(std::move(law));
  }
  auto ring = std::make_unique<TelemetryRing>();
  auto stats = std::make_unique<CycleStats>();
  BusCycle cycle(make_bus_cycle_config_non_rt(cfg), std::move(laws), *io, *ring, *stats, sources);
  Scenario sc{cycle, *io, *ring};
  // The client's claim: its sealed command file, checked and mapped by the non-RT side.
  exchange::SegmentResult command_file;
  if (external_axis1 != nullptr) {
    command_file = exchange::create_command_file_non_rt("default", cfg.axes[1].name);
    ASSERT_TRUE(command_file.ok) << command_file.message;
    const ClaimOutcome o = torque_laws[1]->external()->claim_non_rt(command_file.segment.fd(), 4242, 0, cfg.axes[1].name);
    ASSERT_EQ(o.kind, ClaimOutcome::Kind::ok) << o.message;
    sc.client = command_file.segment.get();
    sc.token = o.token;
  }
  // The generator switches of the scenario, prepared by the non-RT side (passes 2 and 3 reuse them:
  // a prepared slot is taken once; later pushes of the same command switch to the same slot).
  control::ReferenceConfig sine = torque_laws[0]->configured_reference();
  sc.slot_ready[0] = torque_laws[0]->prepare_reference_non_rt(sine, sc.slot_cmd[0]);
  sc.slot_ready[1] = torque_laws[1]->prepare_reference_non_rt(torque_laws[1]->configured_reference(), sc.slot_cmd[1]);

  RunResult res;
#if defined(HDT_SANITIZED) && !defined(HDT_RTSAN)
  res.lock_message = "sanitizer build: its shadow memory cannot be locked";
#else
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) res.locked = true;
  else res.lock_message = std::string("mlockall(MCL_CURRENT|MCL_FUTURE): ") + std::strerror(errno) +
                          " (needs CAP_IPC_LOCK or a memlock limit)";
#endif
  rt::RtThread th(512 * 1024, [&] {
    // Inside the RT thread, as in the daemon: signals (blocked at creation), stack pre-faulting.
    rt::block_signals_non_rt();
    rt::prefault_stack_non_rt(256 * 1024);
    const CallCounts c0 = CallCounts::now();
    const long f0 = minor_faults_of_this_thread();
    sc.pass();  // warm-up
    const CallCounts c1 = CallCounts::now();
    const long f1 = minor_faults_of_this_thread();
    sc.pass();
    sc.pass();
    const long f2 = minor_faults_of_this_thread();
    const CallCounts c2 = CallCounts::now();
    res.warmup_calls = c1 - c0;
    res.calls = c2 - c1;
    res.warmup_faults = f1 - f0;
    res.faults = f2 - f1;
  });
  th.join();
  if (res.locked) munlockall();
  res.telemetry = sc.telemetry;
  res.controlling_cycles = sc.controlling_cycles;
  res.u_sum_abs = sc.u_sum_abs;

  // The scenario went through the cycle's paths (3 passes).
  // One sample per axis and cycle, except in the 100 cycles of each pass with both axes off.
  EXPECT_EQ(res.telemetry, 2u * 3u * (kPassCycles - 100));
  EXPECT_GT(res.controlling_cycles, 2u * 3u * 2000u) << res.controlling_cycles;
  EXPECT_GT(res.u_sum_abs, 0.0);
  EXPECT_GT(stats->missed_tpdos.load(), 0u);
  EXPECT_GT(stats->foreign_frames.load(), 0u);
  EXPECT_GT(cycle.axis(0).late_tpdos.load(), 0u);
  EXPECT_GT(cycle.axis(0).bad_sample_counters.load(), 0u);
  EXPECT_GE(cycle.axis(1).law_resets.load(), 3u * 3u);
  EXPECT_GT(io->drives[0].nonzero_rpdos, 0u);
  EXPECT_GT(io->drives[1].nonzero_rpdos, 0u);
  EXPECT_EQ(torque_laws[0]->afc_mode_from_any(), control::AfcMode::dob);  // last command: afc on (configured)
  if (external_axis1 != nullptr) {
    // The exchange went through its paths: switches both ways and every rejection kind staged.
    const ExternalReference* x = torque_laws[1]->external();
    ASSERT_NE(x, nullptr);
    const ExternalCounters xc = x->counters_from_any();
    EXPECT_GE(xc.to_held, 3u);
    EXPECT_GE(xc.to_safe, 3u);
    EXPECT_GE(xc.to_external, 6u);
    EXPECT_GE(xc.rejected[static_cast<std::size_t>(exchange::Reject::non_finite)], 3u);
    EXPECT_GE(xc.rejected[static_cast<std::size_t>(exchange::Reject::over_limit)], 3u);
    EXPECT_GE(xc.rejected[static_cast<std::size_t>(exchange::Reject::bad_flags)], 3u);
    EXPECT_GE(xc.rejected[static_cast<std::size_t>(exchange::Reject::torn)], 3u);
    exchange::State st;
    ASSERT_TRUE(exchange::try_read_state(external_axis1->state, st));
    EXPECT_EQ(st.cycle, cycle.sync_count()) << "the state block carries the last cycle's number";
  }

  std::printf("whole cycle: %d cycles x 2 axes measured after a %d-cycle warm-up: %ld allocation calls "
              "(%s), %ld minor page faults%s; warm-up: %ld allocation calls, %ld minor page faults\n",
              2 * kPassCycles, kPassCycles, res.calls.total(), res.calls.describe().c_str(), res.faults,
              res.locked ? "" : " (memory not locked)", res.warmup_calls.total(), res.warmup_faults);
  EXPECT_EQ(res.calls.total(), 0) << "allocation calls in the RT cycle after the warm-up: " << res.calls.describe();
  if (!res.locked) GTEST_SKIP() << "page-fault part skipped: " << res.lock_message;
  EXPECT_EQ(res.faults, 0) << "minor page faults of the RT thread after the warm-up";
}

TEST(WholeCycle, allocates_nothing_and_faults_no_page_after_warmup) { check_whole_cycle(two_axis_config(), nullptr); }

TEST(WholeCycle, allocates_nothing_with_an_axis_on_an_external_reference) {
  const DaemonConfig cfg = two_axis_config_with_external_axis();
  ASSERT_TRUE(cfg.axes[1].external.has_value());
  auto seg = std::make_unique<exchange::Segment>();
  exchange::initialise_segment_non_rt(*seg, cfg.axes[1].name, 1'000'000);
  check_whole_cycle(cfg, seg.get());
}
