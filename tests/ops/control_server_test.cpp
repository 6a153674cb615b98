// ControlServer and hdtorquectl end to end over a real UNIX socket in a temp dir, with a fake
// handler standing for the daemon (no CAN needed).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <functional>
#include <fstream>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>

#include "common/config_node.h"
#include "daemon/ctl/control_client.h"
#include "daemon/ctl/control_server.h"
#include "ops_test_util.h"

using namespace hdtorque;
using namespace hdtorque::ctl;
using namespace hdtorque::ctl::test;

namespace {

const std::string kCtl = std::string(HDT_BIN_DIR) + "/hdtorquectl";
constexpr uid_t kNobody = 65534;
constexpr gid_t kNogroup = 65534;

class ServerFixture : public ::testing::Test {
 protected:
  void start(ControlServerConfig cfg = {}) {
    cfg.socket_path = sock();
    server_ = std::make_unique<ControlServer>(cfg, handler_);
    ASSERT_EQ(server_->start_non_rt(), "");
  }
  std::string sock() const { return dir_.file("ctl.sock"); }
  ClientResponse ask(const std::string& line) { return send_request(sock(), line, 3000); }
  ProgramResult ctl(std::vector<std::string> args, std::optional<uid_t> uid = std::nullopt,
                    std::optional<gid_t> gid = std::nullopt) {
    std::string prog = kCtl;
    if (uid) {
      // Another user may not be able to reach the build tree (e.g. below /root): run a copy.
      prog = dir_.file("hdtorquectl");
      std::filesystem::copy_file(kCtl, prog, std::filesystem::copy_options::overwrite_existing);
      ::chmod(prog.c_str(), 0755);
    }
    std::vector<std::string> argv = {prog, "--socket", sock()};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_program(argv, uid, gid);
  }

  // The server's thread reads and writes the handler under handler_.m, so the test does too: it
  // takes copies of what was recorded, and sets the next answer, only while holding that lock.
  struct Recorded {
    int status_calls = 0, stats_calls = 0;
    std::optional<AfcCommand> afc;
    std::optional<ReferenceCommand> reference;
    std::optional<GainCommand> gain;
    std::optional<RecordCommand> record;
    std::optional<FaultResetCommand> fault_reset;
  };
  Recorded recorded() {
    std::lock_guard lock(handler_.m);
    return {handler_.status_calls, handler_.stats_calls, handler_.afc,   handler_.reference,
            handler_.gain,         handler_.record,      handler_.fault_reset};
  }
  void set_next_result(CommandResult r) {
    std::lock_guard lock(handler_.m);
    handler_.next_result = std::move(r);
  }

  TempDir dir_;
  FakeHandler handler_;
  std::unique_ptr<ControlServer> server_;
};

}  // namespace

