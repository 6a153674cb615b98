// hdtorque-ident: identifies the actuator's continuous plant model from a recorded periodic
// excitation (see daemon/ident/*.h and docs/identification.md).
//
//   hdtorque-ident --from-csv RECORD.csv [--from-csv RECORD2.csv ...] --out FILE.yaml [--num-order M]
//                  [--den-order N] [--plot FILE.png | --no-plot] [--torque-limit NM] [--harmonics 2,4]
//                  [--no-design] [--max-distortion-db DB] [--resonance-band LO,HI]
//
// Several records (the same axis at 2 or 3 amplitudes) make an amplitude set (ident_report.h
// identify_set): FILE.yaml then holds the median amplitude's model, every run's distortion, the
// spread of the first resonance and DC gain, and a design checked on every model.
// Writes FILE.yaml (plant_model + fit report), FILE-report.json (the same report as JSON),
// FILE-frf.csv (measured and fitted response per line; with several records FILE-frf-A.csv per
// amplitude A), FILE-distortion.csv for odd_multisine records
// and, unless --no-plot, a Bode plot (default FILE-bode.png) drawn by tools/plot_bode.py with
// /usr/bin/python3; a missing Python or matplotlib is a warning. Exit: 0 ok, 1 I/O failure,
// 2 bad arguments, bad record or data unusable for a fit (the message names the problem).
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "common/version.h"
#include "daemon/ident/bode_plot.h"
#include "daemon/ident/ident_report.h"

extern char** environ;

namespace {

using namespace hdtorque::ident;

void usage(std::ostream& o) {
  o << "usage: hdtorque-ident --from-csv RECORD.csv [--from-csv RECORD2.csv ...] --out FILE.yaml [--num-order M]\n"
       "                      [--den-order N] [--plot FILE.png | --no-plot] [--torque-limit NM] [--harmonics 2,4]\n"
       "                      [--no-design] [--max-distortion-db DB] [--resonance-band LO,HI]\n"
       "       hdtorque-ident --version | --help\n"
       "  Fits a plant model to the record of an identification run (hdtorquectl identify) offline.\n"
       "  FILE.yaml: plant_model, the fit report and a proposed controller: section designed for\n"
       "  --torque-limit (default 98 Nm) and --harmonics (default 2,4); --no-design leaves it out.\n"
       "  FILE-frf.csv: the measured response per line; the Bode plot (default FILE-bode.png) needs\n"
       "  python3 with numpy and matplotlib. Records of the same axis at 2 or 3 amplitudes (repeat\n"
       "  --from-csv): the model of the median amplitude, the spread of the first resonance and DC gain\n"
       "  over amplitude, and a design checked on every model. odd_multisine records: the distortion per\n"
       "  band; a band above --max-distortion-db (default -30 dB re. the output) gets a warning, and a\n"
       "  result with a warning gets afc.min_notch_q 3 in its proposal. --resonance-band LO,HI: the AFC\n"
       "  gains must also pass the check with the first resonance scaled from LO to HI (e.g. 1,1.2 for a\n"
       "  gear that is stiffer at its rated torque than at the identification's torque).\n"
       "  FILE-report.json: the report as JSON.\n"
       "\n"
       "EXAMPLES\n"
       "  hdtorque-ident --from-csv /var/lib/hdtorque/joint1.record.csv --out joint1-refit.yaml\n"
       "  hdtorque-ident --from-csv joint1.record.csv --out joint1.yaml --den-order 6 --torque-limit 60\n";
}

bool parse_int(const char* s, int lo, int hi, int& out) {
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0' || v < lo || v > hi) return false;
  out = static_cast<int>(v);
  return true;
}

// The command line, parsed.
struct IdentArgs {
  std::vector<std::string> ins;
  std::string out, plot;
  bool no_plot = false;
  FitOptions fo;
  DesignContext design;
};

// An option's handler returns kGoOn to go on parsing, or the exit code.
constexpr int kGoOn = -1;

int set_max_distortion(IdentArgs& o, const char* v) {
  char* end = nullptr;
  o.design.max_distortion_db = std::strtod(v, &end);
  if (*v == '\0' || *end != '\0' || !std::isfinite(o.design.max_distortion_db) || o.design.max_distortion_db > 40.0 ||
      o.design.max_distortion_db < -200.0) {
    std::cerr << "hdtorque-ident: --max-distortion-db: '" << v << "' is not a level in [-200, 40] dB\n";
    return 2;
  }
  return kGoOn;
}

int set_resonance_band(IdentArgs& o, const char* v) {
  const std::string why = hdtorque::ident::parse_resonance_band(v, o.design);
  if (why.empty()) return kGoOn;
  std::cerr << "hdtorque-ident: --resonance-band: " << why << "\n";
  return 2;
}

int set_torque_limit(IdentArgs& o, const char* v) {
  char* end = nullptr;
  o.design.torque_limit_nm = std::strtod(v, &end);
  if (*v == '\0' || *end != '\0' || !(o.design.torque_limit_nm > 0.0) || !std::isfinite(o.design.torque_limit_nm)) {
    std::cerr << "hdtorque-ident: --torque-limit: '" << v << "' is not a positive number of Nm\n";
    return 2;
  }
  return kGoOn;
}

int set_harmonics(IdentArgs& o, const char* value) {
  const std::string v = value;
  o.design.harmonics.clear();
  std::size_t p = 0;
  while (p <= v.size()) {
    const std::size_t c = std::min(v.find(',', p), v.size());
    int h = 0;
    if (!parse_int(v.substr(p, c - p).c_str(), 1, 64, h)) {
      std::cerr << "hdtorque-ident: --harmonics: '" << v << "' is not a comma-separated list of orders 1..64\n";
      return 2;
    }
    o.design.harmonics.push_back(h);
    p = c + 1;
  }
  return kGoOn;
}

int set_num_order(IdentArgs& o, const char* v) {
  if (!parse_int(v, 0, 8, o.fo.num_order)) {
    std::cerr << "hdtorque-ident: --num-order: '" << v << "' is not an integer in [0, 8]\n";
    return 2;
  }
  return kGoOn;
}

int set_den_order(IdentArgs& o, const char* v) {
  if (!parse_int(v, 1, 8, o.fo.den_order)) {
    std::cerr << "hdtorque-ident: --den-order: '" << v << "' is not an integer in [1, 8]\n";
    return 2;
  }
  return kGoOn;
}

int print_help(IdentArgs&, const char*) {
  usage(std::cout);
  return 0;
}

int print_version(IdentArgs&, const char*) {
  std::cout << hdtorque::version_line("hdtorque-ident") << "\n";
  return 0;
}

struct OptionSpec {
  const char* name;
  bool takes_value;
  int (*apply)(IdentArgs&, const char* value);
};

// The options (a table).
const OptionSpec kOptions[] = {
    {"--from-csv", true, [](IdentArgs& o, const char* v) { o.ins.push_back(v); return kGoOn; }},
    {"--max-distortion-db", true, set_max_distortion},
    {"--resonance-band", true, set_resonance_band},
    {"--out", true, [](IdentArgs& o, const char* v) { o.out = v; return kGoOn; }},
    {"--plot", true, [](IdentArgs& o, const char* v) { o.plot = v; return kGoOn; }},
    {"--no-plot", false, [](IdentArgs& o, const char*) { o.no_plot = true; return kGoOn; }},
    {"--no-design", false, [](IdentArgs& o, const char*) { o.design.enabled = false; return kGoOn; }},
    {"--torque-limit", true, set_torque_limit},
    {"--harmonics", true, set_harmonics},
    {"--num-order", true, set_num_order},
    {"--den-order", true, set_den_order},
    {"-h", false, print_help},
    {"--help", false, print_help},
    {"--version", false, print_version},
};

// Parses the command line into o and checks it; kGoOn, or the exit code.
int parse_args(int argc, char** argv, IdentArgs& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const OptionSpec* spec = nullptr;
    for (const auto& s : kOptions)
      if (a == s.name) spec = &s;
    if (spec == nullptr) {
      std::cerr << "hdtorque-ident: unknown argument '" << a << "'\n";
      usage(std::cerr);
      return 2;
    }
    const char* v = nullptr;
    if (spec->takes_value) {
      if (i + 1 >= argc) {
        std::cerr << "hdtorque-ident: " << spec->name << " needs a value\n";
        usage(std::cerr);
        return 2;
      }
      v = argv[++i];
    }
    const int rc = spec->apply(o, v);
    if (rc != kGoOn) return rc;
  }
  if (o.ins.empty() || o.out.empty()) {
    std::cerr << "hdtorque-ident: --from-csv and --out are required\n";
    usage(std::cerr);
    return 2;
  }
  if (o.ins.size() > 8) {
    std::cerr << "hdtorque-ident: --from-csv given " << o.ins.size() << " times; an amplitude set has at most 8 records\n";
    return 2;
  }
  if (o.no_plot && !o.plot.empty()) {
    std::cerr << "hdtorque-ident: --plot and --no-plot exclude each other\n";
    return 2;
  }
  return kGoOn;
}

