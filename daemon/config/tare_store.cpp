#include "daemon/config/tare_store.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "common/config_node.h"
#include "daemon/config/state_file.h"

namespace hdtorque::daemon {

std::string default_state_directory_non_rt() {
  if (const char* e = std::getenv("STATE_DIRECTORY"); e != nullptr && *e != '\0') {
    std::string s = e;
    return s.substr(0, s.find(':'));  // systemd: a colon-separated list, one per StateDirectory= entry
  }
  return "/var/lib/hdtorque";
}

std::string tare_file_path(const std::string& state_dir, const std::string& instance, const std::string& axis) {
  return (std::filesystem::path(state_dir) / (instance + "." + axis + ".tare")).string();
}

std::string write_tare_non_rt(const std::string& path, double tare_nm) {
  if (!std::isfinite(tare_nm) || std::abs(tare_nm) > kMaxTareNm) return "tare " + std::to_string(tare_nm) + " Nm not stored: out of range";
  char text[96];
  const int n = std::snprintf(text, sizeof text, "tare_nm: %.9g\n", tare_nm);
  return write_state_file_non_rt(path, std::string_view(text, static_cast<std::size_t>(n)), "tare file");
}

TareFile read_tare_non_rt(const std::string& path) {
  TareFile t;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return t;
  t.found = true;
  try {
    ConfigNode n = ConfigNode::load_file(path);
    if (!n.is_map()) n.fail("expected 'tare_nm: X' (output Nm)");
    t.tare_nm = n.get_in_range("tare_nm", -kMaxTareNm, kMaxTareNm);
    n.finish();
  } catch (const ConfigError& e) {
    t.error = e.what();
  }
  return t;
}

}  // namespace hdtorque::daemon
