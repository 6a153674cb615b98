// The control socket's place (daemon/ctl/runtime_dir.h): instance names and default paths, the
// runtime directory rule (system directory, $XDG_RUNTIME_DIR/hdtorque, /tmp/hdtorque-UID) with its
// owner and mode checks, the client's look-up, and --instance on both programs' command lines.
// The rule is tested on directories of the test's own (RuntimeEnv::system_dir/tmp_dir); the owner
// checks need root (chown, a child running as another uid) and are skipped otherwise.
#include "daemon/ctl/runtime_dir.h"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/config_node.h"
#include "tests/ops/ops_test_util.h"

namespace fs = std::filesystem;
using namespace hdtorque::ctl;
using hdtorque::ctl::test::FakeHandler;
using hdtorque::ctl::test::run_program;
using hdtorque::ctl::test::TempDir;

namespace {

mode_t mode_of(const std::string& p) {
  struct stat st {};
  EXPECT_EQ(::lstat(p.c_str(), &st), 0) << p;
  return st.st_mode & 07777;
}

// A socket file nobody listens on: what a killed daemon leaves behind.
void stale_socket(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0) << path << ": " << std::strerror(errno);
  ::close(fd);
}

// An environment whose system directory is <tmp>/run/hdtorque and whose /tmp is <tmp>/tmp.
RuntimeEnv env_in(const TempDir& t) {
  fs::create_directories(t.file("run"));
  fs::create_directories(t.file("tmp"));
  RuntimeEnv e;
  e.uid = ::geteuid();
  e.system_dir = t.file("run/hdtorque");
  e.tmp_dir = t.file("tmp");
  return e;
}

// A system directory that cannot be created by anyone (its parent is a regular file).
void make_system_dir_impossible(const TempDir& t, RuntimeEnv& e) {
  std::ofstream(t.file("notadir")) << "x";
  e.system_dir = t.file("notadir/hdtorque");
}

std::string private_tmp(const RuntimeEnv& e) { return e.tmp_dir + "/hdtorque-" + std::to_string(e.uid); }

}  // namespace

TEST(RuntimeDir, default_instance_keeps_the_existing_socket_path_and_named_ones_get_their_own) {
  EXPECT_EQ(default_socket_path("default"), "/run/hdtorque/hdtorqued.sock");
  EXPECT_EQ(default_socket_path("can1"), "/run/hdtorque/can1.sock");
  EXPECT_EQ(control_socket_path(nullptr, "arm0"), "/run/hdtorque/arm0.sock");
  auto with_path = hdtorque::ConfigNode::load_string("path: /tmp/x/ctl.sock\nmode: \"0660\"\n");
  EXPECT_EQ(control_socket_path(&with_path, "arm0"), "/tmp/x/ctl.sock");
  auto without = hdtorque::ConfigNode::load_string("mode: \"0660\"\n");
  EXPECT_EQ(control_socket_path(&without, "arm0"), "/run/hdtorque/arm0.sock");
}

TEST(RuntimeDir, instance_names_follow_the_exchange_segment_rule) {
  for (const char* good : {"default", "can0", "arm_2-b", "A"}) EXPECT_TRUE(valid_instance_name(good)) << good;
  EXPECT_TRUE(valid_instance_name(std::string(31, 'a')));
  EXPECT_FALSE(valid_instance_name(std::string(32, 'a')));
  for (const char* bad : {"", "a/b", "a.b", "a b", "../x", "can0\n"}) EXPECT_FALSE(valid_instance_name(bad)) << bad;
}

TEST(RuntimeDir, system_dir_is_created_0755_when_allowed_and_used_when_writable) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  const std::string path = e.system_dir + "/can1.sock";
  const SocketPlace p = prepare_socket_place_non_rt(path, e);
  ASSERT_TRUE(p.ok) << p.message;
  EXPECT_EQ(p.where, "system");
  EXPECT_EQ(p.path, path);
  EXPECT_NE(p.message.find("created"), std::string::npos) << p.message;
  EXPECT_EQ(mode_of(e.system_dir), 0755u);
  const SocketPlace again = prepare_socket_place_non_rt(path, e);
  ASSERT_TRUE(again.ok) << again.message;
  EXPECT_EQ(again.where, "system");
  EXPECT_TRUE(again.message.empty()) << again.message;
}