TEST_F(ServerFixture, every_command_reaches_the_handler_over_the_socket) {
  start();
  auto r = ask("ping");
  EXPECT_EQ(r.outcome, ClientOutcome::ok);
  EXPECT_EQ(r.message, "pong");

  r = ask("status");
  ASSERT_EQ(r.outcome, ClientOutcome::ok) << r.message;
  EXPECT_NE(r.payload.find("NMT operational"), std::string::npos) << r.payload;
  r = ask("status json");
  ASSERT_EQ(r.outcome, ClientOutcome::ok);
  EXPECT_EQ(r.payload.front(), '{');
  r = ask("stats");
  ASSERT_EQ(r.outcome, ClientOutcome::ok);
  EXPECT_NE(r.payload.find("histogram wakeup_lateness"), std::string::npos);
  EXPECT_EQ(recorded().status_calls, 2);
  EXPECT_EQ(recorded().stats_calls, 1);

  EXPECT_EQ(ask("afc on kind=dob axis=1").outcome, ClientOutcome::ok);
  ASSERT_TRUE(recorded().afc);
  EXPECT_EQ(recorded().afc->kind, AfcKindRequest::dob);
  EXPECT_EQ(recorded().afc->axis.value_or(-1), 1);
  EXPECT_EQ(ask("reference sine amplitude_nm=1.5 frequency_hz=2").outcome, ClientOutcome::ok);
  ASSERT_TRUE(recorded().reference);
  EXPECT_EQ(recorded().reference->kind, ReferenceKind::sine);
  EXPECT_DOUBLE_EQ(recorded().reference->frequency_hz, 2.0);
  EXPECT_EQ(ask("gain 2 100").outcome, ClientOutcome::ok);
  ASSERT_TRUE(recorded().gain);
  EXPECT_DOUBLE_EQ(recorded().gain->gain, 100.0);
  EXPECT_EQ(ask("record start /tmp/x.csv").outcome, ClientOutcome::ok);
  ASSERT_TRUE(recorded().record);
  EXPECT_EQ(recorded().record->path, "/tmp/x.csv");
  EXPECT_EQ(ask("fault reset").outcome, ClientOutcome::ok);
  ASSERT_TRUE(recorded().fault_reset);
  EXPECT_FALSE(recorded().fault_reset->axis.has_value());

  set_next_result(CommandResult::fail(ErrorKind::state, "drive 1 is not enabled"));
  r = ask("afc on");
  EXPECT_EQ(r.outcome, ClientOutcome::error);
  EXPECT_EQ(r.error, ErrorKind::state);
  EXPECT_EQ(r.message, "drive 1 is not enabled");
  EXPECT_EQ(exit_code_for(r), kExitRefused);
  auto c = server_->counters();
  EXPECT_EQ(c.connections, 10u);
  EXPECT_EQ(c.served, 9u);
  EXPECT_EQ(c.errors, 1u);
}

TEST_F(ServerFixture, socket_file_gets_mode_0660_and_the_configured_group) {
  ControlServerConfig cfg;
  cfg.group = kNogroup;  // any group other than ours shows that chown happened
  if (::geteuid() != 0) cfg.group = ::getegid();
  start(cfg);
  struct stat st {};
  ASSERT_EQ(::lstat(sock().c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u);
  EXPECT_EQ(st.st_gid, *cfg.group);
}

TEST_F(ServerFixture, peer_whose_uid_is_not_allowed_is_denied_and_nothing_changes) {
  ControlServerConfig cfg;
  cfg.allow_own_uid = false;
  cfg.allowed_uids = {::geteuid() + 4242};
  start(cfg);
  auto r = ask("afc on");
  EXPECT_EQ(r.outcome, ClientOutcome::error);
  EXPECT_EQ(r.error, ErrorKind::denied);
  EXPECT_NE(r.message.find("uid " + std::to_string(::geteuid())), std::string::npos) << r.message;
  EXPECT_EQ(exit_code_for(r), kExitPermission);
  EXPECT_EQ(handler_.call_count(), 0);
  EXPECT_EQ(server_->counters().denied, 1u);

  auto p = ctl({"afc", "on"});
  EXPECT_EQ(p.exit_code, kExitPermission) << p.err;
  EXPECT_NE(p.err.find("denied"), std::string::npos) << p.err;
  EXPECT_EQ(handler_.call_count(), 0);
}

TEST_F(ServerFixture, peer_is_allowed_through_its_group) {
  ControlServerConfig cfg;
  cfg.allow_own_uid = false;
  cfg.allowed_uids = {::geteuid() + 4242};
  cfg.allowed_gids = {::getegid()};
  start(cfg);
  EXPECT_EQ(ask("afc off").outcome, ClientOutcome::ok);
  EXPECT_EQ(handler_.call_count(), 1);
}

TEST_F(ServerFixture, another_user_without_socket_permission_gets_a_clear_message) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run the client as another user";
  start();  // 0660 root:root: nobody may not even connect
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0755), 0);
  auto p = ctl({"status"}, kNobody, kNogroup);
  EXPECT_EQ(p.exit_code, kExitPermission) << p.out << p.err;
  EXPECT_NE(p.err.find("permission denied"), std::string::npos) << p.err;
  EXPECT_EQ(handler_.call_count(), 0);
}

