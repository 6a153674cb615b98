// reference.type external end to end on a real SocketCAN bus (vcan_ext): hd-vdrive in lockstep
// (config/scenarios/exchange_exact.yaml: the nominal plant, output locked, no ripple, no noise),
// hdtorqued with its axis on an external reference, and client processes built on
// include/hdtorque/client.h (hdtorque-exchange-test-client).
//   - latency: the client streams a chirp as feedforward on reference 0 in lockstep with the state
//     block; each RPDO captured on the bus, aligned by the SYNC counter (1..240) with the cycle
//     numbers the client saw, is matched with the one command whose value it carries: never the
//     command answering the same cycle's state, the documented one cycle when the client is on
//     time (a client late for the RT read is taken a cycle later: printed as a histogram);
//   - the client SIGKILLed: held, then the safe reference through the ramp, |u| within the limit;
//   - a hostile client while the claim is held: truncating the old /dev/shm path, truncating,
//     growing, hole-punching and remapping writable the sealed state file all fail, its claim is
//     refused; the holder's own hole punch in its command file fails; the service keeps running;
//   - a new client process: taken back (source external) once the lease expired, without restarting
//     the service.
// Time under user-mode Linux is not real: timeouts are generous bounds for things to happen at all.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/bus_capture.h"
#include "tests/support/child_process.h"
#include "tests/support/telemetry_csv.h"
#include "tests/support/text_util.h"

namespace fs = std::filesystem;
using namespace hdtorque::test;

namespace {

const std::string kIface = "vcan_ext";
const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;
constexpr double kRatedNm = 35.0;   // config/hdtorqued-demo.yaml limits.rated_torque_nm
constexpr double kLimitNm = 98.0;   // its controller.torque_limit_nm
constexpr int kRampCycles = 50;     // ramp_ms 50 below

struct ClientLine {
  long k = 0;
  double ff = 0.0, r = 0.0;
  unsigned source = 0;
};

std::vector<ClientLine> read_client_log(const std::string& path) {
  std::vector<ClientLine> v;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    ClientLine c;
    if (std::sscanf(line.c_str(), "%ld,%lf,%lf,%u", &c.k, &c.ff, &c.r, &c.source) == 4) v.push_back(c);
  }
  return v;
}

