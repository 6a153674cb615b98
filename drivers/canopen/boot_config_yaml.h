// Loads a BootConfig from a YAML map with ConfigNode (errors "FILE:LINE: key.path: reason").
// Non-RT. Keys (all optional except node_id; defaults = BootConfig::default_cst(node_id)):
//
//   node_id: 5
//   device_type: 0x00020192          # whole 0x1000 value; profile 402 is always checked
//   identity: {vendor_id: 0x..., product_code: 0x..., revision: 0x..., serial: 0x...}
//   cycle_period_us: 1000            # 0x1006
//   heartbeat_producer_ms: 100       # 0x1017
//   mode_of_operation: 10            # 0x6060 (CST)
//   bootup_timeout_ms: 2000
//   reset_communication: true
//   sdo: {timeout_ms: 100, retries: 2}
//   pdos:                            # replaces the default RPDO1/TPDO1 when present
//     - {direction: rpdo, number: 1, cob_id: 0x205, transmission_type: 1,
//        mapping: [[0x6040, 0, 16], [0x6071, 0, 16]]}
#pragma once

#include "common/config_node.h"
#include "drivers/canopen/boot.h"

namespace hdtorque::canopen {

BootConfig load_boot_config(ConfigNode& node);

}  // namespace hdtorque::canopen