TEST_F(ServerFixture, another_user_who_may_connect_is_checked_by_credentials) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run the client as another user";
  ControlServerConfig cfg;
  cfg.mode = 0666;  // the file lets everybody connect; SO_PEERCRED must still refuse
  start(cfg);
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0755), 0);
  auto p = ctl({"afc", "reset"}, kNobody, kNogroup);
  EXPECT_EQ(p.exit_code, kExitPermission) << p.out << p.err;
  EXPECT_NE(p.err.find("uid 65534"), std::string::npos) << p.err;
  EXPECT_EQ(handler_.call_count(), 0);
  server_->stop_non_rt();

  cfg.allowed_gids = {kNogroup};
  start(cfg);
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0755), 0);
  p = ctl({"afc", "reset"}, kNobody, kNogroup);
  EXPECT_EQ(p.exit_code, kExitOk) << p.out << p.err;
  EXPECT_EQ(handler_.call_count(), 1);
}

TEST_F(ServerFixture, oversized_request_gets_toolong_and_changes_nothing) {
  ControlServerConfig cfg;
  cfg.max_request_bytes = 256;
  start(cfg);
  // A valid command padded past the limit, with and without newline; and a huge one.
  std::string resp = raw_exchange(sock(), "afc on" + std::string(300, ' ') + "\n");
  EXPECT_EQ(resp.rfind("ERR toolong ", 0), 0u) << resp;
  resp = raw_exchange(sock(), "reference set 1 axis=0" + std::string(1000, ' '));
  EXPECT_EQ(resp.rfind("ERR toolong ", 0), 0u) << resp;
  resp = raw_exchange(sock(), std::string(1 << 20, 'a'));
  EXPECT_EQ(resp.rfind("ERR toolong ", 0), 0u) << resp.substr(0, 80);
  // Exactly at the limit is fine.
  std::string line = "afc on";
  line += std::string(255 - line.size(), ' ');
  resp = raw_exchange(sock(), line + "\n");
  EXPECT_EQ(resp, "OK\n");
  EXPECT_EQ(handler_.call_count(), 1);
}

TEST_F(ServerFixture, truncated_and_empty_requests_get_malformed_and_change_nothing) {
  start();
  EXPECT_EQ(raw_exchange(sock(), "afc on").rfind("ERR malformed truncated", 0), 0u);  // no newline, then EOF
  EXPECT_EQ(raw_exchange(sock(), "").rfind("ERR malformed empty", 0), 0u);
  EXPECT_EQ(raw_exchange(sock(), "\n").rfind("ERR malformed empty request", 0), 0u);
  EXPECT_EQ(raw_exchange(sock(), "gain 2\n").rfind("ERR malformed ", 0), 0u);
  EXPECT_EQ(raw_exchange(sock(), std::string("reference set 1\0 2\n", 19)).rfind("ERR malformed ", 0), 0u);
  EXPECT_EQ(handler_.call_count(), 0);
}

TEST_F(ServerFixture, silent_client_times_out_and_the_next_client_is_served) {
  ControlServerConfig cfg;
  cfg.io_timeout_ms = 200;
  start(cfg);
  // A client that connects and says nothing (keeps the write side open).
  std::string silent;
  std::thread t([&] { silent = raw_exchange(sock(), "afc o", false, 5000); });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  auto r = send_request(sock(), "ping", 5000);  // queued behind the silent one, then served
  t.join();
  EXPECT_EQ(silent.rfind("ERR timeout ", 0), 0u) << silent;
  EXPECT_EQ(r.outcome, ClientOutcome::ok);
  EXPECT_EQ(server_->counters().timeouts, 1u);
  EXPECT_EQ(handler_.call_count(), 0);
}

