#include "daemon/hdtorqued/external_reference.h"

#include <cstdio>
#include <string>

#include "daemon/control/control_yaml.h"

namespace hdtorque::daemon {

bool is_external_reference(const ConfigNode& n) {
  if (!n.is_map() || !n.has("type")) return false;
  const YAML::Node t = n.raw()["type"];
  return t.IsScalar() && t.Scalar() == "external";
}

ExternalReferenceConfig load_external_reference_config(ConfigNode& n, double period_s) {
  ExternalReferenceConfig c;
  (void)n.get_enum("type", {"external"});
  auto cycles = [&](const char* key, std::int64_t lo, std::uint32_t fallback) {
    return static_cast<std::uint32_t>(n.get_int_in_range(key, lo, 1000000, fallback));
  };
  c.freshness.hold_cycles = cycles("hold_cycles", 1, 3);
  c.freshness.fallback_cycles = cycles("fallback_cycles", 1, 20);
  c.freshness.resume_cycles = cycles("resume_cycles", 1, 5);
  c.ramp_ms = n.get_in_range("ramp_ms", 0.0, 60000.0, 100.0);
  const auto period_ns = static_cast<std::uint64_t>(period_s * 1e9 + 0.5);
  c.freshness.ramp_cycles = exchange::ramp_cycles_for(c.ramp_ms, period_ns);
  const std::string safe = n.get_enum("safe", {"zero", "configured"}, "zero");
  c.freshness.safe = safe == "zero" ? exchange::SafeReference::zero : exchange::SafeReference::configured;
  c.freshness.safe_afc_on = n.get<bool>("safe_afc_on", false);
  if (auto g = n.optional_child("safe_reference")) {
    if (c.freshness.safe == exchange::SafeReference::zero)
      n.fail("safe_reference", "a safe_reference is used only with safe: configured (safe is zero)");
    if (is_external_reference(*g)) g->fail("type", "the safe reference cannot itself be external");
    c.safe_reference = control::load_reference_config(*g, period_s);
  } else if (c.freshness.safe == exchange::SafeReference::configured) {
    n.fail("safe", "safe: configured needs a safe_reference section (a generator: constant, sine, gravity, eq14)");
  }
  c.group = n.get<std::string>("group", "hdtorque");
  const std::string mode = n.get<std::string>("mode", "0660");
  if (mode.empty() || mode.size() > 4 || mode.find_first_not_of("01234567") != std::string::npos)
    n.fail("mode", "'" + mode + "' is not an octal permission mode 0000..0777 (e.g. \"0660\")");
  const unsigned long m = std::stoul(mode, nullptr, 8);
  if (m > 0777) n.fail("mode", "'" + mode + "' has bits beyond 0777 (no setuid, setgid or sticky bit)");
  if ((m & 0600) != 0600) n.fail("mode", "'" + mode + "' must give the owner read and write (0600)");
  c.mode = static_cast<mode_t>(m);
  const std::string why = exchange::check_freshness_config(c.freshness);
  if (!why.empty()) {
    const auto colon = why.find(": ");
    n.fail(why.substr(0, colon), colon == std::string::npos ? why : why.substr(colon + 2));
  }
  n.finish();
  return c;
}

std::string describe_external_event(const std::string& axis_name, const ExternalEvent& e) {
  char buf[256];
  if (e.to == exchange::Source::external) {
    std::snprintf(buf, sizeof buf,
                  "axis %s: torque exchange source %s -> %s after %u fresh cycle(s) (client pid %u, cycle %llu)",
                  axis_name.c_str(), exchange::source_name(e.from), exchange::source_name(e.to), e.stale_cycles,
                  e.client_pid, static_cast<unsigned long long>(e.cycle));
  } else {
    std::snprintf(buf, sizeof buf,
                  "axis %s: torque exchange source %s -> %s after %u stale cycle(s) (client pid %u, cycle %llu)",
                  axis_name.c_str(), exchange::source_name(e.from), exchange::source_name(e.to), e.stale_cycles,
                  e.client_pid, static_cast<unsigned long long>(e.cycle));
  }
  return buf;
}

}  // namespace hdtorque::daemon
