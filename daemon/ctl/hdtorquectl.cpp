// hdtorquectl: command-line client of a running hdtorqued (control socket, see control_server.h).
//
// The command line is turned into one protocol request line and checked with the same parser the
// daemon uses, so a mistake is reported before anything is sent; then the request is sent and the
// answer printed. Exit codes: see kUsage below and control_client.h.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <map>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "common/config_node.h"
#include "common/version.h"
#include "daemon/ctl/axis_arg.h"
#include "daemon/ctl/control_client.h"
#include "daemon/ctl/control_server.h"
#include "daemon/ctl/design_command.h"
#include "daemon/ctl/runtime_dir.h"
#include "daemon/ident/bode_plot.h"
#include "daemon/ident/ident_report.h"

extern char** environ;

namespace {

using namespace hdtorque::ctl;

constexpr const char* kUsage = R"(usage: hdtorquectl [GLOBAL OPTIONS] COMMAND [ARGS]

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
  status [--json]            per axis: NMT state, CiA 402 state and statusword, fault (code and text),
                             reference, torque, command, AFC kind/state and amplitude per harmonic;
                             cycle statistics; recording; faults seen. --json: one JSON object.
  stats [--json]             cycle counters, wake-up lateness and SYNC->RPDO turnaround histograms,
                             and every other counter the daemon keeps.
  ping                       checks that the daemon answers.
  afc on [--kind conventional|dob] [--axis AXIS]
                             switch the adaptive feedforward on (default: the configured kind).
  afc off [--axis AXIS]         switch it off; the feedforward goes to zero, the estimates are kept.
  afc reset [--axis AXIS]       zero the adapted amplitudes and the warm-start map (AFC stays on or off).
  afc save [FILE] [--axis AXIS] store the AFC's converged estimates per harmonic and speed/load bin
                                (warm start; default file <state_directory>/<instance>.<axis>.afcmap).
  reference set NM [--axis AXIS]
                             constant reference torque in Nm.
  reference step --to NM [--from NM] [--at S] [--axis AXIS]
                             step from the current value (or --from) to --to, S seconds from now.
  reference sine --amplitude NM --frequency HZ [--offset NM] [--axis AXIS]
                             offset + amplitude * sin(2 pi f t).
  reference gravity [--amplitude NM] [--ratio N] [--axis AXIS]
                             -amplitude * sin(theta_m / ratio), default 35.4 Nm and 50.
  reference eq14 [--axis AXIS]  the variable-speed gravity profile.
  reference config [--axis AXIS]
                             back to the reference generator of the configuration file.
  gain HARMONIC GAIN [--axis AXIS]
                             AFC adaptation gain for one configured harmonic (e.g. gain 2 100).
  record start FILE          record telemetry CSV to FILE (written by the daemon's user; under
                             systemd only below /var/lib/hdtorque or /var/log/hdtorque).
  record stop                stop recording and close the file.
  fault reset [--axis AXIS]     acknowledge drive faults (CiA 402 fault reset) and resume; also ends the
                             zero-torque hold after a stopped identification run.
  design --model FILE.yaml [--axis AXIS] [--config DAEMON.yaml]
                             offline, no daemon needed: propose a controller section for an axis
                             from an identified plant_model (num/den), with its AFC margins and the
                             changes against the axis' current section (default config
                             /etc/hdtorque/hdtorqued.yaml). Applies nothing.
  design --check [--speeds N] [--axis AXIS] [--config DAEMON.yaml]
                             the AFC margin table (per mode, harmonic and speed) of the axis'
                             current controller section; exit 1 when the check fails.
  identify --axis AXIS --out FILE.yaml [--amplitude NM] [--bias NM] [--band LO..HI] [--periods N]
           [--samples N] [--seed S] [--excitation KIND] [--locked|--free] [--no-plot]
                             measure the axis' own actuator: the daemon plays a multisine (defaults
                             5 Nm peak, 2 Nm bias, 2..250 Hz, 1 settle + 4 periods of 2000 samples =
                             10 s at 1 kHz; --locked: open loop, output locked, the default; --free:
                             through the IMC) and records it to FILE.record.csv; progress is shown
                             until the run ends, then the model is fitted and written to FILE.yaml,
                             with FILE-frf.csv and the Bode plot FILE.png beside it. Nothing is
                             applied to the controller: the result is only a file. --excitation
                             multisine (default), odd_multisine (odd lines only, with unexcited
                             detection lines: the result also reports the nonlinear distortion per
                             band and warns above -30 dB) or chirp. A stopped run
                             exits 1 with the reason; the axis then holds zero torque until
                             'fault reset'.
  identify abort [--axis AXIS]
                             stop a running identification (torque ramps to the bias, then to zero).
  tare [--axis AXIS] [--cycles N]
                             zero the torque sensor of an axis at rest (enabled, not moving, no
                             identification): the daemon holds torque 0, averages N samples (default
                             500) after a short settling, stores the offset in its state directory
                             (<instance>.<axis>.tare) and applies it now and at every start-up.
  AXIS is an axis' configured name (joint1) or its 0-based number in configuration order (0), for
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