TEST_F(ServerFixture, client_reports_timeout_when_the_daemon_does_not_answer) {
  // A listening socket that never accepts: the client must give up on its own.
  int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, sock().c_str(), sock().size());
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(::listen(fd, 4), 0);
  auto p = run_program({kCtl, "--socket", sock(), "--timeout", "150", "status"});
  EXPECT_EQ(p.exit_code, kExitComm) << p.err;
  EXPECT_NE(p.err.find("no response"), std::string::npos) << p.err;
  ::close(fd);
}

TEST_F(ServerFixture, client_times_out_when_the_daemon_backlog_is_full) {
  // listen(fd, 0) and never accept: after the queue fills, connect() would block without the
  // client's non-blocking connect and deadline.
  int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, sock().c_str(), sock().size());
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(::listen(fd, 0), 0);
  std::vector<int> fillers;
  for (int k = 0; k < 4; ++k) {
    int c = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK, 0);
    if (::connect(c, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      ::close(c);
      break;
    }
    fillers.push_back(c);
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto r = send_request(sock(), "ping", 200);
  const auto waited = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(r.outcome, ClientOutcome::timeout) << r.message;
  EXPECT_NE(r.message.find("backlog full"), std::string::npos) << r.message;
  EXPECT_LT(waited, std::chrono::seconds(10));  // it gave up on its own, not when the test ended
  for (int c : fillers) ::close(c);
  ::close(fd);
}

TEST_F(ServerFixture, stale_socket_is_replaced_but_a_live_server_is_not) {
  // Stale: a socket file nobody listens on (a crashed daemon).
  {
    int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, sock().c_str(), sock().size());
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    ::close(fd);
  }
  auto r = ask("ping");
  EXPECT_EQ(r.outcome, ClientOutcome::not_running) << r.message;  // ECONNREFUSED on the stale file
  start();
  EXPECT_EQ(ask("ping").outcome, ClientOutcome::ok);

  FakeHandler other;
  ControlServerConfig cfg;
  cfg.socket_path = sock();
  ControlServer second(cfg, other);
  std::string err = second.start_non_rt();
  EXPECT_NE(err.find("another hdtorqued is already listening"), std::string::npos) << err;
  EXPECT_EQ(ask("ping").outcome, ClientOutcome::ok);  // the first one still serves

  server_->stop_non_rt();
  struct stat st {};
  EXPECT_NE(::lstat(sock().c_str(), &st), 0);  // stop removes the socket
  EXPECT_FALSE(server_->running());
  server_->stop_non_rt();  // idempotent
}

TEST_F(ServerFixture, refuses_to_replace_a_file_that_is_not_a_socket) {
  { std::ofstream(sock()) << "precious"; }
  ControlServerConfig cfg;
  cfg.socket_path = sock();
  ControlServer s(cfg, handler_);
  std::string err = s.start_non_rt();
  EXPECT_NE(err.find("is not a socket"), std::string::npos) << err;
  std::ifstream in(sock());
  std::string content;
  in >> content;
  EXPECT_EQ(content, "precious");
}

TEST_F(ServerFixture, start_failure_names_the_socket_and_the_reason) {
  ControlServerConfig cfg;
  cfg.socket_path = dir_.file("no-such-dir/ctl.sock");
  ControlServer s(cfg, handler_);
  std::string err = s.start_non_rt();
  EXPECT_NE(err.find(cfg.socket_path), std::string::npos) << err;
  EXPECT_NE(err.find("No such file or directory"), std::string::npos) << err;
  EXPECT_FALSE(s.running());
}

// ---- hdtorquectl, the binary ----------------------------------------------------------------------

