// hdtorque-ident: identifies the actuator's continuous plant model from a recorded periodic
// excitation (see daemon/ident/*.h and docs/identification.md).
//
//   hdtorque-ident --from-csv RECORD.csv [--from-csv RECORD2.csv ...] --out FILE.yaml [--num-order M]
//                  [--den-order N] [--plot FILE.png | --no-plot] [--torque-limit NM] [--harmonics 2,4]
//                  [--no-design] [--max-distortion-db DB]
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
#include <filesystem>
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
       "                      [--no-design] [--max-distortion-db DB]\n"
       "       hdtorque-ident --version | --help\n"
       "  Fits a plant model to the record of an identification run (hdtorquectl identify) offline.\n"
       "  FILE.yaml: plant_model, the fit report and a proposed controller: section designed for\n"
       "  --torque-limit (default 98 Nm) and --harmonics (default 2,4); --no-design leaves it out.\n"
       "  FILE-frf.csv: the measured response per line; the Bode plot (default FILE-bode.png) needs\n"
       "  python3 with numpy and matplotlib. Records of the same axis at 2 or 3 amplitudes (repeat\n"
       "  --from-csv): the model of the median amplitude, the spread of the first resonance and DC gain\n"
       "  over amplitude, and a design checked on every model. odd_multisine records: the distortion per\n"
       "  band; a band above --max-distortion-db (default -30 dB re. the output) gets a warning.\n"
       "  FILE-report.json: the report as JSON.\n"
       "\n"
       "EXAMPLES\n"
       "  hdtorque-ident --from-csv /var/lib/hdtorque/joint1.record.csv --out joint1-refit.yaml\n"
       "  hdtorque-ident --from-csv joint1.record.csv --out joint1.yaml --den-order 6 --torque-limit 60\n";
}

std::string stem_of(const std::string& out) {
  const std::filesystem::path p(out);
  return (p.parent_path() / p.stem()).string();
}

