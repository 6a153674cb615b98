// A program under test run as a child process: spawned with posix_spawn (argv[0] is the path, no
// PATH search), standard output and error to one file, standard input from /dev/null. Stopping it
// sends a signal and waits a bounded time, then SIGKILLs; the destructor never leaves a process
// behind. Under user-mode Linux time is not real: timeouts here are generous upper bounds for
// something to happen at all, never measurements.
#pragma once

#include <sys/types.h>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace hdtorque::test {

class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, const std::string& output_path);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // False if posix_spawn failed (bad path, ...).
  bool started() const { return pid_ > 0; }
  // The process id while it may still run (signals, SIGSTOP/SIGCONT); -1 once reaped.
  pid_t pid() const { return pid_; }
  // Running (not yet exited). Reaps it when it has exited, keeping the status.
  bool alive();
  // Sends sig (SIGSTOP, SIGCONT, ...) while it has not been reaped; false otherwise. Use this, not
  // kill(pid(), sig): pid() is -1 once reaped, and kill(-1, sig) signals every process there is.
  bool signal(int sig);
  // SIGCONT (a stopped process could not act on sig), then sig; waits up to timeout_s.
  // Returns the exit code; -1 if it died by a signal or had to be SIGKILLed after the timeout.
  int stop(int sig, int timeout_s);
  // SIGKILL and wait for the end (blocking, no polling delay), as a crash ends a process; the
  // exit code as for stop() (-1: killed). Returns at once if it has already been reaped.
  int kill_and_reap();
  // Waits up to timeout_s for it to exit by itself; the exit code, -1 as for stop(), or
  // std::nullopt if it still runs.
  std::optional<int> wait(int timeout_s);

 private:
  void reaped(int status);
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
};

// Runs a program to its end (at most timeout_s, then SIGKILL); the exit code or -1.
int run_to_exit(const std::vector<std::string>& argv, const std::string& output_path, int timeout_s = 600);

// Polls pred every poll_ms until it holds or timeout_s passed; the last answer.
bool wait_for(const std::function<bool()>& pred, int timeout_s, int poll_ms = 100);

}  // namespace hdtorque::test