TEST_F(ServerFixture, hdtorquectl_runs_every_command_and_exits_0) {
  start();
  const std::vector<std::vector<std::string>> cases = {
      {"ping"},
      {"status"},
      {"status", "--json"},
      {"stats"},
      {"stats", "--json"},
      {"afc", "on"},
      {"afc", "on", "--kind", "conventional", "--axis", "0"},
      {"afc", "off", "--axis=1"},
      {"afc", "reset"},
      {"reference", "set", "-3.5"},
      {"reference", "step", "--to", "1.2", "--from", "-1.2", "--at", "0.5"},
      {"reference", "sine", "--amplitude", "2", "--frequency", "1", "--offset", "0.5"},
      {"reference", "gravity", "--amplitude", "35.4", "--ratio", "50"},
      {"reference", "eq14"},
      {"reference", "config"},
      {"gain", "2", "100"},
      {"record", "start", "/tmp/run.csv"},
      {"record", "stop"},
      {"fault", "reset", "--axis", "1"},
  };
  for (const auto& args : cases) {
    auto p = ctl(args);
    std::string joined;
    for (const auto& a : args) joined += a + " ";
    EXPECT_EQ(p.exit_code, 0) << joined << "\n" << p.out << p.err;
  }
  EXPECT_EQ(recorded().status_calls, 2);
  EXPECT_EQ(recorded().stats_calls, 2);
  ASSERT_TRUE(recorded().fault_reset);
  EXPECT_EQ(recorded().fault_reset->axis.value_or(-1), 1);
  ASSERT_TRUE(recorded().reference);
  EXPECT_EQ(recorded().reference->kind, ReferenceKind::configured);
  ASSERT_TRUE(recorded().afc);
  EXPECT_EQ(recorded().afc->action, AfcAction::reset);
  EXPECT_EQ(handler_.call_count(), static_cast<int>(cases.size()) - 1);  // ping does not reach it
}

TEST_F(ServerFixture, hdtorquectl_status_prints_the_report_and_json_for_scripts) {
  start();
  auto p = ctl({"status"});
  EXPECT_EQ(p.exit_code, 0);
  EXPECT_NE(p.out.find("axis 1 (node 6): NMT operational, CiA 402 fault"), std::string::npos) << p.out;
  EXPECT_EQ(p.out.find('|'), std::string::npos) << "protocol prefix leaked into the output";
  p = ctl({"status", "--json"});
  ASSERT_EQ(p.exit_code, 0);
  auto py = run_program({"/usr/bin/python3", "-c",
                         "import json,sys; d=json.load(sys.stdin); print(d['axes'][1]['fault']['code'])"},
                        std::nullopt, std::nullopt, p.out);
  EXPECT_EQ(py.exit_code, 0) << py.err;
  EXPECT_EQ(py.out, "8976\n");  // 0x2310
}

TEST_F(ServerFixture, hdtorquectl_record_start_makes_a_relative_path_absolute) {
  start();
  auto p = run_program({"/bin/sh", "-c", "cd /tmp && exec " + kCtl + " --socket " + sock() + " record start rel.csv"});
  EXPECT_EQ(p.exit_code, 0) << p.err;
  ASSERT_TRUE(recorded().record);
  EXPECT_EQ(recorded().record->path, "/tmp/rel.csv");
}

TEST_F(ServerFixture, hdtorquectl_usage_errors_exit_2_and_send_nothing) {
  start();
  const std::vector<std::vector<std::string>> cases = {
      {},
      {"frobnicate"},
      {"afc"},
      {"afc", "sideways"},
      {"afc", "on", "--kind", "magic"},
      {"afc", "on", "--axis"},
      {"afc", "on", "--wat", "1"},
      {"reference", "set"},
      {"reference", "set", "nan"},
      {"reference", "set", "1e9"},
      {"reference", "sine", "--amplitude", "1"},
      {"gain", "2"},
      {"gain", "0", "10"},
      {"gain", "2", "-5"},
      {"record"},
      {"record", "start"},
      {"fault"},
      {"stats", "--json", "extra"},
      {"afc", "on", "--json"},
      {"--timeout", "0", "ping"},
      {"--bogus", "ping"},
      {"reference", "set", "1 2"},
      {"-x"},
  };
  for (const auto& args : cases) {
    auto p = ctl(args);
    std::string joined;
    for (const auto& a : args) joined += a + " ";
    EXPECT_EQ(p.exit_code, kExitUsage) << joined << "\n" << p.out << p.err;
    EXPECT_FALSE(p.err.empty()) << joined;
  }
  EXPECT_EQ(server_->counters().connections, 0u);
  EXPECT_EQ(handler_.call_count(), 0);
}

