// The Bode plot of an identification (tools/plot_bode.py, run by /usr/bin/python3) for
// hdtorque-ident and hdtorquectl identify. Non-RT.
//
// The script is $HDT_PLOT_BODE when that is set (nothing else is tried), else PREFIX/share/hdtorque/plot_bode.py next
// to the running program (PREFIX = the directory above its bin/ or sbin/), which is where the
// package installs it and where the build copies it (build/share/hdtorque/), so that an installed
// or copied tree finds its own copy and never a path of the machine it was built on.
// A failure names its real cause: script not found (with the places tried), no python3, numpy or
// matplotlib missing, or the script itself failed (its exit status).
#pragma once

#include <string>
#include <vector>

namespace hdtorque::ident {

// Places tried, in order (the first that exists is used).
std::vector<std::string> bode_script_candidates_non_rt(const std::string& exe_path);
// The script to run, or "" when none of the candidates exists.
std::string find_bode_script_non_rt(const std::string& exe_path, std::string& tried);

struct PlotOutcome {
  bool ok = false;
  std::string message;  // on failure: the cause, e.g. "plot script plot_bode.py not found (tried ...)"
};

// Plots FRF_CSV into PNG. `python` is normally /usr/bin/python3 (a parameter for tests).
PlotOutcome plot_bode_non_rt(const std::string& frf_csv, const std::string& png,
                             const std::string& python = "/usr/bin/python3");
// An amplitude set: one FRF CSV per amplitude drawn together (the fit of each, the spread of the
// first resonance in the title) and, when distortion_csv is not empty, a panel with the output at
// the excited lines, the even and odd detection lines and the noise (write_distortion_csv).
PlotOutcome plot_bode_non_rt(const std::vector<std::string>& frf_csvs, const std::string& distortion_csv,
                             const std::string& png, const std::string& python = "/usr/bin/python3");

}  // namespace hdtorque::ident
