// Two hdtorqued instances, one per bus, as hdtorqued@vcan2 and hdtorqued@vcan3 run them: hd-vdrive
// (lockstep, node 1) on vcan2 and on vcan3, and `hdtorqued --instance NAME` on each with the demo
// configuration without a control_socket.path, so each instance takes its default socket
// /run/hdtorque/NAME.sock (or the per-user fallback; daemon/ctl/runtime_dir.h). Checks that
// `hdtorquectl --instance NAME status` reaches that instance and no other, that a second daemon of a
// running instance is refused, and that stopping one instance does not disturb the other (its
// socket stays, its cycle goes on without missed TPDOs). Real processes (tests/support).
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "daemon/ctl/runtime_dir.h"
#include "tests/support/child_process.h"
#include "tests/support/text_util.h"

namespace fs = std::filesystem;
using namespace hdtorque::test;

namespace {

const std::string kBin = HDT_BIN_DIR;
const std::string kSrc = HDT_SOURCE_DIR;

struct Bus {
  std::string iface, instance;
  std::unique_ptr<ChildProcess> drive, daemon;
};

class Instances : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* i : {"vcan2", "vcan3"})
      if (!fs::exists(std::string("/sys/class/net/") + i)) GTEST_SKIP() << i << " does not exist (run through tools/vcan-run.sh)";
    dir_ = fs::temp_directory_path() / ("hdinst-" + std::to_string(getpid()));
    fs::create_directories(dir_);
    const std::string tag = std::to_string(getpid());
    bus_[0] = {"vcan2", "a" + tag, nullptr, nullptr};
    bus_[1] = {"vcan3", "b" + tag, nullptr, nullptr};
    // The demo configuration without control_socket.path (the instance's default) and telemetry;
    // a request may take long to arrive on a loaded machine under user-mode Linux.
    const std::string cfg = apply_edits(slurp(kSrc + "/config/hdtorqued-demo.yaml"),
                                        {{"  path: /tmp/hdtorqued-demo.sock\n", "  timeout_ms: 10000\n"},
                                         {"file: out/demo/telemetry.csv", "file: \"\""}},
                                        "the demo config");
    ASSERT_FALSE(HasFailure()) << "test bug: the demo config changed";
    ASSERT_TRUE(write_file(at("hdtorqued.yaml"), cfg));
  }
  void TearDown() override {
    for (auto& b : bus_) {
      b.daemon.reset();
      b.drive.reset();
    }
    if (HasFailure()) {
      for (const auto& b : bus_)
        for (const std::string& l : std::vector<std::string>{"hdtorqued-" + b.instance + ".log", "vdrive-" + b.iface + ".log"})
          std::fprintf(stderr, "---- %s ----\n%s\n", l.c_str(), slurp(at(l)).substr(0, 4000).c_str());
    }
    std::error_code ec;
    if (!HasFailure()) fs::remove_all(dir_, ec);
  }
  std::string at(const std::string& f) const { return (dir_ / f).string(); }

  void start(Bus& b) {
    b.drive = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hd-vdrive", "--config", kSrc + "/config/hdtorqued-demo-vdrive.yaml",
                                 "--iface", b.iface, "--scenario", kSrc + "/config/scenarios/quasi_constant.yaml",
                                 "--time-mode", "lockstep", "--control-socket", at("vdrive-" + b.iface + ".sock")},
        at("vdrive-" + b.iface + ".log"));
    ASSERT_TRUE(wait_for([&] { return fs::exists(at("vdrive-" + b.iface + ".sock")) || !b.drive->alive(); }, 30));
    ASSERT_TRUE(b.drive->alive()) << slurp(at("vdrive-" + b.iface + ".log"));
    b.daemon = std::make_unique<ChildProcess>(
        std::vector<std::string>{kBin + "/hdtorqued", "--instance", b.instance, "--config", at("hdtorqued.yaml"),
                                 "--iface", b.iface},
        at("hdtorqued-" + b.instance + ".log"));
    ASSERT_TRUE(b.daemon->started());
  }
  // `hdtorquectl --instance NAME status --json`: the exit code, the answer in `json`.
  int status(const std::string& instance, std::string& json) {
    const std::string out = at("status-" + instance + ".json");
    const int rc = run_to_exit({kBin + "/hdtorquectl", "--instance", instance, "--timeout", "10000", "status", "--json"},
                               out, 30);
    json = slurp(out);
    return rc;
  }
  bool running(const Bus& b) {
    std::string j;
    return status(b.instance, j) == 0 && j.find("\"daemon_state\":\"running\"") != std::string::npos;
  }

  fs::path dir_;
  Bus bus_[2];
};

}  // namespace

