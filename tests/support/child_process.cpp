#include "tests/support/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <thread>

extern char** environ;

namespace hdtorque::test {

ChildProcess::ChildProcess(const std::vector<std::string>& argv, const std::string& output_path) {
  if (argv.empty()) return;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, output_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  std::vector<char*> args;
  args.reserve(argv.size() + 1);
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, args[0], &fa, nullptr, args.data(), environ) == 0) pid_ = pid;
  posix_spawn_file_actions_destroy(&fa);
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) stop(SIGKILL, 5);
}

void ChildProcess::reaped(int status) {
  pid_ = -1;
  exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

bool ChildProcess::alive() {
  if (pid_ <= 0) return false;
  int st = 0;
  const pid_t r = waitpid(pid_, &st, WNOHANG);
  if (r == pid_) {
    reaped(st);
    return false;
  }
  return r == 0;
}

bool ChildProcess::signal(int sig) { return pid_ > 0 && kill(pid_, sig) == 0; }

std::optional<int> ChildProcess::wait(int timeout_s) {
  for (int i = 0; pid_ > 0 && i <= timeout_s * 20; ++i) {
    if (!alive()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (pid_ > 0) return std::nullopt;
  return exit_code_;
}

int ChildProcess::stop(int sig, int timeout_s) {
  if (pid_ <= 0) return exit_code_.value_or(-1);
  kill(pid_, SIGCONT);
  kill(pid_, sig);
  if (const auto code = wait(timeout_s)) return *code;
  kill(pid_, SIGKILL);
  int st = 0;
  waitpid(pid_, &st, 0);
  pid_ = -1;
  exit_code_ = -1;
  return -1;
}

int ChildProcess::kill_and_reap() {
  if (pid_ <= 0) return exit_code_.value_or(-1);
  kill(pid_, SIGKILL);
  int st = 0;
  while (waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
  }
  reaped(st);
  return exit_code_.value_or(-1);
}

int run_to_exit(const std::vector<std::string>& argv, const std::string& output_path, int timeout_s) {
  ChildProcess p(argv, output_path);
  if (!p.started()) return -1;
  if (const auto code = p.wait(timeout_s)) return *code;
  p.stop(SIGKILL, 5);
  return -1;
}

bool wait_for(const std::function<bool()>& pred, int timeout_s, int poll_ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
  }
  return pred();
}

}  // namespace hdtorque::test