TEST_F(ServerFixture, hdtorquectl_exit_codes_for_refused_and_range_errors_from_the_daemon) {
  start();
  set_next_result(CommandResult::fail(ErrorKind::range, "axis 3 does not exist (2 axes)"));
  auto p = ctl({"afc", "on", "--axis", "3"});
  EXPECT_EQ(p.exit_code, kExitUsage);
  EXPECT_NE(p.err.find("axis 3 does not exist"), std::string::npos) << p.err;
  set_next_result(CommandResult::fail(ErrorKind::failed, "cannot open /x.csv: Read-only file system"));
  p = ctl({"record", "start", "/x.csv"});
  EXPECT_EQ(p.exit_code, kExitRefused);
  EXPECT_NE(p.err.find("Read-only file system"), std::string::npos) << p.err;
}

TEST_F(ServerFixture, hdtorquectl_says_the_daemon_is_not_running_and_exits_3) {
  auto p = ctl({"status"});  // no server started: no socket file
  EXPECT_EQ(p.exit_code, kExitNotRunning);
  EXPECT_NE(p.err.find("hdtorqued is not running"), std::string::npos) << p.err;
  EXPECT_NE(p.err.find(sock()), std::string::npos) << p.err;
}

TEST_F(ServerFixture, hdtorquectl_finds_the_socket_from_env_and_from_the_daemon_config) {
  start();
  auto p = run_program({"/usr/bin/env", "HDTORQUE_SOCKET=" + sock(), kCtl, "ping"});
  EXPECT_EQ(p.exit_code, 0) << p.err;
  std::string cfg = dir_.file("hdtorqued.yaml");
  std::ofstream(cfg) << "interface: vcan0\ncontrol_socket:\n  path: " << sock() << "\n  mode: \"0660\"\n";
  p = run_program({"/usr/bin/env", "-u", "HDTORQUE_SOCKET", kCtl, "--config", cfg, "ping"});
  EXPECT_EQ(p.exit_code, 0) << p.err;
  p = run_program({"/usr/bin/env", "-u", "HDTORQUE_SOCKET", kCtl, "--config", dir_.file("missing.yaml"), "ping"});
  EXPECT_EQ(p.exit_code, kExitUsage);
  EXPECT_NE(p.err.find("missing.yaml"), std::string::npos) << p.err;
}

// One parser for --axis: every command takes the configured name or the 0-based number, a name is
// looked up in the daemon's status, and an unknown one is refused before any command is sent.
TEST_F(ServerFixture, hdtorquectl_takes_an_axis_name_or_number_for_every_command) {
  {
    std::lock_guard lock(handler_.m);
    handler_.status.axes[1].name = "joint2";
  }
  start();
  struct Case {
    std::vector<std::string> args;
    std::function<std::optional<int>()> axis;
  };
  const std::vector<Case> cases = {
      {{"afc", "on", "--axis", "joint2"}, [&] { return recorded().afc->axis; }},
      {{"afc", "off", "--axis=joint2"}, [&] { return recorded().afc->axis; }},
      {{"afc", "reset", "--axis", "1"}, [&] { return recorded().afc->axis; }},
      {{"reference", "set", "1.5", "--axis", "joint2"}, [&] { return recorded().reference->axis; }},
      {{"reference", "sine", "--amplitude", "1", "--frequency", "2", "--axis", "joint2"},
       [&] { return recorded().reference->axis; }},
      {{"gain", "2", "50", "--axis", "joint2"}, [&] { return recorded().gain->axis; }},
      {{"fault", "reset", "--axis", "joint2"}, [&] { return recorded().fault_reset->axis; }},
      {{"identify", "abort", "--axis", "joint2"}, [&] {
         std::lock_guard lock(handler_.m);
         return handler_.identify->axis;
       }},
  };
  for (const auto& c : cases) {
    std::string joined;
    for (const auto& a : c.args) joined += a + " ";
    const auto p = ctl(c.args);
    ASSERT_EQ(p.exit_code, 0) << joined << "\n" << p.out << p.err;
    EXPECT_EQ(c.axis().value_or(-1), 1) << joined;
  }
  {
    std::lock_guard lock(handler_.m);
    handler_.afc.reset();
    handler_.fault_reset.reset();
    handler_.identify.reset();
  }
  for (const std::vector<std::string>& args : {std::vector<std::string>{"afc", "on", "--axis", "joint9"},
                                              std::vector<std::string>{"fault", "reset", "--axis", "joint9"},
                                              std::vector<std::string>{"identify", "abort", "--axis", "joint9"}}) {
    const auto p = ctl(args);
    EXPECT_EQ(p.exit_code, kExitUsage) << args[0] << "\n" << p.out << p.err;
    EXPECT_NE(p.err.find("no axis named 'joint9'"), std::string::npos) << p.err;
  }
  std::lock_guard lock(handler_.m);
  EXPECT_FALSE(handler_.afc || handler_.fault_reset || handler_.identify)
      << "a command for an unknown axis reached the daemon";
}