TEST(RuntimeDir, fallback_order_is_xdg_runtime_dir_then_private_tmp) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  make_system_dir_impossible(t, e);
  const std::string path = e.system_dir + "/can1.sock";
  fs::create_directory(t.file("xdg"));
  fs::permissions(t.file("xdg"), fs::perms::owner_all);
  e.xdg_runtime_dir = t.file("xdg");
  SocketPlace p = prepare_socket_place_non_rt(path, e);
  ASSERT_TRUE(p.ok) << p.message;
  EXPECT_EQ(p.where, "xdg");
  EXPECT_EQ(p.path, t.file("xdg/hdtorque/can1.sock"));
  EXPECT_EQ(mode_of(t.file("xdg/hdtorque")), 0700u);
  ASSERT_FALSE(p.skipped.empty());
  EXPECT_NE(p.skipped[0].find(e.system_dir), std::string::npos) << p.skipped[0];

  e.xdg_runtime_dir.clear();
  p = prepare_socket_place_non_rt(path, e);
  ASSERT_TRUE(p.ok) << p.message;
  EXPECT_EQ(p.where, "tmp");
  EXPECT_EQ(p.path, private_tmp(e) + "/can1.sock");
  EXPECT_EQ(mode_of(private_tmp(e)), 0700u);

  // XDG_RUNTIME_DIR that is not a directory: passed over, with the reason.
  e.xdg_runtime_dir = t.file("notadir");
  p = prepare_socket_place_non_rt(path, e);
  ASSERT_TRUE(p.ok) << p.message;
  EXPECT_EQ(p.where, "tmp");
  bool named = false;
  for (const auto& s : p.skipped) named = named || s.find("XDG_RUNTIME_DIR=") != std::string::npos;
  EXPECT_TRUE(named);
  // The client's candidates are the same places, in the same order.
  e.xdg_runtime_dir = t.file("xdg");
  const auto c = socket_candidates(path, e);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0], path);
  EXPECT_EQ(c[1], t.file("xdg/hdtorque/can1.sock"));
  EXPECT_EQ(c[2], private_tmp(e) + "/can1.sock");
}

TEST(RuntimeDir, private_dir_with_group_or_other_access_is_refused_not_used) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  make_system_dir_impossible(t, e);
  fs::create_directory(private_tmp(e));
  ::chmod(private_tmp(e).c_str(), 0755);
  const SocketPlace p = prepare_socket_place_non_rt(e.system_dir + "/x.sock", e);
  EXPECT_FALSE(p.ok) << p.path;
  EXPECT_NE(p.message.find(private_tmp(e)), std::string::npos) << p.message;
  EXPECT_NE(p.message.find("mode 0755"), std::string::npos) << p.message;
  EXPECT_NE(p.message.find("chmod 0700"), std::string::npos) << p.message;
  EXPECT_EQ(mode_of(private_tmp(e)), 0755u) << "the directory was changed";
  // The client refuses it too.
  const SocketPlace f = find_socket_non_rt(e.system_dir + "/x.sock", e);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.message.find("mode 0755"), std::string::npos) << f.message;
}

TEST(RuntimeDir, private_dir_that_is_a_symlink_is_refused) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  make_system_dir_impossible(t, e);
  fs::create_directory(t.file("elsewhere"));
  ::chmod(t.file("elsewhere").c_str(), 0700);
  fs::create_directory_symlink(t.file("elsewhere"), private_tmp(e));
  const SocketPlace p = prepare_socket_place_non_rt(e.system_dir + "/x.sock", e);
  EXPECT_FALSE(p.ok);
  EXPECT_NE(p.message.find("symbolic link"), std::string::npos) << p.message;
}

