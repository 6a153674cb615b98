// DaemonConfig: everything hdtorqued reads from its YAML file, validated (non-RT only).
//
// load_daemon_config() reads the file through ConfigNode, so every mistake is a ConfigError
// "FILE:LINE: key.path: reason": unknown keys (with a suggestion), types, ranges, and the
// cross-field rules below. Keys, units and defaults are listed in docs/configuration.md.
//
// Cross-field rules checked here:
//  - node ids unique on the bus, 1..127; COB-IDs of the TPDO/RPDO do not collide;
//  - TPDO deadline shorter than the cycle period, and early enough that the RPDOs of all axes
//    (worst-case 4-byte frames) fit between it and the next SYNC with kRpdoMarginUs to spare;
//  - rt.prefault_stack_kib at most rt.stack_kib - kStackReserveKib (the pre-faulting runs on the
//    RT thread's own stack, below the frames already on it);
//  - Q_do cut-off (per axis) below the Nyquist frequency 1/(2·period);
//  - bus load of SYNC (0 or 1 byte) + per-axis TPDO1 + RPDO1 (+ the 1-byte sample-counter TPDO
//    when mapped) at the configured bit rate below bus.max_load_percent (worst-case bit stuffing:
//    55 + 10·n bits for n data bytes, docs/configuration.md);
//  - a mapped sample counter (axes[].pdo.sample_counter_index) needs a SYNC with counter
//    (cycle.sync_counter_overflow 2..240); cycle.sync_counter_overflow is 0 or 2..240;
//  - heartbeat consumer timeout longer than the drive's heartbeat period;
//  - each axis' controller torque limit not above rated torque × 0x6072/1000 (max torque, ‰).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/ctl/control_server_config.h"
#include "daemon/ctl/runtime_dir.h"
#include "daemon/config/external_reference_config.h"
#include "drivers/canopen/cob_id.h"

