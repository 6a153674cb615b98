// arm_client: one process commanding every joint of a multi-bus arm through hdtorqued's torque
// exchange (C++17, the single header <hdtorque/client.h>). Each joint is an axis of some
// instance (one instance per CAN bus); the client opens and claims all of them, and in every cycle
// of a joint's own bus (each bus has its own SYNC: their cycles need not keep pace), until the first
// joint has had --cycles, writes that joint an impedance + gravity-like reference
//     r_j = k (θ_target − θ_j/N) − d ω_j/N + g_j sin(2π f t_j + φ_j)      (t_j: the joint's cycles × T)
// (θ_j, ω_j motor-side, N the gear ratio, g_j = gravity · (1 − 0.15 j), φ_j = j·π/3), clipped to
// ±limit, with its slope (write_reference_with_rate: the service previews r by it, so the torque is
// not late by the closed loop's delay)
//     dr_j/dt = −k ω_j/N + 2π f g_j cos(2π f t + φ_j)
// (the damping term's d α_j/N is left out: the client has no acceleration; 0 while r is clipped).
// Per joint it records OUT_DIR/INSTANCE.AXIS.csv:
//     cycle            the joint's state cycle when the reference was written
//     seq              the command's client_seq
//     reference_nm     the reference written
//     in_use_nm        the reference the daemon reports in use (State::reference_nm)
//     source           State::source (which reference the axis follows)
//     measured_nm      the measured (sensor) torque
//     latency_cycles   cycles from the write until a state block reported client_seq_seen >= seq
//                      (the daemon took the command and sends it in the next RPDO); -1 while pending
//     motor_position_rad, motor_speed_rad_s   the axis' motor angle and speed (State), for the
//                      ripple per harmonic of the motor angle (tools/plot_arm.py)
//     afc_on           State::afc_on: 1 while the axis' AFC runs
//     fault_flags      State::fault_flags (0: the axis is controlling, no fault)
// Every command requests the axis' AFC (the exchange's AFC flag; the mode is the axis' configured
// afc.mode), unless --afc-off: then none does and the AFC stays off (a comparison run).
// The latency of a command is written on the row of the command once it is known (rows are written
// when their latency is known, or at the end).
//
//   arm_client --joint INSTANCE:AXIS [--joint ...] --out DIR [--cycles N] [--k K] [--d D]
//              [--target RAD] [--gravity NM] [--frequency HZ] [--ratio N] [--limit NM]
//              [--timeout-s S] [--afc-off]
// Exit: 0 done, 1 an axis could not be opened or claimed or stopped publishing, 2 usage.
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <string>
#include <thread>
#include <vector>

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

struct Pending {
  std::uint64_t seq = 0, cycle = 0;
  double ref = 0.0, in_use = 0.0, measured = 0.0;
  double theta = 0.0, omega = 0.0;
  std::uint32_t source = 0, afc_on = 0, fault_flags = 0;
};

struct Joint {
  std::string instance, axis;
  std::unique_ptr<hdtorque::client::Client> client;
  std::FILE* csv = nullptr;
  std::deque<Pending> pending;  // written, latency not yet known
  std::uint64_t seq = 0;        // client_seq of our next command
  std::uint64_t last_cycle = 0;
  int torn_in_row = 0;          // cycles in a row without a whole state copy
  bool fresh_cycle = false;     // served a new cycle since the main loop last read the clock
};

void write_row(Joint& j, const Pending& p, long latency) {
  std::fprintf(j.csv, "%llu,%llu,%.6f,%.6f,%u,%.6f,%ld,%.6f,%.6f,%u,%u\n", static_cast<unsigned long long>(p.cycle),
               static_cast<unsigned long long>(p.seq), p.ref, p.in_use, p.source, p.measured, latency, p.theta,
               p.omega, p.afc_on, p.fault_flags);
}

// The command line; the defaults are the ones --help shows.
struct Options {
  std::vector<std::string> specs;  // --joint INSTANCE:AXIS, in order
  std::string out;
  long cycles = 5000;
  double k = 2.0, d = 0.05, target = 0.0, gravity = 5.0, freq = 0.5, ratio = 50.0, limit = 20.0, timeout_s = 5.0;
  bool afc = true;  // every command requests the AFC; --afc-off: none does
};

constexpr int kGoOn = -1;  // parse_args / open_joints: no reason to exit