// The parser speaks protocol keys (amplitude_nm=A); say them the way this program takes them.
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
      {"cycles", "cycles"},
  };
  return m;
}

// The instance named by --instance or $HDTORQUE_INSTANCE; "" and a message when it is not valid.
std::string resolve_instance(std::string instance, std::string& err) {
  if (instance.empty()) {
    if (const char* env = std::getenv("HDTORQUE_INSTANCE"); env != nullptr && *env != '\0') instance = env;
  }
  if (instance.empty()) instance = kDefaultInstance;
  if (!valid_instance_name(instance)) {
    err = "instance '" + instance + "' (--instance or HDTORQUE_INSTANCE): an instance name is 1..31 characters "
          "of A-Z a-z 0-9 _ -";
    return {};
  }
  return instance;
}

// --socket, else $HDTORQUE_SOCKET (both used as given), else control_socket.path of --config or the
// instance's default path, looked up by the runtime directory rule (runtime_dir.h). `where` says
// what was tried, for error messages.
std::string resolve_socket(std::string socket_path, const std::string& config_file, const std::string& instance,
                           bool& bad, std::string& where) {
  bad = false;
  where = "instance '" + instance + "'";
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
      bad = true;
      return path;
    }
  }
  const SocketPlace place = find_socket_non_rt(path, RuntimeEnv::current());
  if (!place.ok) where += ": " + place.message;
  return place.path;
}

std::string g_where;  // instance and places tried, for the messages of local failures

int report_failure(const ClientResponse& r) {
  if (r.outcome == ClientOutcome::error) std::fprintf(stderr, "hdtorquectl: %s: %s\n", to_string(r.error), r.message.c_str());
  else std::fprintf(stderr, "hdtorquectl: %s [%s]\n", r.message.c_str(), g_where.c_str());
  return exit_code_for(r);
}

// Axis index from a number or a configured name (looked up in the daemon's status): axis_arg.h.
std::optional<int> axis_index(const std::string& socket, const std::string& axis, int timeout_ms, std::string& err) {
  if (axis_arg_is_number(axis)) return resolve_axis_arg(axis, {}, err);
  const ClientResponse r = send_request(socket, "status", timeout_ms);
  if (r.outcome != ClientOutcome::ok) {
    err = r.message;
    return std::nullopt;
  }
  return resolve_axis_arg(axis, axis_names_from_status_text(r.payload), err);
}

// The "  identification: ..." line of axis `index` in a text status.
std::string ident_line(const std::string& status, int index) {
  const std::string head = "axis " + std::to_string(index) + " (";
  std::size_t p = status.find(head);
  if (p == std::string::npos) return {};
  const std::string key = "  identification: ";
  p = status.find(key, p);
  if (p == std::string::npos) return {};
  const std::size_t e = status.find('\n', p);
  return status.substr(p + key.size(), e == std::string::npos ? std::string::npos : e - p - key.size());
}

