// Configuration of hd-vdrive, the virtual CiA 402 drive: bus, identity, defaults of the CiA 301/402
// objects, safety bounds, time mode, scripted faults and the plant (vcan_sim/plant). Loaded from
// config/vdrive.yaml (sections `vdrive:` and `plant:`, strict keys) and optionally a scenario file, from
// which `plant:`, `period_s` and `seed` are taken so that a lockstep bus run and an hdtorque-sim run of
// the same scenario simulate the same plant. Non-RT.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "vcan_sim/plant/plant.h"
#include "vcan_sim/vdrive/drive_profile.h"
#include "vcan_sim/vdrive/sensor_node.h"

namespace hdtorque {
class ConfigNode;
}

namespace hdtorque::vdrive {

enum class TimeMode : std::uint8_t {
  lockstep,  // the plant advances exactly one communication cycle per SYNC (deterministic)
  realtime,  // the plant is integrated against CLOCK_MONOTONIC
};

// A fault injected at a plant time or after a number of SYNCs; `command` uses the run-time control
// vocabulary (VirtualDrive::command()), e.g. "reboot", "tpdo drop 5", "fault 0x2310".
struct ScriptedFault {
  std::optional<double> at_s;            // plant time (lockstep: SYNC count × period)
  std::optional<std::uint64_t> at_sync;  // number of SYNCs received since start
  std::string command;
  int line = 0;  // where it came from, for messages
};

enum class PlantStart : std::uint8_t {
  first_sync,  // plant time 0 = the first SYNC after power-on
  enable,      // plant time 0 = the first SYNC in Operation enabled (frozen before: lines up with a simulator
               // that starts its loop already enabled)
};

// TPDO timing jitter: each TPDO leaves the drive `delay` after the SYNC it was sampled on (the sample
// stays the SYNC's, only its arrival moves); delay = clamp(draw, 0, max_s), frames keep their order.
enum class JitterDistribution : std::uint8_t { none, uniform, gaussian };
struct TpdoJitter {
  JitterDistribution distribution = JitterDistribution::none;
  double mean_s = 0.0;    // uniform: centre; gaussian: mean
  double spread_s = 0.0;  // uniform: half width; gaussian: standard deviation
  double max_s = 0.0;     // upper bound of the delay (< one cycle)
};

struct VdriveConfig {
  std::string iface = "vcan0";
  std::uint8_t node_id = 1;
  TimeMode time_mode = TimeMode::lockstep;
  PlantStart plant_start = PlantStart::first_sync;  // lockstep only; realtime runs from power-on
  double period_s = 0.001;  // default 0x1006; lockstep step when 0x1006 is 0
  std::uint64_t seed = 1;

  std::string device_name = "hd-vdrive";
  std::string hardware_version = "virtual";
  std::string software_version = "0.1.0";
  std::uint32_t vendor_id = 0x00000000;  // 0: not a registered vendor
  std::uint32_t product_code = 0x48440402;  // "HD", 402
  std::uint32_t revision = 0x00010000;
  std::uint32_t serial = 1;

  std::uint16_t heartbeat_ms = 100;        // default 0x1017
  double rated_torque_nm = 35.0;           // 0x6076 (stored in mNm)
  std::uint16_t max_torque_permille = 2800;  // 0x6072 (98 Nm at 35 Nm rated)
  std::int16_t quick_stop_option_code = 2;   // 0x605A

  // Optional supervision a real CiA 402 drive does not do by default (0 = off, the default): SYNC
  // missing for max(sync_timeout_cycles × 0x1006, sync_timeout_min_s) while the drive is in Operation
  // enabled → torque off, EMCY 0x8700, Fault. No new RPDO for rpdo_timeout_cycles SYNCs in Operation
  // enabled → torque off, EMCY 0x8250, Fault. The master is supervised by 0x1016 / 0x6007 instead.
  double sync_timeout_cycles = 0.0;
  double sync_timeout_min_s = 0.0;  // filled per time mode when not given (lockstep 0.5 s, realtime 0.02 s)
  std::uint32_t rpdo_timeout_cycles = 0;
  std::int16_t abort_connection_option = 0;  // default of 0x6007 (0 = no action, as CiA 402 allows)

  TpdoJitter tpdo_jitter;  // off by default

  std::string control_socket;  // UNIX datagram socket for run-time fault injection; empty: none
  std::vector<ScriptedFault> faults;

  plant::PlantConfig plant;

  // Vendor drive emulation (hd-vdrive --eds / --profile): the object dictionary comes from this EDS
  // or DCF instead of the built-in one (empty: built-in), and the profile states what the EDS cannot.
  std::string eds_path;
  DriveProfile profile;

  // A CiA 404 torque-sensor amplifier on its own node next to the drive (sensor_node.h;
  // `vdrive.sensor_node:` {node_id, nm_per_count, offset_nm, noise_nm, device_type}, or
  // hd-vdrive --sensor-node ID). node_id 0: none. With it the drive's own sensor object reads 0.
  SensorNodeConfig sensor_node;
};

// Loads config/vdrive.yaml (top-level keys `vdrive:` and `plant:`; every key optional). When
// `scenario_path` is not empty, `plant:`, `period_s` and `seed` of that file replace the ones here
// (its other keys belong to the simulator and are not checked here). ConfigError on any problem.
VdriveConfig load_vdrive_config(const std::string& path, const std::string& scenario_path = "");
// The same from already parsed nodes (tests).
VdriveConfig load_vdrive_config(hdtorque::ConfigNode& root, hdtorque::ConfigNode* scenario);

const char* time_mode_name(TimeMode m);

}  // namespace hdtorque::vdrive
