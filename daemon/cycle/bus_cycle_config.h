// BusCycleConfig: what the bus cycle (cycle.h) needs of the configuration, and nothing else: the
// period, the TPDO deadline, the telemetry decimation, the stop ramp, the off sequence, the master
// heartbeat and, per axis, its PDO layout (cst_pdo_layout.h) and torque limit. A plain value, built
// from the validated DaemonConfig by make_bus_cycle_config_non_rt (daemon/hdtorqued/cycle_binding.h).
#pragma once

#include <cstdint>
#include <vector>

#include "daemon/cycle/cst_pdo_layout.h"

namespace hdtorque::daemon {

struct BusCycleAxisConfig {
  std::uint8_t node_id = 0;
  CstPdoLayout pdo;                    // TPDO1, TPDO2 (sample counter), RPDO1: COB-IDs, mappings, scaling
  double torque_limit_nm = 0.0;        // the clamp of u (the controller section's torque_limit_nm)
  double counts_per_rev = 6000.0;      // motor encoder counts per revolution
  bool sample_counter_mapped = false;  // axes[].pdo.sample_counter_index given
  // Position source: 32-bit motor-side counts go to the law unchanged; otherwise the raw counts are
  // unwrapped and scaled by counts_scale (the gear ratio on the output side, else 1).
  bool position_identity = true;
  double counts_scale = 1.0;
  double tare_max_travel_rad = 0.5;    // tare: travel that disturbs the measurement
};

struct BusCycleConfig {
  std::uint32_t period_us = 1000;                // SYNC period T
  std::uint32_t tpdo_deadline_us = 700;          // after SYNC (not in lockstep)
  bool lockstep = false;                         // wait lockstep_tpdo_timeout_ms instead
  std::uint32_t lockstep_tpdo_timeout_ms = 200;
  std::uint32_t max_missed_tpdos = 3;            // consecutive misses before zero torque
  std::uint8_t sync_counter_overflow = 0;        // 0 = SYNC without counter
  std::uint32_t decimation = 1;                  // one telemetry sample every N cycles (0: 1)
  std::uint32_t ramp_ms = 200;                   // stop ramp (AxisRequest::ramp_down)
  std::uint8_t master_node_id = 127;             // master heartbeat 0x700 + id
  std::uint32_t master_heartbeat_ms = 100;       // 0 = none
  std::uint32_t off_cycles = 10;                 // off sequence: RPDOs with torque 0
  std::uint16_t off_controlword = 0x0002;        // ... and this controlword
  std::vector<BusCycleAxisConfig> axes;
};

}  // namespace hdtorque::daemon