// identify --amplitudes: a list that is not 2..8 distinct positive amplitudes, or given with
// --amplitude, is a usage error that names the value, and no run is started.
TEST_F(ServerFixture, hdtorquectl_identify_refuses_a_bad_amplitude_list_before_any_run) {
  start();
  const std::string out = dir_.file("set.yaml");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"5", "needs 2 to 8 amplitudes, got 1"},
      {"2,x", "'x' is not a positive number"},
      {"2,0", "'0' is not a positive number"},
      {"2,,5", "'' is not a positive number"},
      {"3,3", "3 Nm is given twice"},
      {"1,2,3,4,5,6,7,8,9", "got 9"},
  };
  for (const auto& [list, said] : cases) {
    const auto p = ctl({"identify", "--axis", "0", "--out", out, "--amplitudes", list});
    EXPECT_EQ(p.exit_code, kExitUsage) << list << "\n" << p.out << p.err;
    EXPECT_NE(p.err.find(said), std::string::npos) << list << ": " << p.err;
  }
  const auto both = ctl({"identify", "--axis", "0", "--out", out, "--amplitudes", "2,5", "--amplitude", "3"});
  EXPECT_EQ(both.exit_code, kExitUsage);
  EXPECT_NE(both.err.find("--amplitude and --amplitudes exclude each other"), std::string::npos) << both.err;
  std::lock_guard lock(handler_.m);
  EXPECT_FALSE(handler_.identify) << "a refused identify reached the daemon";
}

// design (offline) takes the same NAME|N: by number and by name it picks the same axis.
TEST(Hdtorquectl, design_takes_an_axis_name_or_number) {
  const std::string cfg = std::string(HDT_SOURCE_DIR) + "/config/hdtorqued-2axes.yaml";
  auto names = ConfigNode::load_file(cfg).child("axes").elements();
  ASSERT_EQ(names.size(), 2u);
  const std::string second = names[1].get<std::string>("name", "");
  ASSERT_FALSE(second.empty());
  const auto by_number = run_program({kCtl, "design", "--check", "--speeds", "3", "--axis", "1", "--config", cfg});
  const auto by_name = run_program({kCtl, "design", "--check", "--speeds", "3", "--axis", second, "--config", cfg});
  EXPECT_NE(by_number.exit_code, kExitUsage) << by_number.err;
  EXPECT_NE(by_number.out.find("of axis " + second + " in"), std::string::npos) << by_number.out << by_number.err;
  EXPECT_EQ(by_number.out, by_name.out);
  const auto bad = run_program({kCtl, "design", "--check", "--axis", "2", "--config", cfg});
  EXPECT_EQ(bad.exit_code, kExitUsage);
  EXPECT_NE(bad.err.find("axis 2 does not exist"), std::string::npos) << bad.err;
}

