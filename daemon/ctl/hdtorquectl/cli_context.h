// What every hdtorquectl subcommand shares: the global options, the socket they lead to, and the
// wording of usage errors and failures (exit codes: control_client.h). Non-RT.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "daemon/ctl/control_client.h"

namespace hdtorque::ctl::cli {

struct Context {
  std::string socket_arg;   // --socket (may be empty)
  std::string config_file;  // --config (may be empty)
  std::string instance;     // --instance or $HDTORQUE_INSTANCE, checked
  int timeout_ms = 3000;    // --timeout
  std::string where;        // instance and places tried, for the messages of local failures

  // --socket, else $HDTORQUE_SOCKET (both used as given), else control_socket.path of --config or
  // the instance's default path, looked up by the runtime directory rule (runtime_dir.h); sets
  // `where`. nullopt when --config cannot be read (the reason is printed).
  std::optional<std::string> resolve_socket();
};

// The protocol parser speaks protocol keys (amplitude_nm=A); say them the way hdtorquectl takes them.
std::string in_cli_terms(std::string msg);
// Prints "hdtorquectl: MSG" and the pointer to --help on stderr; returns kExitUsage.
int usage_error(const std::string& msg);
// Prints the failure of a request (the daemon's ERR, or a local problem with ctx.where); returns
// its exit code.
int report_failure(const ClientResponse& r, const Context& ctx);
// The axis index of `axis` (a number, or a name looked up in the daemon's `status json`; axis_arg.h);
// failed with the reason (the daemon's answer, the status json, or the axis argument).
Result<int> axis_index(const std::string& socket, const std::string& axis, int timeout_ms);
// `path` made absolute against the current directory; nullopt when that cannot be determined.
std::optional<std::string> absolute_path(const std::string& path);

}  // namespace hdtorque::ctl::cli