TEST(RuntimeDir, private_dir_owned_by_someone_else_is_refused) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root (chown to another uid)";
  TempDir t;
  RuntimeEnv e = env_in(t);
  make_system_dir_impossible(t, e);
  fs::create_directory(private_tmp(e));
  ::chmod(private_tmp(e).c_str(), 0700);
  ASSERT_EQ(::chown(private_tmp(e).c_str(), 65534, 65534), 0);
  const SocketPlace p = prepare_socket_place_non_rt(e.system_dir + "/x.sock", e);
  EXPECT_FALSE(p.ok);
  EXPECT_NE(p.message.find("owned by uid 65534"), std::string::npos) << p.message;
  // An XDG_RUNTIME_DIR of someone else is passed over (to the tmp directory, refused here as well).
  fs::create_directory(t.file("xdg"));
  ASSERT_EQ(::chown(t.file("xdg").c_str(), 65534, 65534), 0);
  e.xdg_runtime_dir = t.file("xdg");
  const SocketPlace q = prepare_socket_place_non_rt(e.system_dir + "/x.sock", e);
  EXPECT_FALSE(q.ok);
  EXPECT_FALSE(fs::exists(t.file("xdg/hdtorque"))) << "created inside someone else's XDG_RUNTIME_DIR";
}

TEST(RuntimeDir, unprivileged_user_falls_back_when_the_system_dir_is_not_writable) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root (a child process as uid 65534)";
  TempDir t;
  RuntimeEnv e = env_in(t);
  fs::create_directory(e.system_dir);
  ::chmod(e.system_dir.c_str(), 0755);  // root's, as systemd's RuntimeDirectory for another User=
  ::chmod(t.path().c_str(), 0755);
  ::chmod(e.tmp_dir.c_str(), 01777);
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(10);
    RuntimeEnv u = e;
    u.uid = 65534;
    const SocketPlace p = prepare_socket_place_non_rt(u.system_dir + "/can1.sock", u);
    const bool good = p.ok && p.where == "tmp" && p.path == private_tmp(u) + "/can1.sock" &&
                      !p.skipped.empty() && p.skipped[0].find("not writable by uid 65534") != std::string::npos;
    ::_exit(good ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: could not drop privileges; 1: wrong place";
  struct stat st {};
  ASSERT_EQ(::lstat((e.tmp_dir + "/hdtorque-65534").c_str(), &st), 0);
  EXPECT_EQ(st.st_uid, 65534u);
  EXPECT_EQ(st.st_mode & 07777, 0700u);
}

TEST(RuntimeDir, world_writable_system_dir_is_refused) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  fs::create_directory(e.system_dir);
  ::chmod(e.system_dir.c_str(), 0777);
  const SocketPlace p = prepare_socket_place_non_rt(e.system_dir + "/x.sock", e);
  EXPECT_FALSE(p.ok);
  EXPECT_NE(p.message.find("writable by anyone"), std::string::npos) << p.message;
}

TEST(RuntimeDir, configured_path_outside_the_system_dir_is_used_as_it_is) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  const std::string path = t.file("mine/ctl.sock");
  const SocketPlace p = prepare_socket_place_non_rt(path, e);
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(p.where, "configured");
  EXPECT_EQ(p.path, path);
  EXPECT_FALSE(fs::exists(e.system_dir)) << "created a directory for a path that is not in it";
  EXPECT_EQ(socket_candidates(path, e).size(), 1u);
  EXPECT_EQ(find_socket_non_rt(path, e).path, path);
}

TEST(RuntimeDir, client_prefers_a_listening_socket_then_an_existing_file_and_lists_what_it_tried) {
  TempDir t;
  RuntimeEnv e = env_in(t);
  fs::create_directory(t.file("xdg"));
  ::chmod(t.file("xdg").c_str(), 0700);
  e.xdg_runtime_dir = t.file("xdg");
  const std::string path = e.system_dir + "/can1.sock";

  SocketPlace f = find_socket_non_rt(path, e);
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.path, path);
  for (const auto& c : socket_candidates(path, e)) EXPECT_NE(f.message.find(c), std::string::npos) << f.message;

  // A stale file in the system directory, a live daemon in the per-user one: the live one.
  fs::create_directory(e.system_dir);
  stale_socket(path);
  fs::create_directory(t.file("xdg/hdtorque"));
  ::chmod(t.file("xdg/hdtorque").c_str(), 0700);
  FakeHandler h;
  ControlServerConfig sc;
  sc.socket_path = t.file("xdg/hdtorque/can1.sock");
  {
    ControlServer srv(sc, h);
    ASSERT_EQ(srv.start_non_rt(), "");
    f = find_socket_non_rt(path, e);
    ASSERT_TRUE(f.ok) << f.message;
    EXPECT_EQ(f.where, "xdg");
    EXPECT_EQ(f.path, sc.socket_path);
  }
  // Nobody listens anywhere: the first socket file found.
  f = find_socket_non_rt(path, e);
  ASSERT_TRUE(f.ok) << f.message;
  EXPECT_EQ(f.where, "system");
  EXPECT_EQ(f.path, path);
}

