// impedance_client: a 1 kHz joint impedance loop on hdtorqued's torque exchange (C++17, the single
// header <hdtorque/client.h>). Per cycle
//     r = k (θ_target − θ) − d ω + g(θ)
// with θ, ω the motor-side angle and speed the daemon publishes (divide by the gear ratio for the
// output side if the gravity model needs it), g(θ) = m_gl · cos(θ / ratio) a single-link gravity
// term, and the reference clipped to ±limit and to the axis' torque limit the service publishes
// (hdtorque::client::clip_to_limit: the service rejects commands beyond it). One line per second:
// cycle, θ, ω, r, measured torque, reference source, the service's rejection counts (by reason) and
// whether the last command was rejected (Client::last_rejection()).
//
//   impedance_client [--axis NAME] [--instance NAME] [--k NM_PER_RAD] [--d NMS_PER_RAD]
//                    [--target RAD] [--gravity NM] [--ratio N] [--limit NM] [--seconds S]
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <hdtorque/client.h>

// The version of the build it came with (a copy built elsewhere says "unknown").
#if __has_include("hdtorque_version.h")
#include "hdtorque_version.h"
#define HDT_EXAMPLE_VERSION HDT_VERSION
#define HDT_EXAMPLE_REVISION HDT_GIT_REVISION
#else
#define HDT_EXAMPLE_VERSION "unknown"
#define HDT_EXAMPLE_REVISION "unknown"
#endif

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  std::string axis = "axis0", instance = "default";
  double k = 2.0, d = 0.05, target = 0.0, gravity = 0.0, ratio = 50.0, limit = 20.0, seconds = 0.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::puts("usage: hdtorque-impedance-example [--axis NAME] [--instance NAME] [--k NM_PER_RAD] [--d NMS_PER_RAD]\n"
                "                                  [--target RAD] [--gravity NM] [--ratio N] [--limit NM] [--seconds S]\n"
                "       hdtorque-impedance-example --version | --help\n"
                "  A 1 kHz joint impedance loop on hdtorqued's torque exchange: r = k (target - theta) - d omega\n"
                "  + gravity cos(theta / ratio), clipped to +-limit and to the axis' torque limit; one line per\n"
                "  second with the reference source and the service's rejection counts. The axis needs\n"
                "  reference: {type: external, ...} in the daemon's configuration (docs/client-interface.md).\n"
                "  Defaults: --axis axis0 --instance default --k 2 --d 0.05 --limit 20; --seconds 0 = until SIGINT.\n"
                "\n"
                "EXAMPLES\n"
                "  hdtorque-impedance-example --axis joint1 --seconds 5\n"
                "  hdtorque-impedance-example --axis joint1 --instance can1 --k 5 --d 0.1 --target 3.14");
      return 0;
    }
    if (a == "--version") {
      std::printf("hdtorque-impedance-example %s (git %s)\n", HDT_EXAMPLE_VERSION, HDT_EXAMPLE_REVISION);
      return 0;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "impedance_client: %s needs a value\n", a.c_str());
      return 2;
    }
    const char* v = argv[++i];
    if (a == "--axis") axis = v;
    else if (a == "--instance") instance = v;
    else if (a == "--k") k = std::atof(v);
    else if (a == "--d") d = std::atof(v);
    else if (a == "--target") target = std::atof(v);
    else if (a == "--gravity") gravity = std::atof(v);
    else if (a == "--ratio") ratio = std::atof(v);
    else if (a == "--limit") limit = std::atof(v);
    else if (a == "--seconds") seconds = std::atof(v);
    else {
      std::fprintf(stderr, "impedance_client: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    auto c = hdtorque::client::Client::open(axis, instance);
    const auto cl = c.claim();
    if (!cl.ok) {
      std::fprintf(stderr, "impedance_client: %s\n", cl.message.c_str());
      return 1;
    }
    std::uint64_t next_print = hdtorque::client::monotonic_ns() + 1'000'000'000ull;
    const std::uint64_t t_end = seconds > 0 ? hdtorque::client::monotonic_ns() + static_cast<std::uint64_t>(seconds * 1e9) : 0;
    constexpr int kTornLimit = 100;  // consecutive cycles without a whole state copy
    int torn_in_row = 0;
    unsigned long long torn_total = 0;
    while (!g_stop && (t_end == 0 || hdtorque::client::monotonic_ns() < t_end)) {
      if (!c.wait_next_cycle(std::chrono::milliseconds(100))) {
        std::fprintf(stderr, "impedance_client: no cycle for 100 ms\n");
        continue;
      }
      hdtorque::exchange::State s;
      if (!c.try_read_state(s)) {
        // The RT writer was preempted mid-publication: skip this cycle (the service holds the last
        // command for its hold_cycles), give up only when it lasts.
        if (++torn_in_row > kTornLimit) {
          std::fprintf(stderr, "impedance_client: state block in mid-write on %d cycles in a row (service gone?)\n",
                       torn_in_row);
          return 1;
        }
        ++torn_total;
        continue;
      }
      torn_in_row = 0;
      double r = k * (target - s.motor_position_rad) - d * s.motor_speed_rad_s +
                 gravity * std::cos(s.motor_position_rad / ratio);
      r = hdtorque::client::clip_to_limit(r, limit, s);
      const hdtorque::exchange::Reject last = c.last_rejection();  // of the previous command
      c.write_reference(r, 0.0, true);
      if (hdtorque::client::monotonic_ns() >= next_print) {
        next_print += 1'000'000'000ull;
        std::string why;
        for (std::size_t i = 0; i < hdtorque::exchange::kRejectCount; ++i)
          if (s.rejected[i] != 0)
            why += std::string(why.empty() ? " (" : ", ") +
                   hdtorque::exchange::reject_name(static_cast<hdtorque::exchange::Reject>(i)) + " " +
                   std::to_string(s.rejected[i]);
        if (!why.empty()) why += ")";
        std::printf("cycle %llu  theta %+9.4f rad  omega %+9.3f rad/s  r %+8.3f Nm  y %+8.3f Nm  source %s  "
                    "limit %.3f Nm  rejected %llu%s  last %s  torn-reads %llu\n",
                    static_cast<unsigned long long>(s.cycle), s.motor_position_rad, s.motor_speed_rad_s, r,
                    s.sensor_torque_nm,
                    hdtorque::exchange::source_name(static_cast<hdtorque::exchange::Source>(s.source)),
                    s.torque_limit_nm, static_cast<unsigned long long>(hdtorque::client::rejected_total(s)),
                    why.c_str(),
                    last == hdtorque::exchange::Reject::count ? "accepted" : hdtorque::exchange::reject_name(last),
                    torn_total);
        std::fflush(stdout);
      }
    }
  } catch (const hdtorque::client::ClientError& e) {
    std::fprintf(stderr, "impedance_client: %s\n", e.what());
    return 1;
  }
  return 0;
}
