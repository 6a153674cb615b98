#include "daemon/config/external_reference_config.h"

#include <grp.h>

#include <cstring>
#include <string>
#include <vector>

#include "daemon/design/control_yaml.h"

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
  c.slew_nm_per_s = n.get_in_range("slew_nm_per_s", 0.0, 1e6, 0.0);
  c.feedforward_slew_nm_per_s = n.get_in_range("feedforward_slew_nm_per_s", 0.0, 1e6, 0.0);
  c.freshness.ref_slew_nm_per_cycle = c.slew_nm_per_s * period_s;
  c.freshness.ff_slew_nm_per_cycle = c.feedforward_slew_nm_per_s * period_s;
  if (auto g = n.optional_child("safe_reference")) {
    if (c.freshness.safe == exchange::SafeReference::zero)
      n.fail("safe_reference", "a safe_reference is used only with safe: configured (safe is zero)");
    if (is_external_reference(*g)) g->fail("type", "the safe reference cannot itself be external");
    c.safe_reference = control::load_reference_config(*g, period_s);
  } else if (c.freshness.safe == exchange::SafeReference::configured) {
    n.fail("safe", "safe: configured needs a safe_reference section (a generator: constant, sine, gravity, eq14)");
  }
  // The group is resolved here, so that --check-config and start-up refuse the same files.
  c.group = n.get<std::string>("group", "");
  if (!c.group.empty()) {
    std::vector<char> buf(65536);
    struct group gr {};
    struct group* res = nullptr;
    const int rc = ::getgrnam_r(c.group.c_str(), &gr, buf.data(), buf.size(), &res);
    if (rc != 0 || res == nullptr)
      n.fail("group", "group '" + c.group + "' does not exist" + (rc != 0 ? " (" + std::string(std::strerror(rc)) + ")" : "") +
                          ": create it (groupadd " + c.group + ") or remove the key, so that the control socket's own "
                          "peer check decides who may claim the axis");
    c.group_id = gr.gr_gid;
  }
  c.lease_ms = n.get_in_range("lease_ms", 1.0, 600000.0, 1000.0);
  c.lease_cycles = static_cast<std::uint32_t>(c.lease_ms * 1e-3 / period_s + 0.5);
  if (c.lease_cycles < c.freshness.fallback_cycles)
    n.fail("lease_ms", std::to_string(c.lease_ms) + " ms is " + std::to_string(c.lease_cycles) +
                           " cycles, shorter than fallback_cycles (" + std::to_string(c.freshness.fallback_cycles) +
                           "): a claim must outlive the hold and the fallback");
  const std::string why = exchange::check_freshness_config(c.freshness);
  if (!why.empty()) {
    const auto colon = why.find(": ");
    n.fail(why.substr(0, colon), colon == std::string::npos ? why : why.substr(colon + 2));
  }
  n.finish();
  return c;
}

}  // namespace hdtorque::daemon