class ExternalBus : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/" + kIface)) GTEST_SKIP() << kIface << " does not exist (run through tools/vcan-run.sh)";
    static int n = 0;
    dir_ = fs::temp_directory_path() / ("hdtx-" + std::to_string(getpid()) + "-" + std::to_string(++n));
    fs::create_directories(dir_);
    sock_ = (dir_ / "ctl.sock").string();
    instance_ = "vt" + std::to_string(getpid()) + "x" + std::to_string(n);
    ::setenv("HDTORQUE_SOCKET", sock_.c_str(), 1);  // where the clients find the exchange
  }
  void TearDown() override {
    clients_.clear();
    if (daemon_) daemon_->stop(SIGTERM, 60);
    daemon_.reset();
    drive_.reset();
    if (::testing::Test::HasFailure()) {
      for (const char* name : {"hdtorqued", "client1", "client2", "attacker"}) {
        const std::string l = slurp(path(std::string(name) + ".log"));
        std::fprintf(stderr, "---- %s log (%zu bytes) ----\n%s\n", name, l.size(),
                     l.substr(l.size() > 6000 ? l.size() - 6000 : 0).c_str());
      }
    } else {
      fs::remove_all(dir_);
    }
  }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }

  void start() {
    std::string v = slurp(kSrc + "/config/hdtorqued-demo-vdrive.yaml");
    replace_all(v, "iface: vcan0", "iface: " + kIface);
    ASSERT_TRUE(write_file(path("vdrive.yaml"), v));
    drive_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", path("vdrive.yaml"), "--scenario",
                                 kSrc + "/config/scenarios/exchange_exact.yaml", "--control-socket",
                                 path("vdrive.sock")},
        path("vdrive.log"));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    std::string d = slurp(kSrc + "/config/hdtorqued-demo.yaml");
    replace_all(d, "interface: vcan0", "interface: " + kIface);
    replace_all(d, "/tmp/hdtorqued-demo.sock", sock_);
    d = apply_edits(d,
                    {{"\nbus:\n", "\ninstance: " + instance_ + "\nbus:\n"},
                     {"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
                      "      type: external\n      hold_cycles: 30\n      fallback_cycles: 100\n      resume_cycles: 5\n"
                      "      ramp_ms: 50\n      safe: zero\n      lease_ms: 300\n"}},
                    "config/hdtorqued-demo.yaml");
    ASSERT_TRUE(write_file(path("hdtorqued.yaml"), d));
    daemon_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--config", path("hdtorqued.yaml"), "--telemetry",
                                 path("telemetry.csv")},
        path("hdtorqued.log"));
    ASSERT_TRUE(wait_for([&] { return read_telemetry_csv(path("telemetry.csv")).controlling_rows(0) > 100; }, 300))
        << "the axis never came under control";
  }
  ChildProcess& client(const std::string& name, const std::vector<std::string>& args) {
    std::vector<std::string> argv{kBin + "/hdtorque-exchange-test-client", "--axis", "joint1", "--instance",
                                  instance_, "--log", path(name + ".csv")};
    argv.insert(argv.end(), args.begin(), args.end());
    clients_.push_back(std::make_unique<ChildProcess>(argv, path(name + ".log")));
    return *clients_.back();
  }
  std::string status() {
    run_to_exit({kBin + "/hdtorquectl", "--socket", sock_, "--timeout", "20000", "status"}, path("status.txt"), 60);
    return slurp(path("status.txt"));
  }

  fs::path dir_;
  std::string sock_, instance_;
  std::unique_ptr<ChildProcess> drive_, daemon_;
  std::vector<std::unique_ptr<ChildProcess>> clients_;
};

}  // namespace

