// Client side of the control socket (non-RT): send one request line, collect the response.
// Used by hdtorquectl and by tests; the protocol is described in control_protocol.h.
#pragma once

#include <string>

#include "daemon/ctl/control_protocol.h"

namespace hdtorque::ctl {

enum class ClientOutcome {
  ok,           // "OK" status line
  error,        // "ERR kind message" status line (see ClientResponse::error)
  not_running,  // no socket file, or nothing listening (ENOENT, ECONNREFUSED)
  permission,   // the socket or its directory may not be opened by this user (EACCES, EPERM)
  timeout,      // no complete response within the timeout
  protocol,     // the response broke the protocol (no status line, garbage, connection reset)
  usage,        // the socket path is invalid (empty, too long)
};

struct ClientResponse {
  ClientOutcome outcome = ClientOutcome::protocol;
  ErrorKind error = ErrorKind::none;  // for outcome == error
  std::string message;                // status line text after "OK"/"ERR kind", or the local problem
  std::string payload;                // payload lines without their '|' prefix, each ending in '\n'
};

// Connects to `socket_path`, sends `line` + '\n', reads until the status line. Never throws.
ClientResponse send_request(const std::string& socket_path, const std::string& line, int timeout_ms);

// Exit status for scripts (hdtorquectl's exit code):
//   0 success; 1 the daemon refused or failed the command (ERR state|failed|internal);
//   2 usage: bad command line or ERR malformed|range|toolong; 3 the daemon is not running;
//   4 permission denied (socket permissions or ERR denied); 5 communication error (timeout, protocol).
int exit_code_for(const ClientResponse& r);

inline constexpr int kExitOk = 0;
inline constexpr int kExitRefused = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitNotRunning = 3;
inline constexpr int kExitPermission = 4;
inline constexpr int kExitComm = 5;

}  // namespace hdtorque::ctl