namespace hdtorque::daemon {

struct BusConfig {
  std::string interface = "vcan0";
  std::uint32_t bitrate = 1000000;        // bit/s
  double max_load_percent = 60.0;         // refuse configurations above this
};

struct CycleConfig {
  std::uint32_t period_us = 1000;         // SYNC period
  std::uint32_t tpdo_deadline_us = 700;   // after SYNC; TPDOs later than this count as missed
  std::uint32_t max_missed_tpdos = 3;     // consecutive misses before the axis goes to zero torque
  // Lockstep (virtual drive whose plant time advances one period per SYNC, e.g. under user-mode
  // Linux): the loop waits up to lockstep_tpdo_timeout_ms for the TPDOs instead of the deadline,
  // so slow wall-clock time does not turn into missed samples.
  bool lockstep = false;
  std::uint32_t lockstep_tpdo_timeout_ms = 200;
  // CiA 301 0x1019: 0 = SYNC without data; 2..240 = the SYNC carries a counter 1..value, which a
  // drive can return in a TPDO (axes[].pdo.sample_counter_index) so that late samples are detected.
  // A TPDO late by this many cycles or more aliases: choose it well above max_missed_tpdos.
  std::uint8_t sync_counter_overflow = 0;
};

struct RtConfig {
  int priority = 80;                      // SCHED_FIFO, 0 = none
  int cpu = -1;                           // -1 = no pinning
  bool lock_memory = true;
  std::uint32_t stack_kib = 512;          // the RT thread's stack
  std::uint32_t prefault_stack_kib = 256; // touched at start-up, inside the RT thread
  bool require_realtime = false;          // refuse to start when a step fails
};

struct CanopenConfig {
  std::uint32_t sdo_timeout_ms = 100;
  std::uint32_t boot_timeout_ms = 3000;    // wait for the boot-up frame after NMT reset comm
  std::uint32_t heartbeat_period_ms = 100; // written to the drive's 0x1017
  std::uint32_t heartbeat_timeout_ms = 350;// consumer: no heartbeat for this long = lost
  std::uint32_t enable_timeout_ms = 2000;  // CiA 402 switch-on sequence must finish within
  // Master heartbeat (COB-ID 0x700 + master_node_id, state 0x05), sent by the RT loop every
  // master_heartbeat_ms (0 = none: needs require_heartbeat_consumer false); the drives supervise it
  // (0x1016:01 = master id << 16 | drive_consumer_ms) and react with abort_connection_option (0x6007).
  std::uint8_t master_node_id = 127;
  std::uint32_t master_heartbeat_ms = 100;
  std::uint32_t drive_consumer_ms = 300;       // default 3 x master_heartbeat_ms
  std::int16_t abort_connection_option = 3;    // 1 fault, 2 disable voltage, 3 quick stop
  bool require_heartbeat_consumer = true;      // refuse a drive without 0x1016 / 0x6007
};

enum class FaultAction { reset, stop };
struct FaultPolicyConfig {
  FaultAction on_fault = FaultAction::reset;        // statusword fault / EMCY
  std::uint32_t max_resets = 3;                     // per fault_window_s, then stay at zero torque
  double fault_window_s = 60.0;
  std::uint32_t reset_delay_ms = 500;
  FaultAction on_heartbeat_loss = FaultAction::reset;  // reset = wait for boot-up, re-configure
  // After a heartbeat loss, when the heartbeat or a boot-up comes back (and after an unexpected
  // boot-up of a configured drive): wait = zero torque until `hdtorquectl fault reset`; resume =
  // re-configure and enable by itself.
  enum class OnReturn : std::uint8_t { wait, resume };
  OnReturn on_heartbeat_return = OnReturn::wait;
  // Error codes (0x603F) reset automatically under on_fault = reset; any other code is held at zero
  // torque until `hdtorquectl fault reset`. A class is a code with trailing hex digits free
  // ("0x81xx": 0x8100..0x81FF). Default: communication 0x81xx, protocol 0x82xx, synchronisation
  // 0x87xx (docs/configuration.md says why the others are held).
  struct CodeClass {
    std::uint16_t value = 0, mask = 0xFFFF;
    bool matches(std::uint16_t code) const { return (code & mask) == value; }
  };
  std::vector<CodeClass> auto_reset_codes = {{0x8100, 0xFF00}, {0x8200, 0xFF00}, {0x8700, 0xFF00}};
  bool auto_resets(std::uint16_t code) const {
    for (const auto& c : auto_reset_codes)
      if (c.matches(code)) return true;
    return false;
  }
};

// What the cycle sends when an axis goes to `off` from a state in which it sent RPDOs.
enum class OffControlword : std::uint16_t { quick_stop = 0x0002, disable_voltage = 0x0000, shutdown = 0x0006 };
struct SafetyConfig {
  std::uint32_t off_cycles = 10;  // RPDOs with torque 0 + off_controlword (SYNC still sent), then none
  OffControlword off_controlword = OffControlword::quick_stop;
};

struct ShutdownConfig {
  std::uint32_t ramp_ms = 200;            // torque ramp to zero on SIGTERM/SIGINT
};

// Identification runs (`hdtorquectl identify`, ident_run.h): safety limits and the stop ramp.
struct IdentificationConfig {
  double max_saturation_share = 0.01;     // saturated samples after the settle period / measured ones
  std::optional<double> max_output_nm;    // |y| above this stops the run; default 0.9 x torque limit
  std::uint32_t ramp_ms = 200;            // stop/completion ramp: to the bias, then to zero
  std::uint32_t max_missed_tpdos = 3;     // consecutive missed TPDOs tolerated during a run
  // Motion guard of a locked run (motor side, the axis' angle estimator): above either, the run stops.
  double locked_max_speed_rad_s = 10.0;   // |ω_m|
  double locked_max_travel_rad = 0.5;     // |θ_m − θ_m at the first sample|
  // Largest run, (1 settle + periods) x samples; each sample holds 25 bytes of record in memory.
  std::uint64_t max_samples = 1000000;
  double max_output_for(double torque_limit_nm) const {
    return max_output_nm ? *max_output_nm : 0.9 * torque_limit_nm;
  }
};

struct TelemetryConfig {
  std::string file;                       // CSV path; empty = no recording at start
  std::uint32_t decimation = 1;           // one row every N cycles
};

struct ControlSocketConfig {
  bool enabled = true;
  // The section as the control server's loader (ctl::load_control_server_config) read it while
  // loading; nullopt without a `control_socket:` section.
  std::optional<ctl::ControlServerConfig> server;
  // True when the section gives control_socket.path (then server->socket_path is it).
  bool path_given = false;
  // The socket's path before the runtime directory rule: control_socket.path when given, else the
  // instance's default (ctl::control_socket_path, daemon/ctl/runtime_dir.h). The instance is an
  // argument: `hdtorqued --instance NAME` may replace the configured one after loading.
  std::string socket_path(const std::string& instance) const {
    return path_given && server ? server->socket_path : ctl::default_socket_path(instance);
  }
};

struct AxisPdoConfig {
  std::uint32_t tpdo_cob_id = 0;          // 0 = 0x180 + node id
  std::uint32_t rpdo_cob_id = 0;          // 0 = 0x200 + node id
  std::uint16_t torque_sensor_index = 0x2001;  // manufacturer object holding the sensor torque
  std::uint8_t torque_sensor_subindex = 0;
  // Object holding the counter of the SYNC on which the drive sampled the TPDO's values (U8), sent
  // in TPDO2 (transmission type 1) next to TPDO1. 0 = not mapped (no lateness check).
  std::uint16_t sample_counter_index = 0;
  std::uint8_t sample_counter_subindex = 0;
  std::uint32_t sample_counter_cob_id = 0;  // TPDO2 COB-ID; 0 = 0x280 + node id
  // The sensor object's size and sign (pdo.torque_sensor_bits 16 | 32, pdo.torque_sensor_signed).
  std::uint8_t torque_sensor_bits = 16;
  bool torque_sensor_signed = true;
  // The position object (default 0x6064:00, 32 bits, motor side); counts per revolution of that
  // side are controller.estimator.counts_per_rev.
  enum class Side : std::uint8_t { motor, output };
  std::uint16_t position_index = 0x6064;
  std::uint8_t position_subindex = 0;
  std::uint8_t position_bits = 32;
  Side position_side = Side::motor;
  bool torque_actual = false;  // 0x6077 mapped for telemetry (only where it fits in the TPDOs)
};

// `axes[].sensor_node`: the torque sensor on its own CANopen node (a CiA 404 measuring amplifier)
// instead of a drive object. Its synchronous TPDO carries one analog-input process value; a sample
// of the axis is complete only with the drive's TPDO(s) and this one (cycle.h).
struct SensorNodeConfig {
  std::uint8_t node_id = 0;
  std::uint16_t index = 0x9130;   // CiA 404 AI process value: 0x9130 INTEGER32, 0x7130 INTEGER16
  std::uint8_t subindex = 1;      // the input channel
  std::uint8_t bits = 32;         // 16 | 32
  bool is_signed = true;
  double nm_per_count = 0.0;      // scale_nm_per_count, or mv_per_count / mv_per_nm
  double offset_nm = 0.0;         // y = raw · nm_per_count + offset_nm − tare
  std::uint32_t tpdo_cob_id = 0;  // 0 = 0x180 + node_id (its TPDO1)
  std::uint32_t heartbeat_consumer_ms = 350;  // the master's timeout for its heartbeat
  std::string eds_file, eds_path;  // optional EDS (as written / resolved), empty: none
  int line = 0;                    // the line of `sensor_node:` in the configuration file
  std::uint32_t tpdo_cob() const { return tpdo_cob_id ? tpdo_cob_id : canopen::tpdo_cob_id(1, node_id); }
};

struct Identity {
  // 0x1000: when given, the drive's whole value must equal it; absent: only its low 16 bits (402).
  std::optional<std::uint32_t> device_type;
  std::optional<std::uint32_t> vendor_id;     // 0x1018:1
  std::optional<std::uint32_t> product_code;  // 0x1018:2
  std::optional<std::uint32_t> revision;      // 0x1018:3
};

struct AxisScaling {
  double rated_torque_nm = 100.0;         // 0x6076 (target torque is in ‰ of it)
  std::uint16_t max_torque_permille = 1000;   // 0x6072
  double torque_limit_nm = 98.0;          // clamp of u: the controller section's torque_limit_nm
  double sensor_nm_per_lsb = 0.01;        // scale of the TPDO's sensor torque (int16)
  double counts_per_rev = 6000.0;         // controller.estimator.counts_per_rev (for reporting)
  // gear: output torque = ratio · efficiency · motor torque; output angle = motor angle / ratio.
  // rated_torque_nm above is on the MOTOR side; the controller works in output Nm.
  double gear_ratio = 1.0;
  double gear_efficiency = 1.0;
  bool rated_given = true;                // limits.rated_torque_nm given (else: from the drive)
  double sensor_offset_nm = 0.0;          // sensors.offset_nm: y = raw · lsb + offset − tare
  // torque_scaling: where the rated torque that 0x6071 is a per mille of comes from.
  enum class RatedFrom : std::uint8_t { object, current, config };
  RatedFrom rated_from = RatedFrom::object;
  std::uint16_t rated_object_index = 0x6076;  // object: U32 in rated_object_unit_nm
  std::uint8_t rated_object_subindex = 0;
  double rated_object_unit_nm = 1e-3;          // mNm (uNm: 1e-6)
  std::uint16_t rated_current_index = 0;       // current: U32 in rated_current_unit_a, times kt
  std::uint8_t rated_current_subindex = 0;
  double rated_current_unit_a = 1e-3;          // mA (A: 1)
  double torque_constant_nm_per_a = 0.0;
  std::optional<double> max_step_nm;           // refuse a coarser output Nm per 0x6071 step
  // The rated torque at the output for a motor-side one; one 0x6071 step (‰) is a 1000th of it.
  double rated_output_nm(double motor_rated_nm) const { return motor_rated_nm * gear_ratio * gear_efficiency; }
  double output_nm_per_permille(double motor_rated_nm) const { return rated_output_nm(motor_rated_nm) / 1000.0; }
};

// One entry of `axes[].sdo`: an SDO write of the drive's object dictionary. Parsed and checked
// against `axes[].eds` (eds_check.h); written by the boot in order after the PDO mapping.
struct SdoWriteConfig {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::string type;          // u8 u16 u32 i8 i16 i32
  std::uint8_t bytes = 0;    // 1, 2 or 4
  std::int64_t value = 0;    // within the type's range
  int line = 0;              // its line in the configuration file (0: unknown)
};

struct AxisConfig {
  std::string name;
  std::uint8_t node_id = 1;
  Identity identity;
  AxisPdoConfig pdo;
  AxisScaling scaling;
  // `controller:` as the control library's loader read it while loading (bind_axis_config_non_rt,
  // law_binding.h); torque_limit_nm and estimator.counts_per_rev are also in `scaling`.
  control::ControllerConfig controller;
  // The reference generator of the axis' law: `reference:` (none: constant 0); for reference.type
  // external the safe reference (external->safe_reference, or constant 0 for safe: zero).
  control::ReferenceConfig reference;
  // reference.type external: the client exchange of this axis (filled in by the binding).
  std::optional<ExternalReferenceConfig> external;
  // `eds:` the drive's EDS or DCF, as written (eds_file) and resolved against the configuration
  // file's folder (eds_path); empty: none. Checked by check_axes_against_eds_non_rt (eds_check.h).
  std::string eds_file;
  std::string eds_path;
  std::vector<SdoWriteConfig> sdo;  // `sdo:` list, in order
  // `sensor_node:` the torque sensor on its own node (then the drive's TPDOs carry no sensor).
  std::optional<SensorNodeConfig> sensor_node;
  bool sensor_on_node() const { return sensor_node.has_value(); }

