// hdtorquectl: command-line client of a running hdtorqued (control socket, see control_server.h).
//
// The command line is turned into one protocol request line and checked with the same parser the
// daemon uses, so a mistake is reported before anything is sent; then the request is sent and the
// answer printed. Exit codes: see kUsage below and control_client.h.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <map>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/ctl/control_client.h"
#include "daemon/ctl/control_server.h"
#include "daemon/ctl/design_command.h"

namespace {

using namespace hdtorque::ctl;

constexpr const char* kDefaultSocket = "/run/hdtorque/hdtorqued.sock";

constexpr const char* kUsage = R"(usage: hdtorquectl [GLOBAL OPTIONS] COMMAND [ARGS]

Talks to the running hdtorqued over its control socket.

Global options:
  --socket PATH    control socket (default: $HDTORQUE_SOCKET, else control_socket.path of --config,
                   else /run/hdtorque/hdtorqued.sock)
  --config FILE    read the socket path from the daemon's configuration file
  --timeout MS     give up when the daemon has not answered within MS milliseconds (default 3000)
  -h, --help       this text

Commands:
  status [--json]            per axis: NMT state, CiA 402 state and statusword, fault (code and text),
                             reference, torque, command, AFC kind/state and amplitude per harmonic;
                             cycle statistics; recording; faults seen. --json: one JSON object.
  stats [--json]             cycle counters, wake-up lateness and SYNC->RPDO turnaround histograms,
                             and every other counter the daemon keeps.
  ping                       checks that the daemon answers.
  afc on [--kind conventional|dob] [--axis N]
                             switch the adaptive feedforward on (default: the configured kind).
  afc off [--axis N]         switch it off; the feedforward goes to zero, the estimates are kept.
  afc reset [--axis N]       zero the adapted amplitudes (AFC stays on or off).
  reference set NM [--axis N]
                             constant reference torque in Nm.
  reference step --to NM [--from NM] [--at S] [--axis N]
                             step from the current value (or --from) to --to, S seconds from now.
  reference sine --amplitude NM --frequency HZ [--offset NM] [--axis N]
                             offset + amplitude * sin(2 pi f t).
  reference gravity [--amplitude NM] [--ratio N] [--axis N]
                             -amplitude * sin(theta_m / ratio), default 35.4 Nm and 50.
  reference eq14 [--axis N]  the variable-speed gravity profile.
  reference config [--axis N]
                             back to the reference generator of the configuration file.
  gain HARMONIC GAIN [--axis N]
                             AFC adaptation gain for one configured harmonic (e.g. gain 2 100).
  record start FILE          record telemetry CSV to FILE (written by the daemon's user; under
                             systemd only below /var/lib/hdtorque or /var/log/hdtorque).
  record stop                stop recording and close the file.
  fault reset [--axis N]     acknowledge drive faults (CiA 402 fault reset) and resume.
  design --model FILE.yaml [--axis NAME] [--config DAEMON.yaml]
                             offline, no daemon needed: propose a controller section for an axis
                             from an identified plant_model (num/den), with its AFC margins and the
                             changes against the axis' current section (default config
                             /etc/hdtorque/hdtorqued.yaml). Applies nothing.
  design --check [--speeds N] [--axis NAME] [--config DAEMON.yaml]
                             the AFC margin table (per mode, harmonic and speed) of the axis'
                             current controller section; exit 1 when the check fails.
  Without --axis, a command applies to every axis. Axis numbers are 0-based, in configuration order.
  A request that is malformed or out of range for any axis is refused and changes nothing.

Exit codes:
  0  success
  1  the daemon refused or could not carry out the command (wrong state, file not writable, ...)
  2  usage error: bad command line, or a request the daemon found malformed or out of range
  3  hdtorqued is not running (no socket, or nothing listening on it)
  4  permission denied: this user may not use the socket (join the daemon's group, e.g. 'hdtorque')
  5  communication error: no answer in time, or a broken answer
)";

