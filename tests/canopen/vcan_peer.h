// vcan test helpers: start an independent python3-can peer (Debian's /usr/bin/python3) as a child
// process and stop it again by its pid.
#pragma once

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <string>
#include <vector>

extern char** environ;

namespace hdtorque::canopen::test {

inline std::string vcan_iface() {
  const char* v = std::getenv("HDT_CANOPEN_VCAN_IFACE");
  return v != nullptr && *v != '\0' ? v : "vcan2";
}

class PeerProcess {
 public:
  // A python3-can peer from tests/peers/.
  PeerProcess(const std::string& script, std::vector<std::string> args)
      : PeerProcess(std::vector<std::string>{"/usr/bin/python3", std::string(HDT_SOURCE_DIR) + "/tests/peers/" + script},
                    std::move(args)) {}
  // Any program: argv0 is an absolute path.
  PeerProcess(std::vector<std::string> argv_s, std::vector<std::string> args) {
    for (auto& a : args) argv_s.push_back(std::move(a));
    std::vector<char*> argv;
    for (auto& s : argv_s) argv.push_back(s.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], nullptr, nullptr, argv.data(), environ) != 0) pid_ = -1;
  }
  ~PeerProcess() { stop(); }
  PeerProcess(const PeerProcess&) = delete;
  PeerProcess& operator=(const PeerProcess&) = delete;

  bool started() const { return pid_ > 0; }
  // Waits for the peer to exit on its own; returns its exit status (-1 on a signal or error).
  int wait() {
    if (pid_ <= 0) return -1;
    int st = 0;
    if (waitpid(pid_, &st, 0) != pid_) return -1;
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }
  void stop() {
    if (pid_ <= 0) return;
    kill(pid_, SIGTERM);
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
};

}  // namespace hdtorque::canopen::test
