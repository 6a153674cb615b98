// Shared parts of the hdtorquectl subcommands (non-RT). See cli_context.h.
#include "daemon/ctl/hdtorquectl/cli_context.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <utility>

#include "common/config_node.h"
#include "daemon/ctl/axis_arg.h"
#include "daemon/ctl/control_render.h"
#include "daemon/ctl/runtime_dir.h"

namespace hdtorque::ctl::cli {

std::optional<std::string> Context::resolve_socket() {
  where = "instance '" + instance + "'";
  std::string socket_path = socket_arg;
  if (socket_path.empty()) {
    if (const char* env = std::getenv("HDTORQUE_SOCKET"); env != nullptr && *env != '\0') socket_path = env;
  }
  if (!socket_path.empty()) return socket_path;
  std::string path = default_socket_path(instance);
  if (!config_file.empty()) {
    try {
      auto root = hdtorque::ConfigNode::load_file(config_file);
      auto cs = root.optional_child("control_socket");
      path = control_socket_path(cs ? &*cs : nullptr, instance);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "hdtorquectl: %s\n", e.what());
      return std::nullopt;
    }
  }
  const SocketPlace place = find_socket_non_rt(path, RuntimeEnv::current());
  if (!place.ok) where += ": " + place.message;
  return place.path;
}

std::string in_cli_terms(std::string msg) {
  static const std::pair<const char*, const char*> kTerms[] = {
      {"kind=conventional|dob", "--kind conventional|dob"}, {"axis=N", "--axis AXIS"},
      {"to=NM", "--to NM"}, {"from=NM", "--from NM"}, {"at_s=S", "--at S"},
      {"amplitude_nm=A", "--amplitude NM"}, {"frequency_hz=F", "--frequency HZ"},
      {"offset_nm=O", "--offset NM"}, {"ratio=N", "--ratio N"}, {"status [json]", "status [--json]"},
      {"stats [json]", "stats [--json]"}, {"(only 'json')", "(only --json)"},
      {"'amplitude_nm'", "--amplitude"}, {"'frequency_hz'", "--frequency"}, {"'offset_nm'", "--offset"},
      {"'at_s'", "--at"}, {"amplitude_nm:", "--amplitude:"}, {"frequency_hz:", "--frequency:"},
      {"offset_nm:", "--offset:"}, {"at_s:", "--at:"}, {"ratio:", "--ratio:"}, {"axis:", "--axis:"},
  };
  for (const auto& [from, to] : kTerms) {
    for (std::size_t pos = msg.find(from); pos != std::string::npos; pos = msg.find(from, pos + std::strlen(to))) {
      msg.replace(pos, std::strlen(from), to);
    }
  }
  return msg;
}

int usage_error(const std::string& msg) {
  std::fprintf(stderr, "hdtorquectl: %s\n(run 'hdtorquectl --help' for the commands)\n", in_cli_terms(msg).c_str());
  return kExitUsage;
}

int report_failure(const ClientResponse& r, const Context& ctx) {
  if (r.outcome == ClientOutcome::error) std::fprintf(stderr, "hdtorquectl: %s: %s\n", to_string(r.error), r.message.c_str());
  else std::fprintf(stderr, "hdtorquectl: %s [%s]\n", r.message.c_str(), ctx.where.c_str());
  return exit_code_for(r);
}

Result<int> axis_index(const std::string& socket, const std::string& axis, int timeout_ms) {
  if (axis_arg_is_number(axis)) return resolve_axis_arg(axis, {});
  const ClientResponse r = send_request(socket, "status json", timeout_ms);
  if (r.outcome != ClientOutcome::ok) return Failure{r.message};
  const Result<StatusReport> status = read_status_json(r.payload);
  if (!status) return Failure{status.message()};
  return resolve_axis_arg(axis, axis_names(*status));
}

std::optional<std::string> absolute_path(const std::string& path) {
  if (!path.empty() && path[0] == '/') return path;
  char cwd[4096];
  if (::getcwd(cwd, sizeof cwd) == nullptr) return std::nullopt;
  return std::string(cwd) + "/" + path;
}

}  // namespace hdtorque::ctl::cli