TEST(Hdtorquectl, help_explains_every_command_and_exit_code) {
  auto p = run_program({kCtl, "--help"});
  EXPECT_EQ(p.exit_code, 0);
  for (const char* word : {"status [--json]", "stats [--json]", "afc on", "afc off", "afc reset", "reference set NM",
                           "reference step", "reference sine", "reference gravity", "reference eq14", "gain HARMONIC",
                           "record start FILE", "record stop", "fault reset", "--socket", "--timeout", "Exit codes",
                           "0  success", "1  the daemon refused", "2  usage error", "3  hdtorqued is not running",
                           "4  permission denied", "5  communication error"}) {
    EXPECT_NE(p.out.find(word), std::string::npos) << word;
  }
}

// ---- config loader --------------------------------------------------------------------------------

TEST(ControlSocketConfig, loads_every_key) {
  auto root = hdtorque::ConfigNode::load_string(
      "control_socket:\n  path: /run/x/ctl.sock\n  mode: \"0600\"\n  group: root\n  allowed_users: [root, 1234]\n"
      "  allowed_groups: [0]\n  max_request_bytes: 512\n  timeout_ms: 250\n",
      "t.yaml");
  auto node = root.child("control_socket");
  auto c = load_control_server_config(node);
  EXPECT_EQ(c.socket_path, "/run/x/ctl.sock");
  EXPECT_EQ(c.mode, 0600u);
  EXPECT_EQ(c.group.value_or(99), 0u);
  EXPECT_EQ(c.allowed_uids, (std::vector<uid_t>{0, 1234}));
  EXPECT_EQ(c.allowed_gids, (std::vector<gid_t>{0}));
  EXPECT_EQ(c.max_request_bytes, 512u);
  EXPECT_EQ(c.io_timeout_ms, 250);
}

TEST(ControlSocketConfig, defaults_allow_root_and_the_daemons_own_group) {
  auto root = hdtorque::ConfigNode::load_string("control_socket: {}\n", "t.yaml");
  auto node = root.child("control_socket");
  auto c = load_control_server_config(node);
  EXPECT_EQ(c.socket_path, "/run/hdtorque/hdtorqued.sock");
  EXPECT_EQ(c.mode, 0660u);
  EXPECT_FALSE(c.group.has_value());
  EXPECT_EQ(c.allowed_uids, (std::vector<uid_t>{0}));
  EXPECT_EQ(c.allowed_gids, (std::vector<gid_t>{::getegid()}));
  EXPECT_TRUE(c.allow_own_uid);
  EXPECT_EQ(c.max_request_bytes, 4096u);
  EXPECT_EQ(c.io_timeout_ms, 1000);
}

TEST(ControlSocketConfig, mistakes_name_file_line_and_key) {
  struct Case {
    const char* yaml;
    const char* expect;
  };
  const Case cases[] = {
      {"control_socket:\n  path: relative.sock\n", "t.yaml:2: control_socket.path: must be an absolute path"},
      {"control_socket:\n  mode: \"0777\"\n", "t.yaml:2: control_socket.mode:"},
      {"control_socket:\n  mode: rw\n", "t.yaml:2: control_socket.mode:"},
      {"control_socket:\n  group: no-such-group-hdt\n", "no such group 'no-such-group-hdt'"},
      {"control_socket:\n  allowed_users: [root, no-such-user-hdt]\n", "no such user 'no-such-user-hdt'"},
      {"control_socket:\n  timeout_ms: 5\n", "t.yaml:2: control_socket.timeout_ms:"},
      {"control_socket:\n  pathh: /run/x.sock\n", "did you mean 'path'"},
      {"control_socket:\n  path: /run/aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa.sock\n",
       "limit of a UNIX socket address"},
  };
  for (const auto& c : cases) {
    try {
      auto root = hdtorque::ConfigNode::load_string(c.yaml, "t.yaml");
      auto node = root.child("control_socket");
      (void)load_control_server_config(node);
      ADD_FAILURE() << "accepted: " << c.yaml;
    } catch (const hdtorque::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(c.expect), std::string::npos) << e.what();
    }
  }
}
