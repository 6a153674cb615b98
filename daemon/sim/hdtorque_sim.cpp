// hdtorque-sim: closed-loop simulation of the torque controller on the simulated actuator, without
// a bus, in the CAN cycle order (see daemon/sim/sim.h). Deterministic for a seed.
//
// Exit codes: 0 ok, 1 run-time failure (cannot write output), 2 bad input (options, scenario).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>

#include "common/config_node.h"
#include "common/version.h"
#include "daemon/sim/sim.h"

namespace {

using namespace hdtorque;

void usage(std::FILE* f) {
  std::fprintf(f,
               "usage: hdtorque-sim --scenario FILE --controller imc|conventional_afc|dob_afc|open_loop [options]\n"
               "  --out FILE.csv            telemetry (one row per cycle)\n"
               "  --summary-json FILE       summary: ripple per harmonic before/after, convergence, max |u|\n"
               "  --afc-gain G              adaptation gain of every harmonic (1/s)\n"
               "  --harmonics 2,4           harmonics of the motor angle to cancel\n"
               "  --duration S  --period S  --seed N\n"
               "  --loop-delay N            bus delay in cycles (plant and controller)\n"
               "  --model-delay D           internal-model/DOB delay in cycles (default loop delay + 0.5)\n"
               "  --phase-advance on|off    speed-scheduled phase advance of the AFC\n"
               "  --predict-angle on|off    generate the feedforward at the angle where it acts\n"
               "  --guard on|off            AFC divergence guard\n"
               "  --adaptive-phase on|off   experimental: learn the AFC loop phase per harmonic\n"
               "  --wc RAD_S                IMC bandwidth    --dob-cutoff HZ   Q_do cut-off\n"
               "  --imc standard|input_disturbance   IMC filter design (--imc-order N)\n"
               "  --preview off|auto|N      reference preview: the IMC follows r(k + n) (reference.preview)\n"
               "  --resonance-scale X       plant's first resonance scaled (mismatch; also --damping-scale)\n"
               "  --plant-set NAME=VALUE    any plant parameter (repeatable)\n"
               "  --initial-speed RPS       the motor's speed at t = 0 (plant.load.initial_speed_rps)\n"
               "  --gravity NM              the load's gravity torque, and the amplitude of a gravity reference\n"
               "  --switch-on-rev N         AFC off until motor revolution N, then on (the IMC-only run never)\n"
               "  --no-baseline             skip the IMC-only comparison run\n"
               "  --quiet                   no summary on stderr\n"
               "  --version                 the version and the git revision of the build\n"
               "\n"
               "EXAMPLES\n"
               "  hdtorque-sim --scenario config/scenarios/quasi_constant.yaml --controller dob_afc \\\n"
               "      --out /tmp/dob.csv --summary-json /tmp/dob.json\n"
               "  hdtorque-sim --scenario config/scenarios/quasi_constant.yaml --controller imc --resonance-scale 0.7\n");
}

[[noreturn]] void bad(const std::string& msg) {
  std::fprintf(stderr, "hdtorque-sim: %s\n", msg.c_str());
  std::exit(2);
}

double to_double(const std::string& opt, const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(d)) bad(opt + ": expected a number, got '" + v + "'");
  return d;
}

long to_long(const std::string& opt, const std::string& v) {
  char* end = nullptr;
  const long d = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0') bad(opt + ": expected an integer, got '" + v + "'");
  return d;
}

bool to_onoff(const std::string& opt, const std::string& v) {
  if (v == "on" || v == "true" || v == "1") return true;
  if (v == "off" || v == "false" || v == "0") return false;
  bad(opt + ": expected on or off, got '" + v + "'");
}

bool g_tty = false;
void progress(double f) {
  if (!g_tty) return;
  std::fprintf(stderr, "\r  %3d %%", static_cast<int>(f * 100.0));
  if (f >= 1.0) std::fprintf(stderr, "\r       \r");
  std::fflush(stderr);
}

// The command line, parsed.
struct SimArgs {
  std::string scenario_path, controller, out_csv, summary_path;
  sim::Overrides o;
  bool baseline = true, quiet = false;
  control::AfcMode mode{};  // of --controller
};

// An option's handler returns kGoOn to go on parsing, or the exit code (bad() exits with 2).
constexpr int kGoOn = -1;

struct OptionSpec {
  const char* name;
  bool takes_value;
  int (*apply)(SimArgs& s, const std::string& a, const std::string& v);
};

