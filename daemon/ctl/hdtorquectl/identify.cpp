// hdtorquectl identify: start an identification run of one axis, follow it through the daemon's
// `status json` until it ends, then fit the model from the record and write it with its FRF,
// report, proposal and Bode plot beside it (daemon/ident). With --amplitudes A,B[,C] it runs once
// per amplitude, one after the other, and fits the records as one amplitude set (identify_set:
// the spread of the first resonance and DC gain over amplitude, a design checked on every model).
// identify abort: stop a running one.
#include <fcntl.h>
#include <sys/types.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <initializer_list>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "common/result.h"
#include "daemon/ctl/control_protocol.h"
#include "daemon/ctl/control_render.h"
#include "daemon/ctl/hdtorquectl/cli_args.h"
#include "daemon/ctl/hdtorquectl/design.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"
#include "daemon/ident/bode_plot.h"
#include "daemon/ident/ident_report.h"

namespace hdtorque::ctl::cli {

namespace {

struct IdentifyArgs {
  bool abort = false;
  std::string axis, out, band, amplitude, bias, periods, samples, seed, excitation;
  hdtorque::ident::DesignContext design;  // --resonance-band (the rest comes from the configuration)
  std::vector<std::string> amplitudes;  // --amplitudes A,B[,C]: one run per amplitude, as given
  bool locked = true, plot = true;
};

// One run over the bus: its amplitude ("" = the daemon's default or --amplitude) and record.
struct Run {
  std::string amplitude, record;
};

// The files of an identification, named after --out FILE.yaml: FILE.record.csv for one run,
// FILE-A.record.csv per amplitude A of --amplitudes.
struct RunFiles {
  std::string out, stem, png, json;
  std::vector<Run> runs;
};

constexpr std::size_t kMaxAmplitudes = 8;  // identify_set's limit (hdtorque-ident refuses more too)

// The values of --amplitudes "A,B[,C]": 2..8 distinct positive numbers, as written; a message on a
// mistake.
std::variant<std::vector<std::string>, std::string> parse_amplitudes(const std::string& list) {
  std::vector<std::string> out;
  std::vector<double> seen;
  std::size_t pos = 0;
  for (;;) {
    const std::size_t comma = list.find(',', pos);
    const std::string v = list.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    const double a = std::strtod(v.c_str(), &end);
    if (v.empty() || end != v.c_str() + v.size() || !std::isfinite(a) || a <= 0.0)
      return "--amplitudes: '" + v + "' is not a positive number of Nm (e.g. --amplitudes 2,5,8)";
    for (const double b : seen)
      if (b == a) return "--amplitudes: " + v + " Nm is given twice";
    seen.push_back(a);
    out.push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (out.size() < 2 || out.size() > kMaxAmplitudes)
    return "--amplitudes needs 2 to " + std::to_string(kMaxAmplitudes) + " amplitudes, got " + std::to_string(out.size()) +
           " (one amplitude: --amplitude NM)";
  return out;
}

ArgSpec identify_spec(bool abort, bool& locked) {
  ArgSpec s;
  s.options = {{"axis", true}, {"locked", false}, {"free", false}, {"no-plot", false}};
  if (!abort) {
    for (const char* name : {"out", "band", "amplitude", "amplitudes", "bias", "periods", "samples", "seed", "excitation",
                             "resonance-band"})
      s.options.push_back({name, true});
  }
  s.single_dash = false;
  s.max_positional = 0;
  s.check = [&locked, mode_given = false](const ParsedOption& o) mutable -> std::optional<std::string> {
    if (o.name != "locked" && o.name != "free") return std::nullopt;
    if (mode_given && locked != (o.name == "locked")) return std::string("--locked and --free exclude each other");
    locked = o.name == "locked";
    mode_given = true;
    return std::nullopt;
  };
  return s;
}

// The command line after "identify"; an exit code on a mistake.
std::optional<int> parse_identify(const std::vector<std::string>& words, std::size_t first, IdentifyArgs& a) {
  if (first < words.size() && words[first] == "abort") {
    a.abort = true;
    ++first;
  }
  auto parsed = parse_args(words, identify_spec(a.abort, a.locked), first);
  if (const auto* e = std::get_if<ArgError>(&parsed)) {
    switch (e->kind) {
      case ArgError::Kind::unexpected_argument: return usage_error("identify: unexpected argument '" + e->arg + "'");
      case ArgError::Kind::missing_value: return usage_error("identify: option " + e->arg + " needs a value");
      case ArgError::Kind::invalid_value: return usage_error("identify: " + e->detail);
      case ArgError::Kind::unknown_option:
        return usage_error(a.abort ? "identify abort: unknown option '" + e->arg + "' (only --axis)"
                                   : "identify: unknown option '" + e->arg + "'");
    }
  }
  for (const ParsedOption& o : std::get<ParsedArgs>(parsed).options) {
    if (o.name == "no-plot") a.plot = false;
    else if (o.name == "axis") a.axis = o.value;
    else if (o.name == "out") a.out = o.value;
    else if (o.name == "band") a.band = o.value;
    else if (o.name == "amplitude") a.amplitude = o.value;
    else if (o.name == "bias") a.bias = o.value;
    else if (o.name == "periods") a.periods = o.value;
    else if (o.name == "samples") a.samples = o.value;
    else if (o.name == "seed") a.seed = o.value;
    else if (o.name == "excitation") a.excitation = o.value;
    else if (o.name == "resonance-band") {
      const std::string why = hdtorque::ident::parse_resonance_band(o.value, a.design);
      if (!why.empty()) return usage_error("identify: --resonance-band: " + why);
    }
    else if (o.name == "amplitudes") {
      auto list = parse_amplitudes(o.value);
      if (const auto* why = std::get_if<std::string>(&list)) return usage_error("identify: " + *why);
      a.amplitudes = std::get<std::vector<std::string>>(list);
    }
  }
  if (!a.amplitudes.empty() && !a.amplitude.empty())
    return usage_error("identify: --amplitude and --amplitudes exclude each other");
  return std::nullopt;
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

RunFiles run_files(const std::string& out, const IdentifyArgs& a) {
  RunFiles f;
  f.out = out;
  f.stem = hdtorque::ident::result_stem(out);
  f.png = f.stem + ".png";
  f.json = f.stem + "-report.json";
  if (a.amplitudes.empty()) f.runs.push_back({a.amplitude, f.stem + ".record.csv"});
  for (const std::string& amp : a.amplitudes) f.runs.push_back({amp, f.stem + "-" + amp + ".record.csv"});
  return f;
}

// The `identify start` request line of one run, checked with the daemon's parser; "" after a
// usage error.
std::string start_line(const IdentifyArgs& a, int index, const Run& run, int& code) {
  std::string line = "identify start axis=" + std::to_string(index) + " record=" + run.record;
  if (!run.amplitude.empty()) line += " amplitude_nm=" + run.amplitude;
  if (!a.bias.empty()) line += " bias_nm=" + a.bias;
  if (!a.band.empty()) line += " band=" + a.band;
  if (!a.periods.empty()) line += " periods=" + a.periods;
  if (!a.samples.empty()) line += " samples=" + a.samples;
  if (!a.seed.empty()) line += " seed=" + a.seed;
  if (!a.excitation.empty()) line += " excitation=" + a.excitation;
  line += a.locked ? " mode=locked" : " mode=free";
  for (const std::string* v : {&run.record, &run.amplitude, &a.bias, &a.band, &a.periods, &a.samples, &a.seed, &a.excitation})
    if (v->find_first_of(" \t\n") != std::string::npos) {
      code = usage_error("identify: '" + *v + "' contains a space");
      return {};
    }
  if (auto parsed = parse_request(line); std::holds_alternative<ParseError>(parsed)) {
    code = usage_error(std::get<ParseError>(parsed).message);
    return {};
  }
  return line;
}

// The files this program writes after the run, checked before any torque (the daemon checks the
// record it writes, as its own user, when it takes the start).
bool files_writable(const RunFiles& f, bool plot) {
  for (const std::string* file : {&f.out, &f.json, &f.png}) {
    if (file == &f.png && !plot) continue;
    if (const std::string why = cannot_write(*file); !why.empty()) {
      std::fprintf(stderr, "hdtorquectl: identify: %s cannot be written by this user (uid %u): %s; nothing was started\n",
                   file->c_str(), static_cast<unsigned>(::geteuid()), why.c_str());
      return false;
    }
  }
  return true;
}

// The identification status of axis `index` in the daemon's status json; failed when the answer
// cannot be read; nullopt when the axis is not reported.
Result<std::optional<IdentStatus>> ident_status(const std::string& json, int index) {
  const Result<StatusReport> status = read_status_json(json);
  if (!status) return Failure{status.message()};
  for (const AxisStatus& a : status->axes)
    if (a.index == index) return std::optional<IdentStatus>(a.identification);
  return std::optional<IdentStatus>();
}

// What the progress line says of a run: "settling", "period 2 of 4", "ramping down" or "".
std::string progress_of(const IdentStatus& d) {
  if (d.state == "ramping") return "ramping down";
  if (d.settling) return "settling";
  if (d.state == "idle" || d.state.empty()) return {};
  return "period " + std::to_string(d.period) + " of " + std::to_string(d.periods);
}

// Follows the run until the daemon reports it done (the record is then written): kExitOk, else the
// exit code after the message.
int follow_run(const std::string& socket, int index, const std::string& record, const Context& ctx) {
  std::string last_progress;
  int failures = 0;
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const ClientResponse s = send_request(socket, "status json", ctx.timeout_ms);
    const Result<std::optional<IdentStatus>> read = s.outcome == ClientOutcome::ok
                                                        ? ident_status(s.payload, index)
                                                        : Result<std::optional<IdentStatus>>(Failure{s.message});
    if (!read) {
      if (++failures >= 25) {
        std::fprintf(stderr, "hdtorquectl: identify: the daemon stopped answering: %s\n", read.message().c_str());
        return kExitComm;
      }
      continue;
    }
    failures = 0;
    const std::optional<IdentStatus>& d = *read;
    if (!d || d->record_path != record) {
      std::fprintf(stderr, "hdtorquectl: identify: axis %d no longer reports this run (%s)\n", index,
                   d ? render_ident_text(*d).c_str() : "");
      return kExitRefused;
    }
    const std::string progress = progress_of(*d);
    if (d->state == "aborted") {
      std::fprintf(stderr, "hdtorquectl: identification aborted: %s (partial record %s; the axis holds zero torque "
                   "until 'hdtorquectl fault reset --axis %d')\n",
                   d->stop_reason.empty() ? "unknown" : d->stop_reason.c_str(), record.c_str(), index);
      return kExitRefused;
    }
    if (d->state == "done") {
      if (d->error.empty()) return kExitOk;
      std::fprintf(stderr, "hdtorquectl: identify: the daemon could not write the record: %s%s\n", d->error.c_str(),
                   d->hold ? ", holding zero torque (fault reset resumes)" : "");
      return kExitRefused;
    }
    if (!progress.empty() && progress != last_progress) {
      std::printf("%s\n", progress.c_str());
      std::fflush(stdout);
      last_progress = progress;
    }
  }
}

// What FILE.yaml's proposal is designed for: the axis' torque limit and harmonics in the daemon
// configuration (the file `design` reads: --config, else /etc/hdtorque/hdtorqued.yaml); when that
// cannot be read, the defaults (98 Nm, harmonics 2 and 4), and a line saying so and why.
hdtorque::ident::DesignContext design_context(const IdentifyArgs& a, const Context& ctx) {
  hdtorque::ident::DesignContext d = a.design;
  const Result<AxisDesignTarget> t = axis_design_target(ctx.config_file, a.axis);
  if (!t) {
    std::printf("note: FILE.yaml's proposal is for a %g Nm limit and harmonics 2, 4 (the daemon configuration: %s)\n",
                d.torque_limit_nm, t.message().c_str());
    return d;
  }
  d.torque_limit_nm = t->torque_limit_nm;
  if (!t->harmonics.empty()) d.harmonics = t->harmonics;
  return d;
}

// Fits the model from the record(s), one amplitude set, and writes FILE.yaml, its report, FRF and
// distortion (ident::write_set_files) with the proposal designed for `design`; false after the message.
bool fit_and_write(const RunFiles& f, const hdtorque::ident::DesignContext& design, hdtorque::ident::SetFiles& w) {
  namespace id = hdtorque::ident;
  try {
    std::vector<id::IdentRecord> recs;
    std::vector<std::string> paths;
    for (const Run& run : f.runs) {
      recs.push_back(id::read_record_csv(run.record));
      paths.push_back(run.record);
    }
    const id::IdentSet set = id::identify_set(recs, paths, id::FitOptions{});
    w = id::write_set_files(f.out, set, design);
    std::fputs((set.runs.size() == 1 ? id::summary_text(set.runs[0]) : id::set_summary_text(set)).c_str(), stdout);
    if (set.runs.size() == 1)  // set_summary_text has them already
      for (const auto& warning : id::set_warnings(set)) std::printf("WARNING: %s\n", warning.c_str());
    std::printf("wrote %s, %s", w.yaml.c_str(), w.json.c_str());
    for (const std::string& frf : w.frf) std::printf(", %s", frf.c_str());
    std::printf("%s\n", w.has_distortion ? (", " + w.distortion).c_str() : "");
    if (set.runs.size() > 1)
      std::printf("%s: plant_model is the run at the median amplitude, %g Nm; its proposed controller: section "
                  "is checked on all %zu models\n",
                  w.yaml.c_str(), set.runs[set.nominal].amplitude_nm, set.runs.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hdtorquectl: identify: %s\n", e.what());
    return false;
  }
  return true;
}

// After the fit: what the proposal would change in the axis' configuration (nothing is applied),
// and the Bode plot.
void propose_and_plot(const IdentifyArgs& a, const RunFiles& f, const Context& ctx,
                      const hdtorque::ident::DesignContext& design, const hdtorque::ident::SetFiles& w) {
  std::printf("proposed controller for this axis (from %s; nothing applied):\n", f.out.c_str());
  std::fflush(stdout);
  std::vector<std::string> design_args{"--model", f.out};
  if (!a.axis.empty()) {
    design_args.push_back("--axis");
    design_args.push_back(a.axis);
  }
  if (run_design_command(design_args, ctx.config_file, stdout, stderr) != 0)
    std::fprintf(stderr, "hdtorquectl: identify: the design step could not use the daemon configuration; "
                 "FILE.yaml still holds the model and a proposal for a %g Nm limit\n", design.torque_limit_nm);
  if (a.plot) {
    const hdtorque::ident::PlotOutcome po =
        hdtorque::ident::plot_bode_non_rt(w.frf, w.has_distortion ? w.distortion : std::string(), f.png);
    if (!po.ok)
      std::fprintf(stderr, "hdtorquectl: warning: no plot: %s\n", po.message.c_str());
    else
      std::printf("wrote %s\n", f.png.c_str());
  }
}

int run_abort(const std::string& socket, std::optional<int> index, const Context& ctx) {
  std::string line = "identify abort" + (index ? " axis=" + std::to_string(*index) : std::string());
  const ClientResponse r = send_request(socket, line, ctx.timeout_ms);
  if (r.outcome != ClientOutcome::ok) return report_failure(r, ctx);
  std::printf("%s\n", r.message.c_str());
  return kExitOk;
}

int run_identify(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  const std::optional<std::string> socket = ctx.resolve_socket();
  if (!socket) return kExitUsage;
  IdentifyArgs a;
  if (const std::optional<int> code = parse_identify(words, first + 1, a)) return *code;
  std::optional<int> index;
  if (!a.axis.empty()) {
    const Result<int> found = axis_index(*socket, a.axis, ctx.timeout_ms);
    if (!found) {
      std::fprintf(stderr, "hdtorquectl: identify: %s\n", found.message().c_str());
      return kExitUsage;
    }
    index = *found;
  }
  if (a.abort) return run_abort(*socket, index, ctx);
  if (!index) return usage_error("identify: --axis NAME|N is required");
  if (a.out.empty()) return usage_error("identify: --out FILE.yaml is required");
  const std::optional<std::string> out = absolute_path(a.out);
  if (!out) return usage_error("cannot determine the current directory");
  const RunFiles f = run_files(*out, a);
  // Every run's request is checked before the first torque.
  std::vector<std::string> lines;
  for (const Run& run : f.runs) {
    int code = kExitUsage;
    lines.push_back(start_line(a, *index, run, code));
    if (lines.back().empty()) return code;
  }
  if (!files_writable(f, a.plot)) return kExitRefused;
  for (std::size_t i = 0; i < f.runs.size(); ++i) {
    if (f.runs.size() > 1)
      std::printf("run %zu of %zu: amplitude %s Nm\n", i + 1, f.runs.size(), f.runs[i].amplitude.c_str());
    const ClientResponse r = send_request(*socket, lines[i], ctx.timeout_ms);
    if (r.outcome != ClientOutcome::ok) return report_failure(r, ctx);
    std::printf("%s\n", r.message.c_str());
    std::fflush(stdout);
    if (const int followed = follow_run(*socket, *index, f.runs[i].record, ctx); followed != kExitOk) return followed;
    std::printf("run done, record %s\n", f.runs[i].record.c_str());
  }
  hdtorque::ident::SetFiles w;
  const hdtorque::ident::DesignContext design = design_context(a, ctx);
  if (!fit_and_write(f, design, w)) return kExitRefused;
  propose_and_plot(a, f, ctx, design, w);
  return kExitOk;
}

}  // namespace

const Subcommand kIdentifyCommand = {"identify", R"(  identify --axis AXIS --out FILE.yaml [--amplitude NM | --amplitudes A,B[,C]] [--bias NM]
           [--band LO..HI] [--periods N] [--samples N] [--seed S] [--excitation KIND]
           [--locked|--free] [--no-plot] [--resonance-band LO,HI]
                             measure the axis' own actuator: the daemon plays a multisine (defaults
                             5 Nm peak, 2 Nm bias, 2..250 Hz, 1 settle + 4 periods of 2000 samples =
                             10 s at 1 kHz; --locked: open loop, output locked, the default; --free:
                             through the IMC) and records it to FILE.record.csv; progress is shown
                             until the run ends, then the model is fitted and written to FILE.yaml,
                             with FILE-frf.csv and the Bode plot FILE.png beside it. Nothing is
                             applied to the controller: the result is only a file. --excitation
                             multisine (default), odd_multisine (odd lines only, with unexcited
                             detection lines: the result also reports the nonlinear distortion per
                             band and warns above -30 dB) or chirp. --amplitudes: one run per
                             amplitude (records FILE-A.record.csv), fitted as one set: the spread
                             of the first resonance and DC gain over amplitude (a warning when it is
                             significant), plant_model of the median amplitude, FILE-frf-A.csv per
                             amplitude, a proposal checked on every model; with a warning the
                             proposal has afc.min_notch_q 3. --resonance-band 1,1.2: the AFC gains
                             must also pass with the first resonance scaled across the band (a
                             gear stiffer at its rated torque than where it was measured). A stopped run
                             exits 1 with the reason; the axis then holds zero torque until
                             'fault reset'.
  identify abort [--axis AXIS]
                             stop a running identification (torque ramps to the bias, then to zero).
)", run_identify};

}  // namespace hdtorque::ctl::cli