// Reads the records, fits, writes the results and draws the plot: the exit code.
int run(IdentArgs& o) {
  for (const auto& in : o.ins)
    if (!std::ifstream(in)) {
      std::cerr << "hdtorque-ident: " << in << ": cannot open: " << std::strerror(errno) << "\n";
      return 1;
    }
  IdentSet set;
  try {
    std::vector<IdentRecord> recs;
    for (const auto& in : o.ins) recs.push_back(read_record_csv(in));
    set = identify_set(recs, o.ins, o.fo);
  } catch (const IdentError& e) {
    std::cerr << "hdtorque-ident: " << e.what() << "\n";
    return 2;
  }
  SetFiles w;
  try {
    w = write_set_files(o.out, set, o.design);
  } catch (const IdentError& e) {
    std::cerr << "hdtorque-ident: " << e.what() << "\n";
    return 1;
  }
  std::cout << set_summary_text(set, o.design);
  std::cout << "wrote " << o.out << ", " << w.json;
  for (const auto& f : w.frf) std::cout << ", " << f;
  if (w.has_distortion) std::cout << ", " << w.distortion;
  std::cout << "\n";
  if (!o.no_plot) {
    if (o.plot.empty()) o.plot = result_stem(o.out) + "-bode.png";
    const PlotOutcome p = plot_bode_non_rt(w.frf, w.has_distortion ? w.distortion : std::string(), o.plot);
    if (!p.ok) std::cerr << "hdtorque-ident: warning: no plot: " << p.message << "\n";
    else std::cout << "wrote " << o.plot << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  IdentArgs args;
  const int rc = parse_args(argc, argv, args);
  if (rc != kGoOn) return rc;
  return run(args);
}