// ---- the command lines ---------------------------------------------------------------------------

TEST(InstanceOption, hdtorqued_refuses_bad_instance_names_with_exit_2) {
  const std::string bin = std::string(HDT_BIN_DIR) + "/hdtorqued";
  const std::string cfg = std::string(HDT_SOURCE_DIR) + "/config/hdtorqued.yaml";
  for (const std::string& bad : std::vector<std::string>{"a/b", "a.b", std::string(32, 'x'), std::string()}) {
    const auto r = run_program({bin, "--instance", bad, "--config", cfg});
    EXPECT_EQ(r.exit_code, 2) << "'" << bad << "': " << r.err;
    EXPECT_NE(r.err.find("'" + bad + "'"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("instance name"), std::string::npos) << r.err;
  }
  const auto missing = run_program({bin, "--config", cfg, "--instance"});
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("--instance needs a value"), std::string::npos) << missing.err;
}

TEST(InstanceOption, hdtorquectl_refuses_bad_instance_names_with_exit_2) {
  const std::string bin = std::string(HDT_BIN_DIR) + "/hdtorquectl";
  auto r = run_program({bin, "--instance", "a b", "ping"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("instance 'a b'"), std::string::npos) << r.err;
  r = run_program({bin, "--instance"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  ::setenv("HDTORQUE_INSTANCE", "x.y", 1);
  r = run_program({bin, "ping"});
  ::unsetenv("HDTORQUE_INSTANCE");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("HDTORQUE_INSTANCE"), std::string::npos) << r.err;
}

TEST(InstanceOption, hdtorquectl_instance_and_env_select_the_socket_and_socket_wins) {
  const std::string bin = std::string(HDT_BIN_DIR) + "/hdtorquectl";
  // A name no real daemon uses; its socket where a daemon started by hand puts it ($XDG_RUNTIME_DIR).
  const std::string inst = "t" + std::to_string(::getpid());
  TempDir t;
  ::chmod(t.path().c_str(), 0700);
  fs::create_directory(t.file("hdtorque"));
  ::chmod(t.file("hdtorque").c_str(), 0700);
  FakeHandler h;
  ControlServerConfig sc;
  sc.socket_path = t.file("hdtorque/" + inst + ".sock");
  ControlServer srv(sc, h);
  ASSERT_EQ(srv.start_non_rt(), "");
  ::setenv("XDG_RUNTIME_DIR", t.path().c_str(), 1);
  ::unsetenv("HDTORQUE_SOCKET");

  auto r = run_program({bin, "--instance", inst, "status"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(h.status_calls, 1);

  ::setenv("HDTORQUE_INSTANCE", inst.c_str(), 1);
  r = run_program({bin, "ping"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // --socket wins over the instance.
  r = run_program({bin, "--socket", t.file("none.sock"), "ping"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find(t.file("none.sock")), std::string::npos) << r.err;
  ::unsetenv("HDTORQUE_INSTANCE");

  // Another instance is not running: the error names the instance and every place looked in.
  r = run_program({bin, "--instance", inst + "x", "status"});
  ::unsetenv("XDG_RUNTIME_DIR");
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("instance '" + inst + "x'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("/run/hdtorque/" + inst + "x.sock"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(t.file("hdtorque/" + inst + "x.sock")), std::string::npos) << r.err;
  EXPECT_EQ(h.status_calls, 1);
}
