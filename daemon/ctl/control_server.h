// ControlServer: the daemon side of the hdtorquectl control socket (non-RT only).
//
// Behaviour: one thread, started by start_non_rt(), listens on a UNIX stream socket (path from
// config, created with mode 0660 and the configured group). For every connection it
//   1. reads the peer's credentials (SO_PEERCRED, supplementary groups via SO_PEERGROUPS) and
//      refuses a peer whose uid is not in allowed_uids and none of whose groups is in allowed_gids
//      ("ERR denied ..."), before reading anything;
//   2. reads ONE request line, at most max_request_bytes including the '\n', within io_timeout_ms
//      (longer: "ERR toolong"; no '\n' before EOF: "ERR malformed"; too slow: "ERR timeout");
//   3. parses and validates it completely (parse_request) — a malformed or out-of-range request
//      gets "ERR malformed|range ..." and the handler is not called, so nothing changes;
//   4. calls the ControlHandler, renders the answer and closes the connection.
// One request per connection, connections served one after another; every socket operation has a
// deadline, so a stuck client delays other clients by at most io_timeout_ms and never the daemon.
// The RT loop is never touched from here: the handler (the daemon) forwards commands to it through
// its lock-free mailbox.
//
// The protocol is control_protocol.h, the handler interface control_handler.h.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "daemon/ctl/control_handler.h"
#include "daemon/ctl/control_server_config.h"

namespace hdtorque::ctl {

// True when a process accepts connections on the UNIX socket at `path`: a daemon is running there.
// False when there is no file, or only the socket file a killed process left behind (nobody
// accepts), which start_non_rt() replaces. Non-RT (connect, then close).
bool control_socket_in_use_non_rt(const std::string& path);

struct ServerCounters {
  std::uint64_t connections = 0;
  std::uint64_t served = 0;     // requests answered OK
  std::uint64_t errors = 0;     // requests answered ERR (any kind)
  std::uint64_t denied = 0;     // peers refused by credentials
  std::uint64_t timeouts = 0;
};

class ControlServer {
 public:
  ControlServer(ControlServerConfig config, ControlHandler& handler);
  ~ControlServer();  // stop_non_rt()
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Creates the socket (removing a stale one left by a dead daemon; refusing when another daemon
  // answers on it), applies mode and group, starts the thread. Returns an empty string on success,
  // else the reason ("control socket /run/hdtorque/hdtorqued.sock: bind: Permission denied").
  std::string start_non_rt();
  // Wakes the thread, joins it, removes the socket file. Idempotent.
  void stop_non_rt();

  bool running() const { return thread_.joinable(); }
  const ControlServerConfig& config() const { return config_; }
  ServerCounters counters() const;

 private:
  void run();
  void serve_one(int fd);

  ControlServerConfig config_;
  ControlHandler& handler_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: stop request
  std::thread thread_;
  std::atomic<std::uint64_t> connections_{0}, served_{0}, errors_{0}, denied_{0}, timeouts_{0};
};

}  // namespace hdtorque::ctl