TEST_F(Instances, hdtorquectl_instance_reaches_each_bus_and_one_stopping_does_not_disturb_the_other) {
  for (auto& b : bus_) {
    start(b);
    ASSERT_FALSE(HasFailure());
  }
  for (auto& b : bus_) {
    ASSERT_TRUE(wait_for([&] { return running(b) || !b.daemon->alive(); }, 240))
        << b.instance << " did not reach running";
    ASSERT_TRUE(b.daemon->alive());
  }
  // Each instance answers on its own socket with its own bus.
  for (const auto& b : bus_) {
    std::string j;
    ASSERT_EQ(status(b.instance, j), 0) << j;
    EXPECT_NE(j.find("\"interface\":\"" + b.iface + "\""), std::string::npos) << b.instance << ": " << j;
    const std::string log = slurp(at("hdtorqued-" + b.instance + ".log"));
    EXPECT_NE(log.find("control socket "), std::string::npos) << log;
    EXPECT_NE(log.find(b.instance + ".sock"), std::string::npos) << "socket not named after the instance: " << log;
    EXPECT_NE(log.find("instance '" + b.instance + "'"), std::string::npos) << log;
  }
  // An instance that is not running is reported as such, naming it.
  std::string j;
  EXPECT_EQ(status("c" + std::to_string(getpid()), j), 3) << j;
  EXPECT_NE(j.find("instance 'c" + std::to_string(getpid()) + "'"), std::string::npos) << j;

  // A second daemon of a running instance (even on another bus) is refused before it touches a bus.
  const int second = run_to_exit({kBin + "/hdtorqued", "--instance", bus_[0].instance, "--config", at("hdtorqued.yaml"),
                                  "--iface", "vcan1"},
                                 at("second.log"), 60);
  EXPECT_EQ(second, 1) << slurp(at("second.log"));
  EXPECT_NE(slurp(at("second.log")).find("another hdtorqued is running"), std::string::npos) << slurp(at("second.log"));

  // Stop instance b; a goes on: same socket, more cycles, no missed TPDOs.
  ASSERT_EQ(status(bus_[0].instance, j), 0);
  const long cycles0 = json_int(j, "cycles"), missed0 = json_int(j, "missed_tpdos");
  EXPECT_EQ(bus_[1].daemon->stop(SIGTERM, 60), 0) << "instance b did not stop cleanly";
  const hdtorque::ctl::SocketPlace a_sock = hdtorque::ctl::find_socket_non_rt(
      hdtorque::ctl::default_socket_path(bus_[0].instance), hdtorque::ctl::RuntimeEnv::current());
  EXPECT_TRUE(a_sock.ok) << a_sock.message;
  EXPECT_TRUE(fs::exists(a_sock.path)) << "stopping b removed a's socket " << a_sock.path;
  EXPECT_NE(status(bus_[1].instance, j), 0) << "b still answers after its stop: " << j;
  ASSERT_TRUE(wait_for([&] {
    std::string k;
    return status(bus_[0].instance, k) == 0 && json_int(k, "cycles") > cycles0 + 500;
  }, 120)) << "instance a stopped cycling after b stopped";
  ASSERT_EQ(status(bus_[0].instance, j), 0) << j;
  EXPECT_NE(j.find("\"daemon_state\":\"running\""), std::string::npos) << j;
  EXPECT_EQ(json_int(j, "missed_tpdos"), missed0) << "a missed TPDOs while b stopped";
  std::printf("[measured] instance a: %ld cycles, %ld missed TPDOs at the end\n", json_int(j, "cycles"),
              json_int(j, "missed_tpdos"));
}