// Reads argv into `o`. Returns kGoOn, or the exit code: 0 after --help / --version, 2 on a usage error.
int parse_args(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::puts("usage: arm_client --joint INSTANCE:AXIS [--joint ...] --out DIR [--cycles N] [--k K] [--d D]\n"
                "                  [--target RAD] [--gravity NM] [--frequency HZ] [--ratio N] [--limit NM] [--timeout-s S]\n"
                "                  [--afc-off]\n"
                "  --afc-off   request no AFC (default: every command requests the axis' AFC), for a comparison run\n"
                "       arm_client --version | --help\n"
                "\n"
                "EXAMPLES\n"
                "  hdtorque-arm-client --joint can0:joint1 --joint can0:joint2 --out /tmp/arm --cycles 5000\n"
                "  hdtorque-arm-client --joint can0:joint1 --out /tmp/arm-off --afc-off\n"
                "  tools/demo.sh --arm     # six joints on three virtual buses, this client commanding all six");
      return 0;
    }
    if (a == "--version") {
      std::printf("hdtorque-arm-client %s (git %s)\n", HDT_EXAMPLE_VERSION, HDT_EXAMPLE_REVISION);
      return 0;
    }
    if (a == "--afc-off") {
      o.afc = false;
      continue;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "arm_client: %s needs a value\n", a.c_str());
      return 2;
    }
    const char* v = argv[++i];
    if (a == "--joint") o.specs.emplace_back(v);
    else if (a == "--out") o.out = v;
    else if (a == "--cycles") o.cycles = std::atol(v);
    else if (a == "--k") o.k = std::atof(v);
    else if (a == "--d") o.d = std::atof(v);
    else if (a == "--target") o.target = std::atof(v);
    else if (a == "--gravity") o.gravity = std::atof(v);
    else if (a == "--frequency") o.freq = std::atof(v);
    else if (a == "--ratio") o.ratio = std::atof(v);
    else if (a == "--limit") o.limit = std::atof(v);
    else if (a == "--timeout-s") o.timeout_s = std::atof(v);
    else {
      std::fprintf(stderr, "arm_client: unknown option '%s'\n", a.c_str());
      return 2;
    }
  }
  if (o.specs.empty() || o.out.empty() || o.cycles <= 0 || !(o.ratio > 0.0) || !(o.limit > 0.0) ||
      !(o.timeout_s > 0.0)) {
    std::fprintf(stderr, "arm_client: --joint INSTANCE:AXIS (at least one) and --out DIR are required; "
                         "--cycles, --ratio, --limit, --timeout-s must be positive\n");
    return 2;
  }
  return kGoOn;
}

// Opens and claims each --joint, writes it a first zero command and starts its CSV, in the order
// given. Returns kGoOn, or the exit code (1: not opened, claimed or writable; 2: a bad --joint).
int open_joints(const Options& o, std::vector<Joint>& joints) {
  for (const auto& s : o.specs) {
    const auto colon = s.find(':');
    if (colon == std::string::npos) {
      std::fprintf(stderr, "arm_client: --joint '%s': expected INSTANCE:AXIS\n", s.c_str());
      return 2;
    }
    Joint j;
    j.instance = s.substr(0, colon);
    j.axis = s.substr(colon + 1);
    try {
      j.client = std::make_unique<hdtorque::client::Client>(hdtorque::client::Client::open(j.axis, j.instance));
    } catch (const hdtorque::client::ClientError& e) {
      std::fprintf(stderr, "arm_client: %s\n", e.what());
      return 1;
    }
    if (auto cl = j.client->claim(); !cl.ok) {
      std::fprintf(stderr, "arm_client: %s:%s: %s\n", j.instance.c_str(), j.axis.c_str(), cl.message.c_str());
      return 1;
    }
    const std::string path = o.out + "/" + j.instance + "." + j.axis + ".csv";
    j.csv = std::fopen(path.c_str(), "w");
    if (j.csv == nullptr) {
      std::fprintf(stderr, "arm_client: cannot write %s: %s\n", path.c_str(), std::strerror(errno));
      return 1;
    }
    // client_seq starts at 0, the value an untouched State::client_seq_seen has: a first command of
    // zero torque takes seq 0, the recorded ones start at 1.
    j.client->write_reference(0.0);
    j.seq = 1;
    std::fputs("cycle,seq,reference_nm,in_use_nm,source,measured_nm,latency_cycles,motor_position_rad,"
               "motor_speed_rad_s,afc_on,fault_flags\n", j.csv);
    joints.push_back(std::move(j));
  }
  return kGoOn;
}

// What one cycle did for a joint.
enum class StepOutcome : std::uint8_t {
  commanded,  // a reference written
  skipped,    // the state block was in mid-write: no command this cycle
  failed,     // too many torn reads in a row, or the claim was lost (message printed)
};

