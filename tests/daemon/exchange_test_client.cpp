// hdtorque-exchange-test-client: the client process of the external-reference vcan test, through
// include/hdtorque/client.h. Opens the axis' segment (retrying until the service created it),
// claims it, then in lockstep with the state block: after the state of cycle k it writes
//   reference 0, feedforward f(k) = amplitude sin(2π (f0 t + (f1 − f0) t² / (2 T_c))), t = (k − k0) T
// (a chirp f0 -> f1 over T_c, repeated), or, with --constant NM, reference NM and no feedforward.
// One line per command to --log: "k_seen,ff_nm,reference_nm,source". Runs --cycles commands, or
// until killed when 0. A claim refused while another client's lease runs is retried for 60 s.
// --attack 1: a hostile client instead: tries to truncate the old shared-memory path, to truncate,
// grow, punch a hole in and map writable the state file it is handed, and to claim the held axis;
// prints one line per attempt and exits 0 when every one of them failed (5 otherwise).
// --attack-own-after N: the claim holder punches (madvise MADV_REMOVE) its own command file's
// writable mapping after N commands (must fail; exit 6 if it did not) and goes on streaming.
//   hdtorque-exchange-test-client --axis A [--instance I] --log FILE [--cycles N] [--amplitude NM]
//       [--f0 HZ] [--f1 HZ] [--chirp-s S] [--constant NM] [--attack 1] [--attack-own-after N]
#include <fcntl.h>
#include <linux/falloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "hdtorque/client.h"

int main(int argc, char** argv) {
  std::string axis = "joint1", instance = "default", log_path;
  long cycles = 0;
  double amplitude = 5.0, f0 = 2.0, f1 = 60.0, chirp_s = 1.0;
  bool constant = false, attack = false;
  double constant_nm = 0.0;
  long attack_own_after = -1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--axis") axis = v;
    else if (k == "--instance") instance = v;
    else if (k == "--log") log_path = v;
    else if (k == "--cycles") cycles = std::strtol(v, nullptr, 10);
    else if (k == "--amplitude") amplitude = std::strtod(v, nullptr);
    else if (k == "--f0") f0 = std::strtod(v, nullptr);
    else if (k == "--f1") f1 = std::strtod(v, nullptr);
    else if (k == "--chirp-s") chirp_s = std::strtod(v, nullptr);
    else if (k == "--constant") { constant = true; constant_nm = std::strtod(v, nullptr); }
    else if (k == "--attack") attack = std::strtol(v, nullptr, 10) != 0;
    else if (k == "--attack-own-after") attack_own_after = std::strtol(v, nullptr, 10);
    else { std::fprintf(stderr, "unknown option %s\n", k.c_str()); return 2; }
  }
  std::FILE* log = log_path.empty() ? nullptr : std::fopen(log_path.c_str(), "w");
  if (!log_path.empty() && log == nullptr) { std::perror(log_path.c_str()); return 1; }
  using hdtorque::client::Client;
  for (int attempt = 0;; ++attempt) {
    try {
      Client c = Client::open(axis, instance);
      if (attack) {
        int survived = 0;
        auto expect_fail = [&](const char* what, int rc) {
          std::printf("attack: %s: %s\n", what, rc == 0 ? "SUCCEEDED" : std::strerror(errno));
          if (rc == 0) ++survived;
        };
        const std::string shm = "/dev/shm/hdtorque." + instance + "." + axis;
        expect_fail(("truncate " + shm).c_str(), ::truncate(shm.c_str(), 0));
        auto r = hdtorque::client::detail::request(c.socket_path(), "exchange open axis=" + axis);
        if (r.fd < 0) { std::printf("attack: no state file: %s\n", r.status.c_str()); return 5; }
        expect_fail("ftruncate(state, 0)", ::ftruncate(r.fd, 0));
        expect_fail("ftruncate(state, 1 MiB)", ::ftruncate(r.fd, 1 << 20));
        expect_fail("fallocate(state, PUNCH_HOLE)", ::fallocate(r.fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, 0, 4096));
        void* w = ::mmap(nullptr, 4096, PROT_READ | PROT_WRITE, MAP_SHARED, r.fd, 0);
        expect_fail("mmap(state, PROT_WRITE, MAP_SHARED)", w == MAP_FAILED ? -1 : 0);
        void* ro = ::mmap(nullptr, 4096, PROT_READ, MAP_SHARED, r.fd, 0);
        expect_fail("madvise(state, MADV_REMOVE)", ro == MAP_FAILED ? -1 : ::madvise(ro, 4096, MADV_REMOVE));
        const auto cl = c.claim();
        std::printf("attack: second claim: %s\n", cl.ok ? "SUCCEEDED" : cl.message.c_str());
        if (cl.ok) ++survived;
        std::fflush(stdout);
        return survived == 0 ? 0 : 5;
      }
      auto cl = c.claim();
      for (int i = 0; !cl.ok && i < 600; ++i) {  // another client's lease may still run
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        cl = c.claim();
      }
      if (!cl.ok) { std::fprintf(stderr, "%s\n", cl.message.c_str()); return 1; }
      std::fprintf(stderr, "claimed %s as pid %u\n", axis.c_str(), c.pid());
      const double period = static_cast<double>(c.period_ns()) * 1e-9;
      long k0 = -1;
      for (long n = 0; cycles == 0 || n < cycles;) {
        if (!c.wait_next_cycle(std::chrono::seconds(30))) { std::fprintf(stderr, "no cycle for 30 s\n"); return 1; }
        const hdtorque::exchange::State s = c.read_state();
        const long k = static_cast<long>(s.cycle);
        if (k0 < 0) k0 = k;
        double ff = 0.0, r = 0.0;
        if (constant) {
          r = constant_nm;
        } else {
          const double t = std::fmod(static_cast<double>(k - k0) * period, chirp_s);
          ff = amplitude * std::sin(2.0 * M_PI * (f0 * t + (f1 - f0) * t * t / (2.0 * chirp_s)));
        }
        c.write_reference(r, ff, false);
        if (n == attack_own_after) {
          const int rc = ::madvise(c.command_segment(), 4096, MADV_REMOVE);
          std::fprintf(stderr, "attack-own: madvise(command file, MADV_REMOVE): %s\n", rc == 0 ? "SUCCEEDED" : std::strerror(errno));
          if (rc == 0) return 6;
        }
        if (log) std::fprintf(log, "%ld,%.9g,%.9g,%u\n", k, ff, s.reference_nm, s.source);
        if (log && n % 100 == 0) std::fflush(log);
        ++n;
      }
      if (log) std::fclose(log);
      return 0;
    } catch (const hdtorque::client::ClientError& e) {
      if (attempt > 600) { std::fprintf(stderr, "%s\n", e.what()); return 1; }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
}
