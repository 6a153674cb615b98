#include "daemon/ident/bode_plot.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <system_error>

extern char** environ;

namespace hdtorque::ident {

namespace {

// Exit status of ARGS, -1 when it could not be started or did not exit normally.
int run_non_rt(std::vector<std::string> args) {
  std::vector<char*> av;
  for (auto& a : args) av.push_back(a.data());
  av.push_back(nullptr);
  pid_t pid = 0;
  int status = 0;
  if (posix_spawn(&pid, av[0], nullptr, nullptr, av.data(), environ) != 0) return -1;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

}  // namespace

std::vector<std::string> bode_script_candidates_non_rt(const std::string& exe_path) {
  std::vector<std::string> out;
  if (const char* e = std::getenv("HDT_PLOT_BODE"); e != nullptr && *e != '\0') {
    out.emplace_back(e);  // given explicitly: that file or nothing
    return out;
  }
  if (!exe_path.empty()) {
    const std::filesystem::path prefix = std::filesystem::path(exe_path).parent_path().parent_path();
    out.push_back((prefix / "share" / "hdtorque" / "plot_bode.py").string());
  }
  return out;
}

std::string find_bode_script_non_rt(const std::string& exe_path, std::string& tried) {
  tried.clear();
  for (const std::string& c : bode_script_candidates_non_rt(exe_path)) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(c, ec)) return c;
    tried += (tried.empty() ? "" : ", ") + c;
  }
  return {};
}

PlotOutcome plot_bode_non_rt(const std::string& frf_csv, const std::string& png, const std::string& python) {
  return plot_bode_non_rt(std::vector<std::string>{frf_csv}, std::string(), png, python);
}

PlotOutcome plot_bode_non_rt(const std::vector<std::string>& frf_csvs, const std::string& distortion_csv,
                             const std::string& png, const std::string& python) {
  std::error_code ec;
  const std::string exe = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  std::string tried;
  const std::string script = find_bode_script_non_rt(ec ? std::string() : exe, tried);
  if (script.empty())
    return {false, "plot script plot_bode.py not found (tried " + (tried.empty() ? std::string("nothing") : tried) +
                       "; set HDT_PLOT_BODE=PATH/tools/plot_bode.py)"};
  if (::access(python.c_str(), X_OK) != 0) return {false, python + " not found (apt-get install python3)"};
  if (run_non_rt({python, "-c", "import numpy, matplotlib"}) != 0)
    return {false, "numpy or matplotlib missing for " + python + " (apt-get install python3-numpy python3-matplotlib)"};
  std::vector<std::string> args{python, script};
  for (const auto& f : frf_csvs) args.push_back(f);
  args.push_back(png);
  if (!distortion_csv.empty()) {
    args.push_back("--distortion");
    args.push_back(distortion_csv);
  }
  const int rc = run_non_rt(args);
  if (rc != 0) return {false, script + " failed (exit status " + std::to_string(rc) + ")"};
  return {true, {}};
}

}  // namespace hdtorque::ident