// One cycle of joint `i` (the i-th --joint) at time t: reads its state, records the commands it
// has taken in, and writes it the clipped impedance + gravity-like reference of the header comment.
StepOutcome step_joint(Joint& j, std::size_t i, const Options& o, double t) {
  hdtorque::exchange::State s;
  if (!j.client->try_read_state(s)) {
    // Its RT writer was preempted mid-publication: this joint skips the cycle (its service holds
    // the last command for hold_cycles); only a run of them is an error.
    if (++j.torn_in_row > 100) {
      std::fprintf(stderr, "arm_client: %s:%s: state block in mid-write on %d cycles in a row\n",
                   j.instance.c_str(), j.axis.c_str(), j.torn_in_row);
      return StepOutcome::failed;
    }
    return StepOutcome::skipped;
  }
  j.torn_in_row = 0;
  j.last_cycle = s.cycle;
  // Commands the daemon has taken in by this state: their latency is known now.
  while (!j.pending.empty() && s.client_seq_seen >= j.pending.front().seq) {
    write_row(j, j.pending.front(), static_cast<long>(s.cycle - j.pending.front().cycle));
    j.pending.pop_front();
  }
  const double ji = static_cast<double>(i);
  const double g = o.gravity * (1.0 - 0.15 * ji) * std::sin(2.0 * M_PI * o.freq * t + ji * M_PI / 3.0);
  const double r_free = o.k * (o.target - s.motor_position_rad / o.ratio) - o.d * s.motor_speed_rad_s / o.ratio + g;
  const double r = hdtorque::client::clip_to_limit(r_free, o.limit, s);  // the service rejects commands beyond its limit
  const double g_rate = o.gravity * (1.0 - 0.15 * ji) * 2.0 * M_PI * o.freq * std::cos(2.0 * M_PI * o.freq * t + ji * M_PI / 3.0);
  const double rate = r == r_free ? -o.k * s.motor_speed_rad_s / o.ratio + g_rate : 0.0;
  if (!j.client->write_reference_with_rate(r, rate, 0.0, o.afc)) {
    std::fprintf(stderr, "arm_client: %s:%s: the claim was lost\n", j.instance.c_str(), j.axis.c_str());
    return StepOutcome::failed;
  }
  Pending p;
  p.seq = j.seq++;
  p.cycle = s.cycle;
  p.ref = r;
  p.in_use = s.reference_nm;
  p.measured = s.sensor_torque_nm;
  p.source = s.source;
  p.theta = s.motor_position_rad;
  p.omega = s.motor_speed_rad_s;
  p.afc_on = s.afc_on;
  p.fault_flags = s.fault_flags;
  if (j.pending.size() >= 10000) {  // never taken in: record it as such and move on
    write_row(j, j.pending.front(), -1);
    j.pending.pop_front();
  }
  j.pending.push_back(p);
  return StepOutcome::commanded;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse_args(argc, argv, o); rc != kGoOn) return rc;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  std::vector<Joint> joints;
  if (const int rc = open_joints(o, joints); rc != kGoOn) return rc;
  std::printf("arm_client: %zu joints claimed, %ld cycles, AFC %s\n", joints.size(), o.cycles,
              o.afc ? "requested" : "off (--afc-off)");
  std::fflush(stdout);

  const auto timeout = std::chrono::nanoseconds(static_cast<long long>(o.timeout_s * 1e9));
  int rc = 0;
  // Each joint on its own bus's cycles, polled together (poll_next_cycle: no clock, no syscall; a
  // new cycle of any joint is served at once), until the first joint has had --cycles; a joint whose
  // bus publishes nothing for --timeout-s stops the run.
  std::vector<long> done(joints.size(), 0);
  std::vector<std::chrono::steady_clock::time_point> last_new(joints.size(), std::chrono::steady_clock::now());
  while (!g_stop && rc == 0 && done[0] < o.cycles) {
    bool any_new = false;
    for (std::size_t i = 0; i < joints.size() && rc == 0; ++i) {
      Joint& j = joints[i];
      if (!j.client->poll_next_cycle()) continue;
      any_new = true;
      j.fresh_cycle = true;
      ++done[i];
      const double t = static_cast<double>(done[i]) * static_cast<double>(j.client->period_ns()) * 1e-9;
      if (step_joint(j, i, o, t) == StepOutcome::failed) rc = 1;
    }
    if (any_new) continue;
    const auto now = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < joints.size(); ++i) {
      if (joints[i].fresh_cycle) {
        joints[i].fresh_cycle = false;
        last_new[i] = now;
      } else if (now - last_new[i] > timeout) {
        std::fprintf(stderr, "arm_client: %s:%s published no cycle for %.1f s\n", joints[i].instance.c_str(),
                     joints[i].axis.c_str(), o.timeout_s);
        rc = 1;
      }
    }
    std::this_thread::sleep_for(std::chrono::microseconds(50));
  }
  for (auto& j : joints) {
    for (const auto& p : j.pending) write_row(j, p, -1);
    std::fclose(j.csv);
    j.client->write_reference(0.0);
    j.client->release();
  }
  std::printf("arm_client: done (%s)\n", rc == 0 ? "ok" : "stopped early");
  return rc;
}