int set_harmonics(SimArgs& s, const std::string& a, const std::string& v) {
  std::vector<int> hs;
  std::stringstream ss(v);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const long h = to_long(a, item);
    if (h < 1 || h > 64) bad("--harmonics: order " + item + " is outside [1, 64]");
    hs.push_back(static_cast<int>(h));
  }
  if (hs.empty()) bad("--harmonics: empty list");
  s.o.harmonics = hs;
  return kGoOn;
}

int set_preview(SimArgs& s, const std::string& a, const std::string& v) {
  sim::Overrides& o = s.o;
  if (v == "off") o.preview = control::PreviewMode::off;
  else if (v == "auto") o.preview = control::PreviewMode::automatic;
  else {
    const double n = to_double(a, v);
    if (!(n >= 0.0 && n <= control::kMaxPreviewCycles)) bad("--preview must be off, auto or cycles in [0, 200]");
    o.preview = n > 0.0 ? control::PreviewMode::cycles : control::PreviewMode::off;
    o.preview_cycles = n;
  }
  return kGoOn;
}

// The options (a table).
const OptionSpec kOptions[] = {
    {"--help", false, [](SimArgs&, const std::string&, const std::string&) { usage(stdout); return 0; }},
    {"-h", false, [](SimArgs&, const std::string&, const std::string&) { usage(stdout); return 0; }},
    {"--version", false,
     [](SimArgs&, const std::string&, const std::string&) {
       std::printf("%s\n", version_line("hdtorque-sim").c_str());
       return 0;
     }},
    {"--scenario", true, [](SimArgs& s, const std::string&, const std::string& v) { s.scenario_path = v; return kGoOn; }},
    {"--controller", true, [](SimArgs& s, const std::string&, const std::string& v) { s.controller = v; return kGoOn; }},
    {"--out", true, [](SimArgs& s, const std::string&, const std::string& v) { s.out_csv = v; return kGoOn; }},
    {"--summary-json", true,
     [](SimArgs& s, const std::string&, const std::string& v) { s.summary_path = v; return kGoOn; }},
    {"--afc-gain", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const double g = to_double(a, v);
       if (g < 0.0) bad("--afc-gain must be >= 0");
       s.o.afc_gain = g;
       return kGoOn;
     }},
    {"--harmonics", true, set_harmonics},
    {"--duration", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const double d = to_double(a, v);
       if (!(d > 0.0 && d <= 3600.0)) bad("--duration must be in (0, 3600] s");
       s.o.duration_s = d;
       return kGoOn;
     }},
    {"--period", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const double p = to_double(a, v);
       if (!(p >= 1e-5 && p <= 0.1)) bad("--period must be in [1e-5, 0.1] s");
       s.o.period_s = p;
       return kGoOn;
     }},
    {"--seed", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const long sd = to_long(a, v);
       if (sd < 0) bad("--seed must be >= 0");
       s.o.seed = static_cast<std::uint64_t>(sd);
       return kGoOn;
     }},
    {"--loop-delay", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const long d = to_long(a, v);
       if (d < 0 || d > 20) bad("--loop-delay must be in [0, 20] cycles");
       s.o.loop_delay_cycles = static_cast<int>(d);
       return kGoOn;
     }},
    {"--model-delay", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.model_delay_cycles = to_double(a, v); return kGoOn; }},
    {"--phase-advance", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.phase_advance = to_onoff(a, v); return kGoOn; }},
    {"--predict-angle", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.predict_angle = to_onoff(a, v); return kGoOn; }},
    {"--adaptive-phase", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.adaptive_phase = to_onoff(a, v); return kGoOn; }},
    {"--guard", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.guard = to_onoff(a, v); return kGoOn; }},
    {"--wc", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.wc_rad_s = to_double(a, v); return kGoOn; }},
    {"--imc", true,
     [](SimArgs& s, const std::string&, const std::string& v) {
       if (v == "standard") s.o.imc_design = control::ImcDesign::standard;
       else if (v == "input_disturbance") s.o.imc_design = control::ImcDesign::input_disturbance;
       else bad("--imc must be standard or input_disturbance, got '" + v + "'");
       return kGoOn;
     }},
    {"--imc-order", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const long n = to_long(a, v);
       if (n < 1 || n > 12) bad("--imc-order must be in [1, 12]");
       s.o.imc_order = static_cast<int>(n);
       return kGoOn;
     }},
    {"--dob-cutoff", true,
     [](SimArgs& s, const std::string& a, const std::string& v) { s.o.dob_cutoff_hz = to_double(a, v); return kGoOn; }},
    {"--preview", true, set_preview},
    {"--resonance-scale", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       s.o.plant_params.emplace_back("resonance_scale.0", to_double(a, v));
       return kGoOn;
     }},
    {"--damping-scale", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       s.o.plant_params.emplace_back("damping_scale.0", to_double(a, v));
       return kGoOn;
     }},
    {"--plant-set", true,
     [](SimArgs& s, const std::string& a, const std::string& kv) {
       const auto eq = kv.find('=');
       if (eq == std::string::npos) bad("--plant-set expects NAME=VALUE, got '" + kv + "'");
       s.o.plant_params.emplace_back(kv.substr(0, eq), to_double(a, kv.substr(eq + 1)));
       return kGoOn;
     }},
    {"--initial-speed", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const double r = to_double(a, v);
       if (std::abs(r) > 1000.0) bad("--initial-speed must be within +-1000 rps");
       s.o.initial_speed_rps = r;
       return kGoOn;
     }},
    {"--gravity", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const double g = to_double(a, v);
       if (g < 0.0 || g > 1e4) bad("--gravity must be in [0, 10000] Nm");
       s.o.gravity_nm = g;
       return kGoOn;
     }},
    {"--switch-on-rev", true,
     [](SimArgs& s, const std::string& a, const std::string& v) {
       const double n = to_double(a, v);
       if (!(n > 0.0 && n <= 1e6)) bad("--switch-on-rev must be in (0, 1e6] revolutions");
       s.o.switch_on_revolution = n;
       return kGoOn;
     }},
    {"--no-baseline", false, [](SimArgs& s, const std::string&, const std::string&) { s.baseline = false; return kGoOn; }},
    {"--quiet", false, [](SimArgs& s, const std::string&, const std::string&) { s.quiet = true; return kGoOn; }},
};

