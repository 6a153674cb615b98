// ExternalReferenceConfig: the `reference:` section of an axis with `reference.type: external`
// (docs/configuration.md) as loaded, a plain value; the law's ExternalReference
// (daemon/law/external_reference.h) runs it. Non-RT only: loading and validation.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <string>

#include "common/config_node.h"
#include "daemon/control/reference.h"
#include "daemon/exchange/freshness.h"

namespace hdtorque::daemon {

// The `reference:` section of an axis with type external (docs/configuration.md).
struct ExternalReferenceConfig {
  exchange::FreshnessConfig freshness;
  double ramp_ms = 100.0;                   // -> freshness.ramp_cycles
  double slew_nm_per_s = 0.0;               // reference slew limit (0 = off) -> freshness.ref_slew_nm_per_cycle
  double feedforward_slew_nm_per_s = 0.0;   // feedforward slew limit (0 = off) -> freshness.ff_slew_nm_per_cycle
  control::ReferenceConfig safe_reference;  // safe: configured (zero: constant 0, unused)
  std::string group;                        // a claimant must be a member ("" = the control socket's check only)
  gid_t group_id = 0;                       // resolved at load (valid when group is not empty)
  double lease_ms = 1000.0;                 // a claim expires after this long without a fresh command
  std::uint32_t lease_cycles = 1000;        // lease_ms / T, at least fallback_cycles
};

// Non-RT: reads a `reference:` node whose type is external; throws ConfigError
// ("FILE:LINE: key.path: reason") for unknown keys, ranges, check_freshness_config() refusals,
// a safe_reference missing for safe: configured or given for safe: zero.
ExternalReferenceConfig load_external_reference_config(ConfigNode& n, double period_s);
// Non-RT: true when the node's `type` is "external" (the node is not consumed).
bool is_external_reference(const ConfigNode& n);

}  // namespace hdtorque::daemon