TEST_F(ExternalBus, client_feedforward_is_in_the_rpdo_one_cycle_after_the_state_it_answers) {
  start();
  BusCapture cap(kIface);
  ASSERT_TRUE(cap.ok()) << cap.error();
  ChildProcess& c = client("client1", {"--cycles", "3000", "--amplitude", "5", "--f0", "2", "--f1", "60",
                                       "--chirp-s", "20"});
  const auto rc = c.wait(600);
  ASSERT_TRUE(rc.has_value()) << "the client did not finish its 3000 cycles";
  ASSERT_EQ(*rc, 0);
  const std::vector<ClientLine> log = read_client_log(path("client1.csv"));
  ASSERT_GE(log.size(), 3000u);
  std::map<long, double> ff;  // by the cycle number the client answered
  for (const auto& l : log) ff[l.k] = l.ff;

  // RPDO torque per SYNC, with the SYNC's counter; the counter of cycle k is ((k − 1) mod 240) + 1.
  const auto frames = cap.frames();
  struct Win {
    int counter;
    double u;
  };
  std::vector<Win> wins;
  for (const SyncWindow& w : sync_windows(frames)) {
    if (!w.complete || frames[w.sync].len < 1) continue;
    for (std::size_t i = w.sync + 1; i < w.end; ++i)
      if (frames[i].id == 0x201 && frames[i].len >= 4) {
        wins.push_back({frames[w.sync].data[0], static_cast<std::int16_t>(frames[i].u16(2)) * kRatedNm / 1000.0});
        break;
      }
  }
  ASSERT_GT(wins.size(), 2000u);
  // Cycle number of each window: unwrap the counter; the base is fixed modulo 240 by the first one.
  std::vector<long> rel{0};
  for (std::size_t i = 1; i < wins.size(); ++i)
    rel.push_back(rel.back() + ((wins[i].counter - wins[i - 1].counter + 240) % 240));
  const long k_first = log.front().k, k_last = log.back().k;
  // The base (cycle number of window 0) is fixed modulo 240 by its counter; the one that makes the
  // most RPDOs equal one of the client's values is the alignment.
  constexpr double kTol = 0.06;  // RPDO resolution 0.035 Nm, plus the IMC's residual
  auto matches = [&](long base, long lag, std::size_t i) {
    const auto it = ff.find(base + rel[i] - lag);
    return it != ff.end() && std::fabs(wins[i].u - it->second) < kTol;
  };
  long best_base = -1;
  std::size_t best_n = 0;
  for (long base = (wins[0].counter - 1) % 240 + 1; base <= k_last + 240; base += 240) {
    std::size_t n = 0;
    for (std::size_t i = 0; i < wins.size(); ++i)
      for (long lag = 1; lag <= 4; ++lag) n += matches(base, lag, i);
    if (n > best_n) {
      best_n = n;
      best_base = base;
    }
  }
  ASSERT_GE(best_base, 0);
  // Per RPDO of a cycle k for which the client answered each of the four states before (it was on
  // time there, so the command in RPDO k is one of those or the one answering state k itself) and
  // whose five candidate values are further apart than the tolerance: the one lag it matches.
  std::map<long, std::size_t> hist;
  std::size_t ambiguous = 0, none = 0, considered = 0;
  for (std::size_t i = 0; i < wins.size(); ++i) {
    const long k = best_base + rel[i];
    if (k - 5 < k_first + 20 || k > k_last) continue;
    double v[5];
    bool all = true;
    for (long lag = 0; lag <= 4 && all; ++lag) {
      const auto it = ff.find(k - lag);
      all = it != ff.end();
      if (all) v[lag] = it->second;
    }
    if (!all) continue;
    bool apart = true;
    for (int a = 0; a < 5; ++a)
      for (int b = a + 1; b < 5; ++b) apart = apart && std::fabs(v[a] - v[b]) > 2 * kTol;
    if (!apart) continue;
    ++considered;
    long which = -1;
    int n = 0;
    for (long lag = 0; lag <= 4; ++lag)
      if (std::fabs(wins[i].u - v[lag]) < kTol) {
        which = lag;
        ++n;
      }
    if (n == 1) ++hist[which];
    else if (n == 0) ++none;
    else ++ambiguous;
  }
  std::printf("RPDOs after an on-time client stretch: %zu; command taken (cycles after the state it answered):",
              considered);
  for (const auto& [lag, n] : hist) std::printf(" %ld: %zu", lag, n);
  std::printf("; ambiguous %zu, none %zu\n", ambiguous, none);
  ASSERT_GT(considered, 100u) << "too few on-time stretches to measure";
  // A command cannot be in the RPDO of the cycle whose state it answers: a lag-0 match is an RPDO
  // value (a held or ramped command) that falls within the tolerance of that candidate by chance.
  // Under UndefinedBehaviorSanitizer the client falls behind often (held <-> external stretches) and
  // 1-2 such matches in about 1000 RPDOs were seen; an ordering bug would put most matches at lag 0.
  EXPECT_LE(hist[0], considered / 200) << "a command cannot be in the RPDO of the cycle whose state it answers";
  EXPECT_GT(hist[1], considered / 2) << "the documented latency: the RPDO of the next cycle when the client is on time";
  for (const auto& [lag, n] : hist)
    if (lag != 1) {
      EXPECT_LT(n, hist[1]) << "lag " << lag;
    }
}