// The parser speaks protocol keys (amplitude_nm=A); say them the way this program takes them.
std::string in_cli_terms(std::string msg) {
  static const std::pair<const char*, const char*> kTerms[] = {
      {"kind=conventional|dob", "--kind conventional|dob"}, {"axis=N", "--axis N"},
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

bool looks_like_number(const std::string& s) {
  if (s.size() < 2 || s[0] != '-') return false;
  return (s[1] >= '0' && s[1] <= '9') || s[1] == '.';
}

// CLI option name -> protocol key, per command.
const std::map<std::string, std::string>& option_keys() {
  static const std::map<std::string, std::string> m = {
      {"axis", "axis"}, {"kind", "kind"},       {"to", "to"},
      {"from", "from"}, {"at", "at_s"},         {"amplitude", "amplitude_nm"},
      {"frequency", "frequency_hz"}, {"offset", "offset_nm"}, {"ratio", "ratio"},
  };
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  std::string socket_path;
  std::string config_file;
  int timeout_ms = 3000;
  std::size_t i = 0;
  // global options
  for (; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](const char* name) -> std::optional<std::string> {
      if (i + 1 >= args.size()) return std::nullopt;
      (void)name;
      return args[++i];
    };
    if (a == "-h" || a == "--help" || a == "help") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    } else if (a == "--socket") {
      auto v = value("--socket");
      if (!v) return usage_error("--socket needs a path");
      socket_path = *v;
    } else if (a == "--config") {
      auto v = value("--config");
      if (!v) return usage_error("--config needs a file");
      config_file = *v;
    } else if (a == "--timeout") {
      auto v = value("--timeout");
      char* end = nullptr;
      long t = v ? std::strtol(v->c_str(), &end, 10) : 0;
      if (!v || end == v->c_str() || *end != '\0' || t < 1 || t > 600000) {
        return usage_error("--timeout needs milliseconds between 1 and 600000");
      }
      timeout_ms = static_cast<int>(t);
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown global option '" + a + "'");
    } else {
      break;
    }
  }
  if (i >= args.size()) return usage_error("no command given");
  if (args[i] == "design")
    return hdtorque::ctl::run_design_command(std::vector<std::string>(args.begin() + static_cast<std::ptrdiff_t>(i) + 1, args.end()),
                                             config_file, stdout, stderr);

  // command words -> request line
  std::vector<std::string> positional;
  std::vector<std::string> options;
  bool json = false;
  for (; i < args.size(); ++i) {
    std::string a = args[i];
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    }
    if (a == "--json") {
      json = true;
      continue;
    }
    if (a.rfind("--", 0) == 0) {
      std::string name = a.substr(2);
      std::string val;
      auto eq = name.find('=');
      if (eq != std::string::npos) {
        val = name.substr(eq + 1);
        name = name.substr(0, eq);
      } else {
        if (i + 1 >= args.size()) return usage_error("option --" + name + " needs a value");
        val = args[++i];
      }
      auto it = option_keys().find(name);
      if (it == option_keys().end()) return usage_error("unknown option '--" + name + "'");
      options.push_back(it->second + "=" + val);
      continue;
    }
    if (a.size() > 1 && a[0] == '-' && !looks_like_number(a)) return usage_error("unknown option '" + a + "'");
    positional.push_back(a);
  }
  if (json) {
    if (positional.empty() || (positional[0] != "status" && positional[0] != "stats")) {
      return usage_error("--json applies to status and stats only");
    }
    positional.push_back("json");
  }
  // record start FILE: the daemon needs an absolute path.
  if (positional.size() == 3 && positional[0] == "record" && positional[1] == "start" && !positional[2].empty() &&
      positional[2][0] != '/') {
    char cwd[4096];
    if (::getcwd(cwd, sizeof cwd) == nullptr) return usage_error("cannot determine the current directory");
    positional[2] = std::string(cwd) + "/" + positional[2];
  }
  std::string line;
  for (const auto& p : positional) {
    if (p.find(' ') != std::string::npos) return usage_error("argument '" + p + "' contains a space");
    line += (line.empty() ? "" : " ") + p;
  }
  for (const auto& o : options) line += " " + o;

  auto parsed = parse_request(line);
  if (auto* e = std::get_if<ParseError>(&parsed)) return usage_error(e->message);

  if (socket_path.empty()) {
    if (const char* env = std::getenv("HDTORQUE_SOCKET"); env != nullptr && *env != '\0') socket_path = env;
  }
  if (socket_path.empty() && !config_file.empty()) {
    try {
      auto root = hdtorque::ConfigNode::load_file(config_file);
      socket_path = kDefaultSocket;
      if (auto cs = root.optional_child("control_socket")) socket_path = cs->get<std::string>("path", kDefaultSocket);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "hdtorquectl: %s\n", e.what());
      return kExitUsage;
    }
  }
  if (socket_path.empty()) socket_path = kDefaultSocket;

  ClientResponse r = send_request(socket_path, line, timeout_ms);
  std::fputs(r.payload.c_str(), stdout);
  int code = exit_code_for(r);
  if (r.outcome == ClientOutcome::ok) {
    if (!r.message.empty()) std::printf("%s\n", r.message.c_str());
  } else if (r.outcome == ClientOutcome::error) {
    std::fprintf(stderr, "hdtorquectl: %s: %s\n", to_string(r.error), r.message.c_str());
  } else {
    std::fprintf(stderr, "hdtorquectl: %s\n", r.message.c_str());
  }
  return code;
}