  std::uint32_t tpdo_cob() const { return pdo.tpdo_cob_id ? pdo.tpdo_cob_id : canopen::tpdo_cob_id(1, node_id); }
  std::uint32_t rpdo_cob() const { return pdo.rpdo_cob_id ? pdo.rpdo_cob_id : canopen::rpdo_cob_id(1, node_id); }
  bool sample_counter_mapped() const { return pdo.sample_counter_index != 0; }
  std::uint32_t sample_counter_cob() const {
    return pdo.sample_counter_cob_id ? pdo.sample_counter_cob_id : canopen::tpdo_cob_id(2, node_id);
  }
  // Where the process data goes (cst_pdo_layout.h): TPDO1 = statusword 16 + sensor + position
  // when that fits its 64 bits, else the sensor moves to TPDO2 (after the sample counter when
  // mapped); 0x6077 (pdo.torque_actual, 16 bits) goes into TPDO1 when it fits, else into TPDO2.
  // With sensor_node the sensor is in neither (its own node's TPDO).
  bool sensor_in_tpdo2() const { return !sensor_on_node() && 16u + pdo.torque_sensor_bits + pdo.position_bits > 64u; }
  unsigned tpdo1_bits_without_actual() const {
    return 16u + pdo.position_bits + (sensor_in_tpdo2() || sensor_on_node() ? 0u : pdo.torque_sensor_bits);
  }
  bool torque_actual_in_tpdo1() const { return pdo.torque_actual && tpdo1_bits_without_actual() + 16u <= 64u; }
  bool torque_actual_in_tpdo2() const { return pdo.torque_actual && !torque_actual_in_tpdo1(); }
  unsigned tpdo1_bits() const { return tpdo1_bits_without_actual() + (torque_actual_in_tpdo1() ? 16u : 0u); }
  unsigned tpdo2_bits() const {
    return (sample_counter_mapped() ? 8u : 0u) + (sensor_in_tpdo2() ? pdo.torque_sensor_bits : 0u) +
           (torque_actual_in_tpdo2() ? 16u : 0u);
  }
  bool uses_tpdo2() const { return tpdo2_bits() != 0; }
  std::uint32_t tpdo2_cob() const { return sample_counter_cob(); }
};

struct DaemonConfig {
  std::string file;
  // The service instance (one per CAN bus): names the exchange segments
  // /dev/shm/hdtorque.<instance>.<axis> and the default control socket
  // (ctl::default_socket_path, daemon/ctl/runtime_dir.h). [A-Za-z0-9_-]{1,31}, as
  // exchange::valid_name; the top-level `instance:` key, default "default";
  // `hdtorqued --instance NAME` overrides the configured one.
  std::string instance = "default";
  // Where hdtorqued keeps state across restarts (the sensor tare, tare_store.h): `state_directory:`,
  // else $STATE_DIRECTORY (systemd), else /var/lib/hdtorque.
  std::string state_directory;
  BusConfig bus;
  CycleConfig cycle;
  RtConfig rt;
  CanopenConfig canopen;
  FaultPolicyConfig faults;
  SafetyConfig safety;
  ShutdownConfig shutdown;
  TelemetryConfig telemetry;
  IdentificationConfig identification;
  ControlSocketConfig control_socket;
  std::vector<AxisConfig> axes;

