// hdtorquectl: command-line client of a running hdtorqued (control socket, see control_protocol.h).
//
// Reads the global options, then hands the command to its subcommand (one file each in this folder,
// subcommand.h); a command line becomes one protocol request line checked with the same parser the
// daemon uses, so a mistake is reported before anything is sent. Exit codes: see kUsageTail and
// control_client.h.
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "common/result.h"
#include "common/version.h"
#include "daemon/ctl/hdtorquectl/cli_args.h"
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"
#include "daemon/ctl/runtime_dir.h"

namespace hdtorque::ctl::cli {

namespace {

constexpr const char* kUsageHead = R"(usage: hdtorquectl [GLOBAL OPTIONS] COMMAND [ARGS]

Talks to the running hdtorqued over its control socket.

Global options:
  --socket PATH    control socket (default: $HDTORQUE_SOCKET, else control_socket.path of --config,
                   else /run/hdtorque/hdtorqued.sock, or /run/hdtorque/NAME.sock for --instance NAME)
  --instance NAME  the hdtorqued instance (one per CAN bus; default $HDTORQUE_INSTANCE, else
                   "default"). A socket in /run/hdtorque is also looked for where a daemon started
                   by hand puts it: $XDG_RUNTIME_DIR/hdtorque/, then /tmp/hdtorque-UID/.
                   --socket and $HDTORQUE_SOCKET win over it.
  --config FILE    read the socket path from the daemon's configuration file
  --timeout MS     give up when the daemon has not answered within MS milliseconds (default 3000)
  --version        the version and the git revision of the build
  -h, --help       this text (also COMMAND --help)

Commands:
)";

constexpr const char* kUsageTail = R"(  AXIS is an axis' configured name (joint1) or its 0-based number in configuration order (0), for
  every command. Without --axis, a command applies to every axis.
  A request that is malformed or out of range for any axis is refused and changes nothing.

Exit codes:
  0  success
  1  the daemon refused or could not carry out the command (wrong state, file not writable, ...)
  2  usage error: bad command line, or a request the daemon found malformed or out of range
  3  hdtorqued is not running (no socket, or nothing listening on it)
  4  permission denied: this user may not use the socket (join the daemon's group, e.g. 'hdtorque')
  5  communication error: no answer in time, or a broken answer

EXAMPLES
  hdtorquectl status                         # the default instance; sudo not needed for members of
                                             # group hdtorque (sudo usermod -aG hdtorque $USER, log in again)
  hdtorquectl --instance can1 status --json
  hdtorquectl reference set 0 --axis joint1  # hold zero torque on axis joint1
  hdtorquectl afc on --axis 0
  hdtorquectl reference sine --amplitude 5 --frequency 1 --axis joint1
  hdtorquectl identify --axis joint1 --out /var/lib/hdtorque/joint1.yaml
  hdtorquectl design --model /var/lib/hdtorque/joint1.yaml --axis joint1
  hdtorquectl --config config/hdtorqued-demo.yaml status   # a daemon started by hand with that file
)";

void print_usage() {
  std::fputs(kUsageHead, stdout);
  for (const Subcommand* c : subcommands()) std::fputs(c->usage, stdout);
  std::fputs(kUsageTail, stdout);
}

const ArgSpec& global_spec() {
  static const ArgSpec spec = [] {
    ArgSpec s;
    s.options = {{"socket", true}, {"instance", true}, {"config", true}, {"timeout", true}, {"version", false}};
    s.equals_form = false;
    s.single_dash = false;
    s.stop_at_positional = true;
    s.unknown_takes_value = false;
    s.stop_after = {"version"};
    s.check = [](const ParsedOption& o) -> std::optional<std::string> {
      if (o.name == "instance" && o.value.empty()) return std::string("needs a name");
      if (o.name != "timeout") return std::nullopt;
      char* end = nullptr;
      const long t = std::strtol(o.value.c_str(), &end, 10);
      if (end == o.value.c_str() || *end != '\0' || t < 1 || t > 600000) return std::string("bad");
      return std::nullopt;
    };
    return s;
  }();
  return spec;
}

int global_error(const ArgError& e) {
  if (e.kind == ArgError::Kind::unknown_option) return usage_error("unknown global option '" + e.arg + "'");
  if (e.arg == "--socket") return usage_error("--socket needs a path");
  if (e.arg == "--instance") return usage_error("--instance needs a name");
  if (e.arg == "--config") return usage_error("--config needs a file");
  return usage_error("--timeout needs milliseconds between 1 and 600000");
}

// The instance named by --instance or $HDTORQUE_INSTANCE; failed with the reason when it is not valid.
Result<std::string> resolve_instance(std::string instance) {
  if (instance.empty()) {
    if (const char* env = std::getenv("HDTORQUE_INSTANCE"); env != nullptr && *env != '\0') instance = env;
  }
  if (instance.empty()) instance = kDefaultInstance;
  if (!valid_instance_name(instance)) {
    return Failure{"instance '" + instance + "' (--instance or HDTORQUE_INSTANCE): an instance name is 1..31 "
                   "characters of A-Z a-z 0-9 _ -"};
  }
  return instance;
}

int run(const std::vector<std::string>& args) {
  auto parsed = parse_args(args, global_spec());
  if (const auto* e = std::get_if<ArgError>(&parsed)) return global_error(*e);
  const ParsedArgs& g = std::get<ParsedArgs>(parsed);
  const std::size_t i = g.next;
  if (g.help || (i < args.size() && args[i] == "help")) {
    print_usage();
    return kExitOk;
  }
  if (g.has("version")) {
    std::printf("%s\n", hdtorque::version_line("hdtorquectl").c_str());
    return kExitOk;
  }
  Context ctx;
  ctx.socket_arg = g.value("socket").value_or("");
  ctx.config_file = g.value("config").value_or("");
  if (const auto t = g.value("timeout")) ctx.timeout_ms = static_cast<int>(std::strtol(t->c_str(), nullptr, 10));
  const Result<std::string> instance = resolve_instance(g.value("instance").value_or(""));
  if (!instance) return usage_error(instance.message());
  ctx.instance = *instance;
  if (i >= args.size()) return usage_error("no command given");
  // COMMAND --help (identify --help, design --help, ...): the usage, before any option is parsed.
  for (std::size_t k = i; k < args.size(); ++k)
    if (args[k] == "-h" || args[k] == "--help") {
      print_usage();
      return kExitOk;
    }
  for (const Subcommand* c : subcommands())
    if (args[i] == c->name) return c->run(args, i, ctx);
  return run_request(args, i, ctx, {});  // any other word: the daemon's parser names the mistake
}

}  // namespace

const std::vector<const Subcommand*>& subcommands() {
  static const std::vector<const Subcommand*> all = {
      &kStatusCommand, &kStatsCommand, &kPingCommand,   &kAfcCommand,      &kReferenceCommand, &kGainCommand,
      &kRecordCommand, &kFaultCommand, &kDesignCommand, &kIdentifyCommand, &kTareCommand,
  };
  return all;
}

}  // namespace hdtorque::ctl::cli

int main(int argc, char** argv) {
  return hdtorque::ctl::cli::run(std::vector<std::string>(argv + 1, argv + argc));
}
