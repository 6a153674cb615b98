#include "daemon/hdtorqued/boot_config.h"

#include <cmath>
#include <cstdio>

#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "drivers/canopen/boot_plan.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

namespace {
constexpr std::int64_t kMs = 1'000'000;
}  // namespace

canopen::BootConfig make_sensor_boot_config(const DaemonConfig& cfg, const AxisConfig& axis,
                                            const canopen::EdsFile* eds) {
  const SensorNodeConfig& sn = *axis.sensor_node;
  const CstPdoLayout layout = make_cst_pdo_layout(axis);
  canopen::BootConfig bc;
  bc.node_id = sn.node_id;
  bc.device_profile = canopen::kDeviceProfile404;
  canopen::PdoConfig tpdo;
  tpdo.direction = canopen::PdoDirection::tpdo;
  tpdo.number = 1;
  tpdo.cob_id = layout.sensor_cob;
  tpdo.transmission_type = canopen::kTransmissionSync1;
  tpdo.mapping = layout.sensor_tpdo;
  bc.pdos = {tpdo};
  bc.step_down = false;
  bc.cycle_period_us = 0;
  bc.sync_counter_overflow = 0;
  bc.write_interpolation_period = false;
  bc.set_mode = false;
  bc.max_torque_permille.reset();
  bc.master_node_id = 0;
  bc.heartbeat_producer_ms = static_cast<std::uint16_t>(cfg.canopen.heartbeat_period_ms);
  bc.bootup_timeout_ns = static_cast<std::int64_t>(cfg.canopen.boot_timeout_ms) * kMs;
  bc.sdo.timeout_ns = static_cast<std::int64_t>(cfg.canopen.sdo_timeout_ms) * kMs;
  if (eds != nullptr) canopen::apply_eds_facts(bc, *eds, sn.eds_file);
  return bc;
}