bool parse_int(const char* s, int lo, int hi, int& out) {
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0' || v < lo || v > hi) return false;
  out = static_cast<int>(v);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> ins;
  std::string out, plot;
  bool no_plot = false;
  FitOptions fo;
  DesignContext design;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> const char* {
      if (i + 1 >= argc) {
        std::cerr << "hdtorque-ident: " << name << " needs a value\n";
        usage(std::cerr);
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--from-csv") ins.push_back(value("--from-csv"));
    else if (a == "--max-distortion-db") {
      const char* v = value("--max-distortion-db");
      char* end = nullptr;
      design.max_distortion_db = std::strtod(v, &end);
      if (*v == '\0' || *end != '\0' || !std::isfinite(design.max_distortion_db) || design.max_distortion_db > 40.0 ||
          design.max_distortion_db < -200.0) {
        std::cerr << "hdtorque-ident: --max-distortion-db: '" << v << "' is not a level in [-200, 40] dB\n";
        return 2;
      }
    }
    else if (a == "--out") out = value("--out");
    else if (a == "--plot") plot = value("--plot");
    else if (a == "--no-plot") no_plot = true;
    else if (a == "--no-design") design.enabled = false;
    else if (a == "--torque-limit") {
      const char* v = value("--torque-limit");
      char* end = nullptr;
      design.torque_limit_nm = std::strtod(v, &end);
      if (*v == '\0' || *end != '\0' || !(design.torque_limit_nm > 0.0) || !std::isfinite(design.torque_limit_nm)) {
        std::cerr << "hdtorque-ident: --torque-limit: '" << v << "' is not a positive number of Nm\n";
        return 2;
      }
    } else if (a == "--harmonics") {
      const std::string v = value("--harmonics");
      design.harmonics.clear();
      std::size_t p = 0;
      while (p <= v.size()) {
        const std::size_t c = std::min(v.find(',', p), v.size());
        int h = 0;
        if (!parse_int(v.substr(p, c - p).c_str(), 1, 64, h)) {
          std::cerr << "hdtorque-ident: --harmonics: '" << v << "' is not a comma-separated list of orders 1..64\n";
          return 2;
        }
        design.harmonics.push_back(h);
        p = c + 1;
      }
    }
    else if (a == "--num-order") {
      const char* v = value("--num-order");
      if (!parse_int(v, 0, 8, fo.num_order)) {
        std::cerr << "hdtorque-ident: --num-order: '" << v << "' is not an integer in [0, 8]\n";
        return 2;
      }
    } else if (a == "--den-order") {
      const char* v = value("--den-order");
      if (!parse_int(v, 1, 8, fo.den_order)) {
        std::cerr << "hdtorque-ident: --den-order: '" << v << "' is not an integer in [1, 8]\n";
        return 2;
      }
    } else if (a == "-h" || a == "--help") {
      usage(std::cout);
      return 0;
    } else if (a == "--version") {
      std::cout << hdtorque::version_line("hdtorque-ident") << "\n";
      return 0;
    } else {
      std::cerr << "hdtorque-ident: unknown argument '" << a << "'\n";
      usage(std::cerr);
      return 2;
    }
  }
  if (ins.empty() || out.empty()) {
    std::cerr << "hdtorque-ident: --from-csv and --out are required\n";
    usage(std::cerr);
    return 2;
  }
  if (ins.size() > 8) {
    std::cerr << "hdtorque-ident: --from-csv given " << ins.size() << " times; an amplitude set has at most 8 records\n";
    return 2;
  }
  if (no_plot && !plot.empty()) {
    std::cerr << "hdtorque-ident: --plot and --no-plot exclude each other\n";
    return 2;
  }
  for (const auto& in : ins)
    if (!std::ifstream(in)) {
      std::cerr << "hdtorque-ident: " << in << ": cannot open: " << std::strerror(errno) << "\n";
      return 1;
    }
  IdentSet set;
  try {
    std::vector<IdentRecord> recs;
    for (const auto& in : ins) recs.push_back(read_record_csv(in));
    set = identify_set(recs, ins, fo);
  } catch (const IdentError& e) {
    std::cerr << "hdtorque-ident: " << e.what() << "\n";
    return 2;
  }
  const std::string csv = stem_of(out) + "-frf.csv";
  const std::string json = stem_of(out) + "-report.json";
  const std::string dist = stem_of(out) + "-distortion.csv";
  bool any_distortion = false;
  std::vector<std::string> frf_files;
  try {
    write_set_result_yaml(out, set, design);
    write_set_json(json, set, design);
    if (set.runs.size() == 1) {
      write_frf_csv(csv, set.runs[0]);
      frf_files.push_back(csv);
    } else {
      for (const auto& r : set.runs) {
        char a[32];
        std::snprintf(a, sizeof a, "%g", r.amplitude_nm);
        frf_files.push_back(stem_of(out) + "-frf-" + a + ".csv");
        write_frf_csv(frf_files.back(), r);
      }
    }
    for (const auto& r : set.runs) any_distortion = any_distortion || r.distortion.available;
    if (any_distortion) write_distortion_csv(dist, set);
  } catch (const IdentError& e) {
    std::cerr << "hdtorque-ident: " << e.what() << "\n";
    return 1;
  }
  std::cout << set_summary_text(set, design);
  std::cout << "wrote " << out << ", " << json;
  for (const auto& f : frf_files) std::cout << ", " << f;
  if (any_distortion) std::cout << ", " << dist;
  std::cout << "\n";
  if (!no_plot) {
    if (plot.empty()) plot = stem_of(out) + "-bode.png";
    const PlotOutcome p = plot_bode_non_rt(frf_files, any_distortion ? dist : std::string(), plot);
    if (!p.ok) std::cerr << "hdtorque-ident: warning: no plot: " << p.message << "\n";
    else std::cout << "wrote " << plot << "\n";
  }
  return 0;
}
