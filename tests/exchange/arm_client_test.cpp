// hdtorque-arm-client (clients/cpp/examples/arm_client.cpp) against the exchanges of two instances,
// each behind its own control socket (tests/support/exchange_test_service.h, found by the client in
// $XDG_RUNTIME_DIR/hdtorque/<instance>.sock), served by a stand-in for the daemon's RT side: a
// thread that publishes one state block
// per millisecond per axis and reports a command as taken in (client_seq_seen, reference in use) a
// fixed number of cycles after it first read it. The client's CSVs must show that delay as the
// client-to-drive latency, the reference in use must be the one written that many cycles before,
// and one row per cycle commanded.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "hdtorque/exchange.h"
#include "daemon/exchange/exchange_segment.h"
#include "tests/support/exchange_test_service.h"

namespace ex = hdtorque::exchange;
namespace fs = std::filesystem;

namespace {

constexpr int kTakeInDelay = 2;  // cycles from reading a command to reporting it taken in

struct FakeAxis {
  std::unique_ptr<hdtorque::test::ExchangeService> svc;
  std::deque<ex::Command> seen;  // the newest command read in each of the last cycles
  std::uint64_t cycle = 0;
  void step() {
    ++cycle;
    ex::Command newest = seen.empty() ? ex::Command{} : seen.back();
    svc->x->read_from_rt();
    if (svc->x->last_read().status == ex::ReadStatus::accepted) newest = svc->x->last_read().command;
    (void)svc->x->step_from_rt(0.0);
    seen.push_back(newest);
    if (seen.size() > kTakeInDelay + 1) seen.pop_front();
    ex::State s{};
    s.cycle = cycle;
    s.sensor_torque_nm = 0.5 * seen.front().reference_nm;
    s.reference_nm = seen.front().reference_nm;
    s.client_seq_seen = seen.size() == kTakeInDelay + 1 ? seen.front().client_seq : 0;
    ex::write_state(svc->seg.segment.get()->state, s);
  }
};

std::vector<std::map<std::string, double>> read_csv(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  std::vector<std::string> cols;
  std::vector<std::map<std::string, double>> rows;
  if (!std::getline(f, line)) return rows;
  std::stringstream h(line);
  for (std::string c; std::getline(h, c, ',');) cols.push_back(c);
  while (std::getline(f, line)) {
    std::stringstream l(line);
    std::map<std::string, double> r;
    std::size_t i = 0;
    for (std::string v; std::getline(l, v, ',') && i < cols.size(); ++i) r[cols[i]] = std::atof(v.c_str());
    rows.push_back(r);
  }
  return rows;
}

}  // namespace

TEST(ArmClient, records_the_take_in_delay_as_latency_on_every_joint_of_two_instances) {
  const std::string tag = std::to_string(getpid());
  const std::vector<std::pair<std::string, std::string>> joints = {{"ta" + tag, "j1"}, {"tb" + tag, "j2"}};
  const std::string run = fs::temp_directory_path() / ("hdarm-run-" + tag);
  fs::create_directories(run + "/hdtorque");
  ::setenv("XDG_RUNTIME_DIR", run.c_str(), 1);
  ::unsetenv("HDTORQUE_SOCKET");
  std::vector<std::unique_ptr<FakeAxis>> axes;
  for (const auto& [inst, axis] : joints) {
    axes.push_back(std::make_unique<FakeAxis>());
    axes.back()->svc = std::make_unique<hdtorque::test::ExchangeService>(inst, ex::FreshnessConfig{}, 1000,
                                                                         run + "/hdtorque/" + inst + ".sock", axis);
    ASSERT_TRUE(axes.back()->svc->seg.ok) << axes.back()->svc->seg.message;
  }
  std::atomic<bool> stop{false};
  std::thread rt([&] {
    auto next = std::chrono::steady_clock::now();
    while (!stop.load()) {
      for (auto& a : axes) a->step();
      next += std::chrono::milliseconds(1);
      std::this_thread::sleep_until(next);
    }
  });
  const std::string out = fs::temp_directory_path() / ("hdarm-" + tag);
  fs::create_directories(out);
  const long cycles = 400;
  std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorque-arm-client --out " + out + " --cycles " +
                    std::to_string(cycles) + " --gravity 4 --frequency 5 --limit 10";
  for (const auto& [inst, axis] : joints) cmd += " --joint " + inst + ":" + axis;
  const int rc = std::system((cmd + " > " + out + "/client.log 2>&1").c_str());
  stop = true;
  rt.join();
  ASSERT_EQ(rc, 0) << cmd;

  for (const auto& [inst, axis] : joints) {
    const auto rows = read_csv(out + "/" + inst + "." + axis + ".csv");
    // One row per commanded cycle: a cycle whose state block was in mid-write is skipped (the
    // client's documented behaviour; under a sanitizer on a loaded machine it happens now and then).
    ASSERT_LE(rows.size(), static_cast<std::size_t>(cycles)) << inst << "." << axis;
    ASSERT_GE(rows.size(), static_cast<std::size_t>(cycles * 95 / 100)) << inst << "." << axis;
    std::map<double, double> ref_at_cycle;  // the reference written after reading state `cycle`
    std::vector<double> lat;
    for (const auto& r : rows) {
      EXPECT_LE(std::fabs(r.at("reference_nm")), 10.0 + 1e-9);
      ref_at_cycle[r.at("cycle")] = r.at("reference_nm");
      if (r.at("latency_cycles") >= 0) lat.push_back(r.at("latency_cycles"));
    }
    ASSERT_GT(lat.size(), rows.size() * 9 / 10) << "most commands never reported taken in";
    std::sort(lat.begin(), lat.end());
    // Written after state c, read by the RT side in cycle c + 1, reported kTakeInDelay cycles later.
    EXPECT_EQ(lat[lat.size() / 2], kTakeInDelay + 1) << inst << "." << axis;
    EXPECT_GE(lat.front(), kTakeInDelay + 1);
    // The reference in use at state c is the one written after state c - (delay + 1), where the
    // client saw that state (it may skip a cycle on a loaded machine).
    int matched = 0, checked = 0;
    for (const auto& r : rows) {
      const auto it = ref_at_cycle.find(r.at("cycle") - (kTakeInDelay + 1));
      if (it == ref_at_cycle.end()) continue;
      ++checked;
      matched += std::fabs(r.at("in_use_nm") - it->second) < 1e-6;
    }
    EXPECT_GT(checked, cycles / 2);
    EXPECT_GE(matched, checked * 9 / 10) << inst << "." << axis;
  }
  std::error_code ec;
  fs::remove_all(out, ec);
  axes.clear();
  fs::remove_all(run, ec);
}
