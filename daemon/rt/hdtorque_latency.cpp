// hdtorque-latency: the RT loop's setup and absolute-time wait without a bus, for comparing the
// machine's wake-up lateness with cyclictest side by side.
//
//   hdtorque-latency --period-us 1000 --cycles 10000 --priority 80 [--cpu N] [--no-mlock]
//
// Wake-up lateness = (time after clock_nanosleep returns) − (deadline t0 + k·T), in µs. The last
// line printed is always "min A avg B p99 C p99.9 D max E" (µs).
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "common/version.h"
#include "daemon/rt/clock.h"
#include "daemon/rt/histogram.h"
#include "daemon/rt/rt_setup.h"

namespace {

void usage(std::FILE* to) {
  std::fprintf(to,
               "usage: hdtorque-latency --period-us N --cycles N --priority P [--cpu C] "
               "[--no-mlock] [--require-rt]\n"
               "       hdtorque-latency --version | --help\n"
               "  prints min/avg/p99/p99.9/max wake-up lateness in microseconds as its last line\n"
               "\n"
               "EXAMPLES\n"
               "  sudo hdtorque-latency --period-us 1000 --cycles 60000 --priority 80 --require-rt\n"
               "  hdtorque-latency --period-us 1000 --cycles 5000 --priority 0 --no-mlock   # any user\n");
}

bool parse_long(const char* s, long lo, long hi, long& out) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s, &end, 10);
  if (errno != 0 || end == s || *end != '\0' || v < lo || v > hi) return false;
  out = v;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  long period_us = 1000, cycles = 10000, priority = 80, cpu = -1;
  bool mlock = true, require = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](long lo, long hi, long& out) {
      if (i + 1 >= argc || !parse_long(argv[i + 1], lo, hi, out)) {
        std::fprintf(stderr, "hdtorque-latency: %s needs an integer in %ld..%ld\n", a.c_str(), lo,
                     hi);
        std::exit(2);
      }
      ++i;
    };
    if (a == "--period-us") value(10, 1000000, period_us);
    else if (a == "--cycles") value(1, 1000000000, cycles);
    else if (a == "--priority") value(0, 99, priority);
    else if (a == "--cpu") value(-1, 4095, cpu);
    else if (a == "--no-mlock") mlock = false;
    else if (a == "--require-rt") require = true;
    else if (a == "-h" || a == "--help") { usage(stdout); return 0; }
    else if (a == "--version") { std::printf("%s\n", hdtorque::version_line("hdtorque-latency").c_str()); return 0; }
    else { std::fprintf(stderr, "hdtorque-latency: unknown argument '%s'\n", a.c_str()); usage(stderr); return 2; }
  }

  hdtorque::rt::RtSetupConfig cfg;
  cfg.priority = static_cast<int>(priority);
  cfg.cpu = static_cast<int>(cpu);
  cfg.lock_memory = mlock;
  cfg.thread_name = "hdt-latency";
  cfg.require_realtime = require;
  const auto setup = hdtorque::rt::apply_rt_setup_non_rt(cfg);
  for (const auto& s : setup.steps)
    std::fprintf(stderr, "hdtorque-latency: %s: %s%s\n", s.name.c_str(), s.ok ? "" : "FAILED: ",
                 s.message.c_str());
  if (!setup.all_ok() && require) {
    std::fprintf(stderr, "hdtorque-latency: real-time setup required but failed\n");
    return 1;
  }

  auto hist = std::make_unique<hdtorque::rt::LatencyHistogram>();
  const std::int64_t period_ns = period_us * 1000;
  hdtorque::rt::PeriodicSchedule sched(hdtorque::rt::monotonic_ns() + period_ns, period_ns);
  std::uint64_t overruns = 0;
  for (long k = 0; k < cycles; ++k) {
    hdtorque::rt::sleep_until_ns_from_rt(sched.next_ns());
    std::uint64_t skipped = 0;
    const std::int64_t late = sched.advance(hdtorque::rt::monotonic_ns(), skipped);
    hist->record_from_rt(late);
    if (skipped) overruns += skipped;
  }
  const auto s = hist->summary_non_rt();
  std::printf("period %ld us, cycles %ld, priority %ld, skipped periods %llu\n", period_us, cycles,
              priority, static_cast<unsigned long long>(overruns));
  std::printf("min %.1f avg %.1f p99 %.0f p99.9 %.0f max %.1f\n", s.min_us, s.avg_us, s.p99_us,
              s.p999_us, s.max_us);
  return 0;
}