// "" when this process can write `file` (absolute): an existing file opens for writing, or its
// directory takes a new file (tried with a temporary file, removed again); else the reason.
std::string cannot_write(const std::string& file) {
  if (::access(file.c_str(), F_OK) == 0) {
    const int fd = ::open(file.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return std::strerror(errno);
    ::close(fd);
    return {};
  }
  const std::string dir = file.rfind('/') == 0 ? "/" : file.substr(0, file.rfind('/'));
  std::string probe = dir + "/.hdtorquectl-XXXXXX";
  const int fd = ::mkstemp(probe.data());
  if (fd < 0) return std::string(std::strerror(errno)) + " (cannot create a file in " + dir + ")";
  ::close(fd);
  ::unlink(probe.c_str());
  return {};
}

// hdtorquectl identify ...: start, follow, fit.
int identify_main(const std::vector<std::string>& a, const std::string& socket, int timeout_ms,
                  const std::string& config_file) {
  std::string axis, out, band, amplitude, bias, periods, samples, seed, excitation;
  bool locked = true, mode_given = false, plot = true, abort = false;
  std::size_t k = 0;
  if (!a.empty() && a[0] == "abort") {
    abort = true;
    k = 1;
  }
  for (; k < a.size(); ++k) {
    std::string o = a[k], v;
    if (o == "--locked" || o == "--free") {
      if (mode_given && locked != (o == "--locked")) return usage_error("identify: --locked and --free exclude each other");
      locked = o == "--locked";
      mode_given = true;
      continue;
    }
    if (o == "--no-plot") {
      plot = false;
      continue;
    }
    if (o.rfind("--", 0) != 0) return usage_error("identify: unexpected argument '" + o + "'");
    if (auto eq = o.find('='); eq != std::string::npos) {
      v = o.substr(eq + 1);
      o = o.substr(0, eq);
    } else {
      if (k + 1 >= a.size()) return usage_error("identify: option " + o + " needs a value");
      v = a[++k];
    }
    if (o == "--axis") axis = v;
    else if (abort) return usage_error("identify abort: unknown option '" + o + "' (only --axis)");
    else if (o == "--out") out = v;
    else if (o == "--band") band = v;
    else if (o == "--amplitude") amplitude = v;
    else if (o == "--bias") bias = v;
    else if (o == "--periods") periods = v;
    else if (o == "--samples") samples = v;
    else if (o == "--seed") seed = v;
    else if (o == "--excitation") excitation = v;
    else return usage_error("identify: unknown option '" + o + "'");
  }
  std::string err;
  std::optional<int> index;
  if (!axis.empty()) {
    index = axis_index(socket, axis, timeout_ms, err);
    if (!index) {
      std::fprintf(stderr, "hdtorquectl: identify: %s\n", err.c_str());
      return kExitUsage;
    }
  }
  if (abort) {
    std::string line = "identify abort" + (index ? " axis=" + std::to_string(*index) : std::string());
    const ClientResponse r = send_request(socket, line, timeout_ms);
    if (r.outcome != ClientOutcome::ok) return report_failure(r);
    std::printf("%s\n", r.message.c_str());
    return kExitOk;
  }
  if (!index) return usage_error("identify: --axis NAME|N is required");
  if (out.empty()) return usage_error("identify: --out FILE.yaml is required");
  if (out[0] != '/') {
    char cwd[4096];
    if (::getcwd(cwd, sizeof cwd) == nullptr) return usage_error("cannot determine the current directory");
    out = std::string(cwd) + "/" + out;
  }
  std::string stem = out;
  for (const char* ext : {".yaml", ".yml"})
    if (stem.size() > std::strlen(ext) && stem.compare(stem.size() - std::strlen(ext), std::strlen(ext), ext) == 0)
      stem.resize(stem.size() - std::strlen(ext));
  const std::string record = stem + ".record.csv", png = stem + ".png", frf = stem + "-frf.csv";
  std::string line = "identify start axis=" + std::to_string(*index) + " record=" + record;
  if (!amplitude.empty()) line += " amplitude_nm=" + amplitude;
  if (!bias.empty()) line += " bias_nm=" + bias;
  if (!band.empty()) line += " band=" + band;
  if (!periods.empty()) line += " periods=" + periods;
  if (!samples.empty()) line += " samples=" + samples;
  if (!seed.empty()) line += " seed=" + seed;
  if (!excitation.empty()) line += " excitation=" + excitation;
  line += locked ? " mode=locked" : " mode=free";
  for (const std::string* v : std::initializer_list<const std::string*>{&record, &amplitude, &bias, &band, &periods, &samples, &seed, &excitation})
    if (v->find_first_of(" \t\n") != std::string::npos)
      return usage_error("identify: '" + *v + "' contains a space");
  if (auto parsed = parse_request(line); std::holds_alternative<ParseError>(parsed))
    return usage_error(std::get<ParseError>(parsed).message);
  // The files this program writes after the run, checked before any torque (the daemon checks the
  // record it writes, as its own user, when it takes the start).
  for (const std::string* f : std::initializer_list<const std::string*>{&out, &frf, &png}) {
    if (f == &png && !plot) continue;
    if (const std::string why = cannot_write(*f); !why.empty()) {
      std::fprintf(stderr, "hdtorquectl: identify: %s cannot be written by this user (uid %u): %s; nothing was started\n",
                   f->c_str(), static_cast<unsigned>(::geteuid()), why.c_str());
      return kExitRefused;
    }
  }
  const ClientResponse r = send_request(socket, line, timeout_ms);
  if (r.outcome != ClientOutcome::ok) return report_failure(r);
  std::printf("%s\n", r.message.c_str());
  std::fflush(stdout);

  // Follow the run until the daemon reports done or aborted (the record is then written).
  std::string last_progress, state_line;
  int failures = 0;
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const ClientResponse s = send_request(socket, "status", timeout_ms);
    if (s.outcome != ClientOutcome::ok) {
      if (++failures >= 25) {
        std::fprintf(stderr, "hdtorquectl: identify: the daemon stopped answering: %s\n", s.message.c_str());
        return kExitComm;
      }
      continue;
    }
    failures = 0;
    state_line = ident_line(s.payload, *index);
    if (state_line.find("record " + record) == std::string::npos) {
      std::fprintf(stderr, "hdtorquectl: identify: axis %d no longer reports this run (%s)\n", *index, state_line.c_str());
      return kExitRefused;
    }
    const std::string state = state_line.substr(0, state_line.find_first_of(" ,"));
    std::string progress;
    if (state_line.find(", settling") != std::string::npos) progress = "settling";
    else if (auto p = state_line.find("period "); p != std::string::npos) progress = state_line.substr(p, state_line.find(',', p) - p);
    if (state == "ramping") progress = "ramping down";
    if (!progress.empty() && progress != last_progress && state != "done" && state != "aborted") {
      std::printf("%s\n", progress.c_str());
      std::fflush(stdout);
      last_progress = progress;
    }
    if (state == "done" || state == "aborted") {
      if (state == "aborted") {
        const auto p = state_line.find("stop reason: ");
        const std::string why = p == std::string::npos ? "unknown" : state_line.substr(p + 13, state_line.find(", record", p) - p - 13);
        std::fprintf(stderr, "hdtorquectl: identification aborted: %s (partial record %s; the axis holds zero torque "
                     "until 'hdtorquectl fault reset --axis %d')\n", why.c_str(), record.c_str(), *index);
        return kExitRefused;
      }
      break;
    }
  }
  if (auto p = state_line.find("error: "); p != std::string::npos) {
    std::fprintf(stderr, "hdtorquectl: identify: the daemon could not write the record: %s\n", state_line.substr(p + 7).c_str());
    return kExitRefused;
  }
  std::printf("run done, record %s\n", record.c_str());
  namespace id = hdtorque::ident;
  const std::string json = stem + "-report.json", dist = stem + "-distortion.csv";
  bool distortion = false;
  try {
    const id::IdentRecord rec = id::read_record_csv(record);
    const id::IdentResult res = id::identify_from_record(rec, id::FitOptions{});
    id::write_result_yaml(out, res, record);
    id::write_frf_csv(frf, res);
    id::IdentSet one;
    one.runs.push_back(res);
    one.runs.back().record_path = record;
    one.dc_gain = id::spread_of({res.fit.dc_gain}, {res.fit.dc_gain_std});
    id::write_set_json(json, one);
    distortion = res.distortion.available;
    if (distortion) id::write_distortion_csv(dist, one);
    std::fputs(id::summary_text(res).c_str(), stdout);
    for (const auto& w : id::set_warnings(one)) std::printf("WARNING: %s\n", w.c_str());
    std::printf("wrote %s, %s, %s%s\n", out.c_str(), json.c_str(), frf.c_str(), distortion ? (", " + dist).c_str() : "");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hdtorquectl: identify: %s\n", e.what());
    return kExitRefused;
  }
  // What the proposal would change in this axis' configuration (nothing is applied).
  std::printf("proposed controller for this axis (from %s; nothing applied):\n", out.c_str());
  std::fflush(stdout);
  std::vector<std::string> design_args{"--model", out};
  if (!axis.empty()) {
    design_args.push_back("--axis");
    design_args.push_back(axis);
  }
  if (hdtorque::ctl::run_design_command(design_args, config_file, stdout, stderr) != 0)
    std::fprintf(stderr, "hdtorquectl: identify: the design step could not use the daemon configuration; "
                 "FILE.yaml still holds the model and a proposal for a 98 Nm limit\n");
  if (plot) {
    const hdtorque::ident::PlotOutcome po =
        hdtorque::ident::plot_bode_non_rt(std::vector<std::string>{frf}, distortion ? dist : std::string(), png);
    if (!po.ok)
      std::fprintf(stderr, "hdtorquectl: warning: no plot: %s\n", po.message.c_str());
    else
      std::printf("wrote %s\n", png.c_str());
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  std::string socket_path;
  std::string config_file;
  std::string instance_arg;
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
    } else if (a == "--version") {
      std::printf("%s\n", hdtorque::version_line("hdtorquectl").c_str());
      return kExitOk;
    } else if (a == "--socket") {
      auto v = value("--socket");
      if (!v) return usage_error("--socket needs a path");
      socket_path = *v;
    } else if (a == "--instance") {
      auto v = value("--instance");
      if (!v || v->empty()) return usage_error("--instance needs a name");
      instance_arg = *v;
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
  std::string instance_err;
  const std::string instance = resolve_instance(instance_arg, instance_err);
  if (instance.empty()) return usage_error(instance_err);
  if (i >= args.size()) return usage_error("no command given");
  // COMMAND --help (identify --help, design --help, ...): the usage, before any option is parsed.
  for (std::size_t k = i; k < args.size(); ++k)
    if (args[k] == "-h" || args[k] == "--help") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    }
  if (args[i] == "design")
    return hdtorque::ctl::run_design_command(std::vector<std::string>(args.begin() + static_cast<std::ptrdiff_t>(i) + 1, args.end()),
                                             config_file, stdout, stderr);
  if (args[i] == "identify") {
    bool bad = false;
    const std::string sock = resolve_socket(socket_path, config_file, instance, bad, g_where);
    if (bad) return kExitUsage;
    return identify_main(std::vector<std::string>(args.begin() + static_cast<std::ptrdiff_t>(i) + 1, args.end()), sock,
                         timeout_ms, config_file);
  }

  // command words -> request line
  std::vector<std::string> positional;
  std::vector<std::string> options;
  std::string axis_by_name;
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
      if (name == "axis" && !axis_arg_is_number(val)) {
        axis_by_name = val;  // resolved against the daemon's axes below
        val = "0";
      }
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
  // record start FILE, afc save FILE: the daemon needs an absolute path.
  if (positional.size() == 3 && ((positional[0] == "record" && positional[1] == "start") ||
                                 (positional[0] == "afc" && positional[1] == "save")) &&
      !positional[2].empty() && positional[2][0] != '/') {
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

  bool bad = false;
  socket_path = resolve_socket(socket_path, config_file, instance, bad, g_where);
  if (bad) return kExitUsage;
  if (!axis_by_name.empty()) {
    const ClientResponse st = send_request(socket_path, "status", timeout_ms);
    if (st.outcome != ClientOutcome::ok) return report_failure(st);
    std::string err;
    const std::optional<int> idx = resolve_axis_arg(axis_by_name, axis_names_from_status_text(st.payload), err);
    if (!idx) return usage_error("--axis " + axis_by_name + ": " + err);
    const std::size_t at = line.find(" axis=0");
    if (at != std::string::npos) line.replace(at, 7, " axis=" + std::to_string(*idx));
  }

  if (positional[0] == "tare") {
    // The daemon answers when the measurement is over: leave it the time of its own deadline.
    const auto c = line.find("cycles=");
    const long cycles = c == std::string::npos ? 500 : std::strtol(line.c_str() + c + 7, nullptr, 10);
    timeout_ms = std::max(timeout_ms, static_cast<int>(5000 + 25 * cycles));
  }
  ClientResponse r = send_request(socket_path, line, timeout_ms);
  std::fputs(r.payload.c_str(), stdout);
  int code = exit_code_for(r);
  if (r.outcome == ClientOutcome::ok) {
    if (!r.message.empty()) std::printf("%s\n", r.message.c_str());
  } else if (r.outcome == ClientOutcome::error) {
    std::fprintf(stderr, "hdtorquectl: %s: %s\n", to_string(r.error), r.message.c_str());
  } else {
    std::fprintf(stderr, "hdtorquectl: %s [%s]\n", r.message.c_str(), g_where.c_str());
  }
  return code;
}