AxisBootConfig make_boot_config(const DaemonConfig& cfg, const AxisConfig& axis, const canopen::EdsFile* eds) {
  AxisBootConfig b;
  const CstPdoLayout layout = make_cst_pdo_layout(axis);
  canopen::BootConfig& bc = b.sequence;
  bc.node_id = axis.node_id;
  bc.expected_device_type = axis.identity.device_type;
  bc.identity.vendor_id = axis.identity.vendor_id;
  bc.identity.product_code = axis.identity.product_code;
  bc.identity.revision = axis.identity.revision;
  canopen::PdoConfig rpdo1;
  rpdo1.direction = canopen::PdoDirection::rpdo;
  rpdo1.number = 1;
  rpdo1.cob_id = layout.rpdo1_cob;
  rpdo1.transmission_type = canopen::kTransmissionSync1;
  rpdo1.mapping = layout.rpdo1;
  canopen::PdoConfig tpdo1;
  tpdo1.direction = canopen::PdoDirection::tpdo;
  tpdo1.number = 1;
  tpdo1.cob_id = layout.tpdo1_cob;
  tpdo1.transmission_type = canopen::kTransmissionSync1;
  tpdo1.mapping = layout.tpdo1;
  bc.pdos = {rpdo1, tpdo1};
  if (layout.has_tpdo2()) {
    // TPDO2 = the counter of the SYNC on which TPDO1's values were sampled (when mapped), and what did
    // not fit TPDO1 (the sensor, 0x6077), every SYNC.
    canopen::PdoConfig tpdo2;
    tpdo2.direction = canopen::PdoDirection::tpdo;
    tpdo2.number = 2;
    tpdo2.cob_id = layout.tpdo2_cob;
    tpdo2.transmission_type = canopen::kTransmissionSync1;
    tpdo2.mapping = layout.tpdo2;
    bc.pdos.push_back(tpdo2);
  }
  bc.sync_counter_overflow = cfg.cycle.sync_counter_overflow;
  bc.cycle_period_us = cfg.cycle.period_us;
  bc.heartbeat_producer_ms = static_cast<std::uint16_t>(cfg.canopen.heartbeat_period_ms);
  bc.mode_of_operation = canopen::kModeCyclicSyncTorque;
  bc.bootup_timeout_ns = static_cast<std::int64_t>(cfg.canopen.boot_timeout_ms) * kMs;
  bc.sdo.timeout_ns = static_cast<std::int64_t>(cfg.canopen.sdo_timeout_ms) * kMs;
  // The drive supervises the master's heartbeat (sent by the RT loop) and reacts with 0x6007.
  bc.master_node_id = cfg.canopen.master_heartbeat_ms != 0 ? cfg.canopen.master_node_id : std::uint8_t{0};
  bc.heartbeat_consumer_ms = static_cast<std::uint16_t>(cfg.canopen.drive_consumer_ms);
  bc.abort_connection_option = cfg.canopen.abort_connection_option;
  bc.require_heartbeat_consumer = cfg.canopen.require_heartbeat_consumer;
  // Max torque 0x6072, read back; the configuration's own writes; the EDS's absent objects.
  bc.max_torque_permille = axis.scaling.max_torque_permille;
  std::size_t k = 0;
  while (k < cfg.axes.size() && &cfg.axes[k] != &axis) ++k;
  const std::string ax = "axes[" + std::to_string(k < cfg.axes.size() ? k : 0) + "]";
  for (std::size_t j = 0; j < axis.sdo.size(); ++j) {
    const SdoWriteConfig& w = axis.sdo[j];
    canopen::BootSdoWrite bw;
    bw.index = w.index;
    bw.subindex = w.subindex;
    const auto raw = static_cast<std::uint64_t>(w.value);
    for (std::uint8_t i = 0; i < w.bytes; ++i) bw.value.push_back(static_cast<std::uint8_t>(raw >> (8 * i)));
    bw.shown = w.value;
    bw.label = ax + ".sdo[" + std::to_string(j) + "] (" + cfg.file + ":" + std::to_string(w.line) + ")";
    bc.sdo_writes.push_back(std::move(bw));
  }
  if (eds != nullptr) canopen::apply_eds_facts(bc, *eds, axis.eds_file);
  b.rated_torque_index = cia402::kObjRatedTorque;
  b.rated_torque_subindex = 0;
  b.rated_torque_nm = axis.scaling.rated_torque_nm;
  // torque_scaling: which object holds the rated torque (or current), in which unit.
  const AxisScaling& sc = axis.scaling;
  switch (sc.rated_from) {
    case AxisScaling::RatedFrom::object:
      b.rated_torque_index = sc.rated_object_index;
      b.rated_torque_subindex = sc.rated_object_subindex;
      b.rated_nm_per_unit = sc.rated_object_unit_nm;
      b.rated_torque_nm = sc.rated_given ? sc.rated_torque_nm : 0.0;
      break;
    case AxisScaling::RatedFrom::current:
      b.rated_torque_index = sc.rated_current_index;
      b.rated_torque_subindex = sc.rated_current_subindex;
      b.rated_nm_per_unit = sc.rated_current_unit_a * sc.torque_constant_nm_per_a;
      b.rated_what = "rated current";
      b.rated_torque_nm = 0.0;
      break;
    case AxisScaling::RatedFrom::config:
      b.upload_rated = false;
      break;
  }
  return b;
}

bool rated_torque_matches(const AxisBootConfig& b, double drive_rated_nm) {
  if (b.rated_torque_nm <= 0.0) return true;
  return !(std::abs(drive_rated_nm - b.rated_torque_nm) > b.rated_torque_tolerance * b.rated_torque_nm);
}

double rated_torque_from_upload(const AxisBootConfig& b, const AxisConfig& axis, std::uint64_t raw, std::string& why) {
  char o[16];
  std::snprintf(o, sizeof o, "0x%04X:%02X", b.rated_torque_index, b.rated_torque_subindex);
  const double nm = static_cast<double>(raw) * b.rated_nm_per_unit;
  why.clear();
  if (raw == 0) {
    why = std::string("drive's ") + b.rated_what + " " + o +
          " is 0: 0x6071 would have no scale; set it through the axis' sdo: list (in the unit "
          "torque_scaling states) or use torque_scaling.rated_from: config";
  } else if (!rated_torque_matches(b, nm)) {
    char m[256];
    std::snprintf(m, sizeof m, "drive's rated torque %s = %.6g Nm differs from limits.rated_torque_nm = %.6g Nm",
                  o, nm, b.rated_torque_nm);
    why = m;
  } else {
    why = torque_scaling_problem(axis, nm);
    if (!why.empty()) why = std::string("with the drive's ") + b.rated_what + " " + o + ": " + why;
  }
  return nm;
}

}  // namespace hdtorque::daemon