TEST_F(ExternalBus, hostile_and_killed_clients_leave_the_service_running_and_the_axis_on_its_safe_reference) {
  start();
  BusCapture cap(kIface);
  ASSERT_TRUE(cap.ok()) << cap.error();
  ChildProcess& c1 = client("client1", {"--constant", "5", "--attack-own-after", "20"});
  ASSERT_TRUE(wait_for([&] { return status().find("source external, client pid " + std::to_string(c1.pid())) !=
                                    std::string::npos; }, 120))
      << status();
  // A second client while c1 holds the claim: every attempt on the exchange fails, its claim is refused.
  ChildProcess& bad = client("attacker", {"--attack", "1"});
  const auto bad_rc = bad.wait(120);
  ASSERT_TRUE(bad_rc.has_value());
  EXPECT_EQ(*bad_rc, 0) << slurp(path("attacker.log"));
  const std::string attack_log = slurp(path("attacker.log"));
  EXPECT_NE(attack_log.find("attack: second claim: ERR state axis joint1 is claimed by pid " + std::to_string(c1.pid())),
            std::string::npos) << attack_log;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_TRUE(daemon_->alive()) << "hdtorqued died under the attack";
  // c1 keeps its claim. On a starved guest (every cycle an overrun) its commands can go stale for a
  // moment and the axis holds; it is external again as soon as they are fresh.
  EXPECT_TRUE(wait_for([&] { return status().find("source external, client pid " + std::to_string(c1.pid())) !=
                                    std::string::npos; }, 30))
      << status();
  EXPECT_TRUE(wait_for([&] { return slurp(path("client1.log")).find("attack-own: madvise(command file, MADV_REMOVE): "
                                                                    "Operation not permitted") != std::string::npos; }, 60))
      << slurp(path("client1.log"));
  c1.kill_and_reap();
  ASSERT_TRUE(wait_for([&] { return status().find("source fallback") != std::string::npos; }, 120)) << status();
  const std::string s1 = status();
  EXPECT_EQ(s1.find("to_safe 0,"), std::string::npos) << s1;
  const std::string log1 = slurp(path("hdtorqued.log"));
  EXPECT_NE(log1.find("axis joint1: torque exchange source external -> held after 30 stale cycle(s)"), std::string::npos);
  EXPECT_NE(log1.find("axis joint1: torque exchange source held -> fallback after 100 stale cycle(s)"), std::string::npos);

  ChildProcess& c2 = client("client2", {"--constant", "5"});
  ASSERT_TRUE(wait_for([&] { return status().find("source external, client pid " + std::to_string(c2.pid())) !=
                                    std::string::npos; }, 120))
      << status();
  const std::string s2 = status();
  EXPECT_NE(s2.find("client pid " + std::to_string(c2.pid())), std::string::npos) << s2;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  c2.stop(SIGTERM, 30);

  // The reference the loop used (telemetry r): 5 Nm, down to 0 through the ramp, back up through it.
  const TelemetryCsv t = read_telemetry_csv(path("telemetry.csv"));
  double max_step = 0.0, max_r = 0.0, prev = std::nan("");
  bool seen_five = false, back_to_zero_after_five = false, five_again = false;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    if (t.at(i, "axis") != 0 || t.at(i, "controlling") == 0) continue;
    const double r = t.at(i, "r_nm");
    if (std::isfinite(prev)) max_step = std::max(max_step, std::fabs(r - prev));
    prev = r;
    max_r = std::max(max_r, std::fabs(r));
    if (r == 5.0) {
      if (back_to_zero_after_five) five_again = true;
      seen_five = true;
    }
    if (seen_five && r == 0.0) back_to_zero_after_five = true;
  }
  std::printf("safe ramp over the bus: max reference step %.4f Nm/cycle (5 Nm / %d cycles = %.4f)\n", max_step,
              kRampCycles, 5.0 / kRampCycles);
  EXPECT_TRUE(seen_five && back_to_zero_after_five && five_again);
  EXPECT_LE(max_step, 5.0 / kRampCycles + 1e-4);  // telemetry prints 5 decimals
  EXPECT_LE(max_r, 5.0 + 1e-9);
  // |u| on the bus never above the limit.
  double max_u = 0.0;
  for (const auto& f : cap.frames())
    if (f.id == 0x201 && f.len >= 4) max_u = std::max(max_u, std::fabs(static_cast<std::int16_t>(f.u16(2)) * kRatedNm / 1000.0));
  EXPECT_LE(max_u, kLimitNm);
  EXPECT_GT(max_u, 4.0) << "the client's reference reached the drive";
}
