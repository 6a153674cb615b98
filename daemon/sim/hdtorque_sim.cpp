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

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_path, controller, out_csv, summary_path;
  sim::Overrides o;
  bool baseline = true, quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) bad(a + " needs a value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("%s\n", version_line("hdtorque-sim").c_str());
      return 0;
    } else if (a == "--scenario") scenario_path = val();
    else if (a == "--controller") controller = val();
    else if (a == "--out") out_csv = val();
    else if (a == "--summary-json") summary_path = val();
    else if (a == "--afc-gain") {
      const double g = to_double(a, val());
      if (g < 0.0) bad("--afc-gain must be >= 0");
      o.afc_gain = g;
    } else if (a == "--harmonics") {
      std::vector<int> hs;
      std::stringstream ss(val());
      std::string item;
      while (std::getline(ss, item, ',')) {
        const long h = to_long(a, item);
        if (h < 1 || h > 64) bad("--harmonics: order " + item + " is outside [1, 64]");
        hs.push_back(static_cast<int>(h));
      }
      if (hs.empty()) bad("--harmonics: empty list");
      o.harmonics = hs;
    } else if (a == "--duration") {
      const double d = to_double(a, val());
      if (!(d > 0.0 && d <= 3600.0)) bad("--duration must be in (0, 3600] s");
      o.duration_s = d;
    } else if (a == "--period") {
      const double p = to_double(a, val());
      if (!(p >= 1e-5 && p <= 0.1)) bad("--period must be in [1e-5, 0.1] s");
      o.period_s = p;
    } else if (a == "--seed") {
      const long s = to_long(a, val());
      if (s < 0) bad("--seed must be >= 0");
      o.seed = static_cast<std::uint64_t>(s);
    } else if (a == "--loop-delay") {
      const long d = to_long(a, val());
      if (d < 0 || d > 20) bad("--loop-delay must be in [0, 20] cycles");
      o.loop_delay_cycles = static_cast<int>(d);
    } else if (a == "--model-delay") o.model_delay_cycles = to_double(a, val());
    else if (a == "--phase-advance") o.phase_advance = to_onoff(a, val());
    else if (a == "--predict-angle") o.predict_angle = to_onoff(a, val());
    else if (a == "--adaptive-phase") o.adaptive_phase = to_onoff(a, val());
    else if (a == "--guard") o.guard = to_onoff(a, val());
    else if (a == "--wc") o.wc_rad_s = to_double(a, val());
    else if (a == "--imc") {
      const std::string v = val();
      if (v == "standard") o.imc_design = control::ImcDesign::standard;
      else if (v == "input_disturbance") o.imc_design = control::ImcDesign::input_disturbance;
      else bad("--imc must be standard or input_disturbance, got '" + v + "'");
    } else if (a == "--imc-order") {
      const long n = to_long(a, val());
      if (n < 1 || n > 12) bad("--imc-order must be in [1, 12]");
      o.imc_order = static_cast<int>(n);
    }
    else if (a == "--dob-cutoff") o.dob_cutoff_hz = to_double(a, val());
    else if (a == "--preview") {
      const std::string v = val();
      if (v == "off") o.preview = control::PreviewMode::off;
      else if (v == "auto") o.preview = control::PreviewMode::automatic;
      else {
        const double n = to_double(a, v);
        if (!(n >= 0.0 && n <= control::kMaxPreviewCycles)) bad("--preview must be off, auto or cycles in [0, 200]");
        o.preview = n > 0.0 ? control::PreviewMode::cycles : control::PreviewMode::off;
        o.preview_cycles = n;
      }
    }
    else if (a == "--resonance-scale") o.plant_params.emplace_back("resonance_scale.0", to_double(a, val()));
    else if (a == "--damping-scale") o.plant_params.emplace_back("damping_scale.0", to_double(a, val()));
    else if (a == "--plant-set") {
      const std::string kv = val();
      const auto eq = kv.find('=');
      if (eq == std::string::npos) bad("--plant-set expects NAME=VALUE, got '" + kv + "'");
      o.plant_params.emplace_back(kv.substr(0, eq), to_double(a, kv.substr(eq + 1)));
    } else if (a == "--no-baseline") baseline = false;
    else if (a == "--quiet") quiet = true;
    else {
      usage(stderr);
      bad("unknown option '" + a + "'");
    }
  }
  if (scenario_path.empty()) {
    usage(stderr);
    bad("--scenario is required");
  }
  if (controller.empty()) controller = "dob_afc";
  control::AfcMode mode{};
  if (controller == "open_loop") {
    o.open_loop = true;
    mode = control::AfcMode::off;
  } else if (!control::parse_afc_mode(controller, mode)) {
    bad("--controller must be imc, conventional_afc, dob_afc or open_loop, got '" + controller + "'");
  }
  o.mode = mode;
  g_tty = isatty(STDERR_FILENO) != 0 && !quiet;

  sim::Scenario sc;
  try {
    sc = sim::apply(sim::load_scenario(scenario_path), o);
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

  std::vector<int> orders;
  for (const auto& h : sc.controller.afc.harmonics) orders.push_back(h.order);
  try {
    const sim::RunResult res = sim::run(sc, progress);
    sim::RunResult base;
    const bool have_base = baseline && mode != control::AfcMode::off;
    if (have_base) {
      sim::Scenario b = sc;
      b.controller.afc.mode = control::AfcMode::off;
      base = sim::run(b, progress);
    } else {
      base = res;
    }
    const sim::Summary sum = sim::summarise(res, base, orders);
    if (!out_csv.empty()) sim::write_csv(res.trace, out_csv);
    if (!summary_path.empty()) {
      std::FILE* f = std::fopen(summary_path.c_str(), "w");
      if (!f) {
        std::fprintf(stderr, "hdtorque-sim: cannot write %s: %s\n", summary_path.c_str(), std::strerror(errno));
        return 1;
      }
      const std::string js = sim::summary_json(sc, controller, sum, have_base);
      std::fputs(js.c_str(), f);
      std::fclose(f);
    }
    if (!quiet) {
      std::fprintf(stderr, "%s, %s, T = %.4g ms, loop delay %d, %.3g s, %.2f motor rev\n", scenario_path.c_str(),
                   controller.c_str(), sc.period_s * 1e3, sc.loop_delay_cycles, sc.duration_s, res.stats.revolutions);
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
      std::fprintf(stderr, "  max |u| = %.2f Nm, saturated %llu cycles, guard events %u, final speed %.2f rps\n",
                   res.stats.max_abs_u_nm, static_cast<unsigned long long>(res.stats.saturated_steps),
                   res.stats.guard_events, res.stats.final_omega_rps);
      for (std::size_t i = 0; i < res.stats.guard_events_per_harmonic.size(); ++i)
        if (res.stats.guard_events_per_harmonic[i] > 0 && i < res.trace.harmonic_orders.size() &&
            i < res.stats.guard_reasons.size())
          std::fprintf(stderr, "  guard: harmonic %d frozen %u times, last by %s\n", res.trace.harmonic_orders[i],
                       res.stats.guard_events_per_harmonic[i], control::to_string(res.stats.guard_reasons[i]));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hdtorque-sim: %s\n", e.what());
    return 1;
  }
  return 0;
}