// Parses the command line into s (bad() exits with 2); kGoOn, or the exit code of --help/--version.
int parse_args(int argc, char** argv, SimArgs& s) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const OptionSpec* spec = nullptr;
    for (const auto& k : kOptions)
      if (a == k.name) spec = &k;
    if (spec == nullptr) {
      usage(stderr);
      bad("unknown option '" + a + "'");
    }
    std::string v;
    if (spec->takes_value) {
      if (i + 1 >= argc) bad(a + " needs a value");
      v = argv[++i];
    }
    const int rc = spec->apply(s, a, v);
    if (rc != kGoOn) return rc;
  }
  if (s.scenario_path.empty()) {
    usage(stderr);
    bad("--scenario is required");
  }
  if (s.controller.empty()) s.controller = "dob_afc";
  control::AfcMode mode{};
  if (s.controller == "open_loop") {
    s.o.open_loop = true;
    mode = control::AfcMode::off;
  } else if (!control::parse_afc_mode(s.controller, mode)) {
    bad("--controller must be imc, conventional_afc, dob_afc or open_loop, got '" + s.controller + "'");
  }
  s.o.mode = mode;
  s.mode = mode;
  return kGoOn;
}

// The scenario file with the command line's overrides applied and the controller designed.
int load(const SimArgs& s, sim::Scenario& sc) {
  try {
    sc = sim::apply(sim::load_scenario(s.scenario_path), s.o);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const control::DesignError& e) {
    std::fprintf(stderr, "hdtorque-sim: %s: %s\n", e.field().c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hdtorque-sim: %s\n", e.what());
    return 2;
  }
  return kGoOn;
}

// The summary on stderr: per harmonic before/after, then the run's extremes and guard events.
void print_summary(const SimArgs& s, const sim::Scenario& sc, const sim::RunResult& res, const sim::Summary& sum,
                   bool have_base) {
  const control::AfcMode mode = s.mode;
  std::fprintf(stderr, "%s, %s, T = %.4g ms, loop delay %d, %.3g s, %.2f motor rev\n", s.scenario_path.c_str(),
               s.controller.c_str(), sc.period_s * 1e3, sc.loop_delay_cycles, sc.duration_s, res.stats.revolutions);
  std::fprintf(stderr, "  harmonic  gain    before[Nm]  after[Nm]  reduction[dB]  converged[rev]  (true torque: dB, rev)\n");
  for (std::size_t hi = 0; hi < sum.harmonics.size(); ++hi) {
    const auto& h = sum.harmonics[hi];
    const auto& ht = sum.harmonics_true[hi];
    double g = 0.0;
    for (const auto& hc : sc.controller.afc.harmonics)
      if (hc.order == h.harmonic) g = mode == control::AfcMode::conventional ? hc.gain_conventional : hc.gain_dob;
    if (have_base)
      std::fprintf(stderr, "  %8d  %6.4g  %10.4f  %9.4f  %13.1f  %14s  (%.1f, %s)\n", h.harmonic, g, h.baseline_nm,
                   h.with_afc_nm, h.reduction_db,
                   std::isfinite(h.convergence_rev) ? std::to_string(h.convergence_rev).substr(0, 5).c_str() : "never",
                   ht.reduction_db,
                   std::isfinite(ht.convergence_rev) ? std::to_string(ht.convergence_rev).substr(0, 5).c_str() : "never");
    else
      std::fprintf(stderr, "  %8d  %6s  %10s  %9.4f\n", h.harmonic, "-", "-", h.with_afc_nm);
  }
  // The last quarter in one fit (sim::Summary::steady): noise averaged down, the rest's rms beside it.
  if (have_base) {
    std::fprintf(stderr, "  steady state, one fit over the last %.1f rev:", sum.steady.revolutions);
    for (std::size_t hi = 0; hi < sum.steady.orders.size(); ++hi)
      std::fprintf(stderr, "  h%d %.4f -> %.4f Nm (%.1f dB, true torque %.1f dB)", sum.steady.orders[hi],
                   sum.steady_baseline.amplitude_nm[hi], sum.steady.amplitude_nm[hi],
                   20.0 * std::log10(sum.steady.amplitude_nm[hi] / sum.steady_baseline.amplitude_nm[hi]),
                   20.0 * std::log10(sum.steady_true.amplitude_nm[hi] / sum.steady_true_baseline.amplitude_nm[hi]));
    std::fprintf(stderr, "\n  rest (not locked to the angle) rms: %.4f -> %.4f Nm (true torque %.4f -> %.4f Nm)\n",
                 sum.steady_baseline.rest_rms_nm, sum.steady.rest_rms_nm, sum.steady_true_baseline.rest_rms_nm,
                 sum.steady_true.rest_rms_nm);
  }
  std::fprintf(stderr, "  max |u| = %.2f Nm, saturated %llu cycles, guard events %u, final speed %.2f rps\n",
               res.stats.max_abs_u_nm, static_cast<unsigned long long>(res.stats.saturated_steps),
               res.stats.guard_events, res.stats.final_omega_rps);
  for (std::size_t i = 0; i < res.stats.guard_events_per_harmonic.size(); ++i)
    if (res.stats.guard_events_per_harmonic[i] > 0 && i < res.trace.harmonic_orders.size() &&
        i < res.stats.guard_reasons.size())
      std::fprintf(stderr, "  guard: harmonic %d frozen %u times, last by %s\n", res.trace.harmonic_orders[i],
                   res.stats.guard_events_per_harmonic[i], control::to_string(res.stats.guard_reasons[i]));
}

// The run (and the IMC-only baseline), the CSV and JSON outputs and the summary: the exit code.
int run(const SimArgs& s, const sim::Scenario& sc) {
  const control::AfcMode mode = s.mode;
  std::vector<int> orders;
  for (const auto& h : sc.controller.afc.harmonics) orders.push_back(h.order);
  try {
    const sim::RunResult res = sim::run(sc, progress);
    sim::RunResult base;
    const bool have_base = s.baseline && mode != control::AfcMode::off;
    if (have_base) {
      sim::Scenario b = sc;
      b.controller.afc.mode = control::AfcMode::off;
      b.controller.afc.switch_on_revolution = 0.0;  // IMC alone for the whole run
      base = sim::run(b, progress);
    } else {
      base = res;
    }
    const sim::Summary sum = sim::summarise(res, base, orders);
    if (!s.out_csv.empty()) sim::write_csv(res.trace, s.out_csv);
    if (!s.summary_path.empty()) {
      std::FILE* f = std::fopen(s.summary_path.c_str(), "w");
      if (!f) {
        std::fprintf(stderr, "hdtorque-sim: cannot write %s: %s\n", s.summary_path.c_str(), std::strerror(errno));
        return 1;
      }
      const std::string js = sim::summary_json(sc, s.controller, sum, have_base);
      std::fputs(js.c_str(), f);
      std::fclose(f);
    }
    if (!s.quiet) print_summary(s, sc, res, sum, have_base);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hdtorque-sim: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  SimArgs args;
  int rc = parse_args(argc, argv, args);
  if (rc != kGoOn) return rc;
  g_tty = isatty(STDERR_FILENO) != 0 && !args.quiet;
  sim::Scenario sc;
  rc = load(args, sc);
  if (rc != kGoOn) return rc;
  return run(args, sc);
}
