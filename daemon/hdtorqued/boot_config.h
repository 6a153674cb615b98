// AxisBootConfig: what hdtorqued's start-up of one axis does on the bus, as data (pure; no I/O).
//
//   sequence   canopen::BootConfig for run_boot_non_rt (boot.h): NMT reset communication, boot-up,
//              0x1000 / 0x1018 identity checks, the PDO mapping of cst_pdo_layout.h written in the
//              order RPDO1, TPDO1[, TPDO2 (sample counter)] — each disable, clear, entries, count,
//              enable, transmission type 1 —, 0x1006 (with a SYNC counter: 0, 0x1019, period),
//              0x1017 heartbeat, 0x6060 = 10 / check 0x6061, NMT start.
//   then       the rated torque that the target torque 0x6071 is a per mille of (motor side), by
//              torque_scaling.rated_from: object = upload torque_scaling.object (default 0x6076:00,
//              U32 in mNm or uNm); current = upload torque_scaling.current_object (U32 in mA or A)
//              × torque_scaling.torque_constant_nm_per_a; config = limits.rated_torque_nm, nothing
//              uploaded. An uploaded 0 is refused; with limits.rated_torque_nm given (object) both
//              must agree within rated_torque_tolerance (relative, rated_torque_matches()); then
//              torque_scaling_problem() (torque limit, max_step_nm) at the output.
//              0x6072 (max torque) is written and read back by the sequence itself
//              (limits.max_torque_permille).
// The service runs this (Service::Impl::boot_axis) on its non-RT socket; tests read it directly.
#pragma once

#include <cstdint>
#include <string>

#include "daemon/config/daemon_config.h"
#include "drivers/canopen/boot.h"
#include "drivers/canopen/eds.h"

namespace hdtorque::daemon {

struct AxisBootConfig {
  canopen::BootConfig sequence;
  bool upload_rated = true;                   // false: torque_scaling.rated_from config
  std::uint16_t rated_torque_index = 0x6076;  // uploaded after the sequence, U32
  std::uint8_t rated_torque_subindex = 0;
  double rated_nm_per_unit = 1e-3;            // motor Nm per uploaded unit (mNm; mA × kt; ...)
  const char* rated_what = "rated torque";    // for messages: "rated torque" / "rated current"
  double rated_torque_nm = 0.0;               // expected: limits.rated_torque_nm; 0 = not compared
  double rated_torque_tolerance = 1e-3;       // relative
};

// `eds`: the axis' parsed `eds:` file, or nullptr (none): with it the boot leaves out the
// optional objects the EDS lacks (canopen::apply_eds_facts, boot_plan.h).
// The sequence also carries: 0x1000 compared whole only with identity.device_type; the PDO
// COB-IDs' bit 30 kept as read; the sync TPDOs' inhibit time and event timer 0; `sdo:` written in
// order after the PDO mapping (each labelled "axes[k].sdo[j] (FILE:LINE)"); 0x60C2 from
// cycle.period_us; 0x6072 = limits.max_torque_permille, read back.
AxisBootConfig make_boot_config(const DaemonConfig& cfg, const AxisConfig& axis,
                                const canopen::EdsFile* eds = nullptr);

// The start-up of an axis' sensor node (axes[].sensor_node, a CiA 404 measuring amplifier), run
// before the drive's: NMT reset communication, boot-up, 0x1000 (low 16 bits 404), 0x1018:01, its
// TPDO1 as for the drive's TPDOs (COB-ID read and its bit 30 kept, disabled, inhibit time and event
// timer 0, mapping = sensor_node.object, enabled, transmission type 1), 0x1017 =
// canopen.heartbeat_period_ms, NMT start. No step down, 0x1006, 0x60C2, 0x6072 or mode: it is
// no drive. `eds`: sensor_node.eds parsed, or nullptr. Requires axis.sensor_node.
canopen::BootConfig make_sensor_boot_config(const DaemonConfig& cfg, const AxisConfig& axis,
                                            const canopen::EdsFile* eds = nullptr);

// The drive's rated torque as uploaded (mNm) in Nm.
constexpr double rated_torque_nm_from_mnm(std::uint64_t mnm) { return static_cast<double>(mnm) * 1e-3; }
// Does the drive's rated torque (Nm) match the configured one? (Always, when none is configured.)
bool rated_torque_matches(const AxisBootConfig& b, double drive_rated_nm);
// The motor rated torque for an uploaded value; "" in `why`, or what is wrong with it (0, not matching
// the configuration, torque limit or resolution at the output: torque_scaling_problem()).
double rated_torque_from_upload(const AxisBootConfig& b, const AxisConfig& axis, std::uint64_t raw, std::string& why);

}  // namespace hdtorque::daemon
