// One protocol request from the command line (non-RT). See request.h.
#include "daemon/ctl/hdtorquectl/request.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <variant>

#include "common/result.h"
#include "daemon/ctl/axis_arg.h"
#include "daemon/ctl/control_protocol.h"
#include "daemon/ctl/control_render.h"
#include "daemon/ctl/hdtorquectl/cli_args.h"

namespace hdtorque::ctl::cli {

namespace {

// CLI option name -> protocol key.
const std::map<std::string, std::string>& option_keys() {
  static const std::map<std::string, std::string> m = {
      {"axis", "axis"}, {"kind", "kind"},       {"to", "to"},
      {"from", "from"}, {"at", "at_s"},         {"amplitude", "amplitude_nm"},
      {"frequency", "frequency_hz"}, {"offset", "offset_nm"}, {"ratio", "ratio"},
      {"cycles", "cycles"},
  };
  return m;
}

const ArgSpec& request_spec() {
  static const ArgSpec spec = [] {
    ArgSpec s;
    for (const auto& [name, key] : option_keys()) s.options.push_back({name, true});
    s.options.push_back({"json", false});
    return s;
  }();
  return spec;
}

// The request line of a parsed command line; "" and `err` on a mistake. An axis given by name is
// sent as axis=0 until it is resolved (axis_by_name).
std::string request_line(ParsedArgs& a, const RequestRules& rules, std::string& axis_by_name, std::string& err) {
  std::vector<std::string>& positional = a.positional;
  std::string options;
  for (const ParsedOption& o : a.options) {
    if (o.name == "json") continue;
    std::string value = o.value;
    if (o.name == "axis" && !axis_arg_is_number(value)) {
      axis_by_name = value;  // resolved against the daemon's axes
      value = "0";
    }
    options += " " + option_keys().at(o.name) + "=" + value;
  }
  if (a.has("json")) {
    if (!rules.json) {
      err = "--json applies to status and stats only";
      return {};
    }
    positional.push_back("json");
  }
  // record start FILE, afc save FILE: the daemon needs an absolute path.
  if (rules.absolute_file != nullptr && positional.size() == 3 && positional[1] == rules.absolute_file &&
      !positional[2].empty()) {
    const std::optional<std::string> abs = absolute_path(positional[2]);
    if (!abs) {
      err = "cannot determine the current directory";
      return {};
    }
    positional[2] = *abs;
  }
  std::string line;
  for (const auto& p : positional) {
    if (p.find(' ') != std::string::npos) {
      err = "argument '" + p + "' contains a space";
      return {};
    }
    line += (line.empty() ? "" : " ") + p;
  }
  return line + options;
}

// Replaces the axis=0 of a named axis with its index in the daemon's status; an exit code on failure.
std::optional<int> resolve_axis_name(std::string& line, const std::string& socket, const std::string& name,
                                     const Context& ctx) {
  const ClientResponse st = send_request(socket, "status json", ctx.timeout_ms);
  if (st.outcome != ClientOutcome::ok) return report_failure(st, ctx);
  const Result<StatusReport> status = read_status_json(st.payload);
  if (!status) {
    std::fprintf(stderr, "hdtorquectl: %s [%s]\n", status.message().c_str(), ctx.where.c_str());
    return kExitComm;
  }
  const Result<int> idx = resolve_axis_arg(name, axis_names(*status));
  if (!idx) return usage_error("--axis " + name + ": " + idx.message());
  const std::size_t at = line.find(" axis=0");
  if (at != std::string::npos) line.replace(at, 7, " axis=" + std::to_string(*idx));
  return std::nullopt;
}

// Sends the request and prints the answer; the exit code.
int send_and_print(const std::string& socket, const std::string& line, int timeout_ms, const Context& ctx) {
  const ClientResponse r = send_request(socket, line, timeout_ms);
  std::fputs(r.payload.c_str(), stdout);
  if (r.outcome == ClientOutcome::ok) {
    if (!r.message.empty()) std::printf("%s\n", r.message.c_str());
  } else if (r.outcome == ClientOutcome::error) {
    std::fprintf(stderr, "hdtorquectl: %s: %s\n", to_string(r.error), r.message.c_str());
  } else {
    std::fprintf(stderr, "hdtorquectl: %s [%s]\n", r.message.c_str(), ctx.where.c_str());
  }
  return exit_code_for(r);
}

}  // namespace

int run_request(const std::vector<std::string>& words, std::size_t first, Context& ctx, const RequestRules& rules) {
  auto parsed = parse_args(words, request_spec(), first);
  if (auto* e = std::get_if<ArgError>(&parsed)) return usage_error(e->message());
  ParsedArgs& a = std::get<ParsedArgs>(parsed);
  std::string axis_by_name, err;
  std::string line = request_line(a, rules, axis_by_name, err);
  if (!err.empty()) return usage_error(err);
  const auto request = parse_request(line);
  if (const auto* e = std::get_if<ParseError>(&request)) return usage_error(e->message);

  const std::optional<std::string> socket = ctx.resolve_socket();
  if (!socket) return kExitUsage;
  if (!axis_by_name.empty()) {
    if (const std::optional<int> code = resolve_axis_name(line, *socket, axis_by_name, ctx)) return *code;
  }
  int timeout_ms = ctx.timeout_ms;
  if (rules.tare_timeout) {
    // The daemon answers when the measurement is over: leave it the time of its own deadline.
    const auto c = line.find("cycles=");
    const long cycles = c == std::string::npos ? 500 : std::strtol(line.c_str() + c + 7, nullptr, 10);
    timeout_ms = std::max(timeout_ms, static_cast<int>(5000 + 25 * cycles));
  }
  return send_and_print(*socket, line, timeout_ms, ctx);
}

}  // namespace hdtorque::ctl::cli