  double period_s() const { return static_cast<double>(cycle.period_us) * 1e-6; }
};

// What is wrong with an axis' torque scaling for a motor-side rated torque `motor_rated_nm` (from
// the configuration or uploaded from the drive), "" when nothing: the controller torque limit
// above the drive's max torque in output Nm (rated · ratio · efficiency · 0x6072 / 1000), or one
// 0x6071 step coarser than torque_scaling.max_step_nm. Non-RT.
std::string torque_scaling_problem(const AxisConfig& axis, double motor_rated_nm);
std::string torque_step_problem(const AxisScaling& scaling, double motor_rated_nm);   // max_step_nm
std::string torque_limit_problem(const AxisScaling& scaling, double motor_rated_nm);  // torque limit

// Worst-case bits of one classic CAN data frame with 11-bit id and n data bytes, stuff bits
// included (0, 4, 8 bytes = 55, 95, 135 bits; 10 bits per data byte + 55; docs/configuration.md).
constexpr std::uint32_t worst_case_frame_bits(std::uint32_t data_bytes) {
  return 55u + 10u * data_bytes;
}
// Bus load in percent of SYNC (0 B, or 1 B with counter) + per axis TPDO1 (8 B) + RPDO1 (4 B)
// (+ TPDO2 (1 B) with the sample counter) every period.
double bus_load_percent(const DaemonConfig& cfg);

// What cycle.tpdo_deadline_us must leave before the next SYNC, beyond the RPDOs' wire time: the
// control steps and the socket sends of the cycle after the deadline.
constexpr std::uint32_t kRpdoMarginUs = 50;
// Wire time of the RPDO1 (4 bytes, worst-case stuffing) of every axis, one after the other.
double rpdo_wire_time_us(const DaemonConfig& cfg);
// Stack the RT thread keeps above the pre-faulted part (the frames of its start-up and of the
// pre-faulting itself).
constexpr std::uint32_t kStackReserveKib = 64;

// Loads and validates; throws ConfigError. Every section is read once, here: the controller binding
// loads each axis' controller and reference sections into AxisConfig::controller / reference /
// external (so --check-config catches their mistakes too), the control server's loader the
// control_socket section into ControlSocketConfig::server.
DaemonConfig load_daemon_config(const std::string& path);
DaemonConfig load_daemon_config_string(const std::string& text, const std::string& name);

}  // namespace hdtorque::daemon
