#include "daemon/hdtorqued/cycle_binding.h"

#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

CstPdoLayout make_cst_pdo_layout(const AxisConfig& axis) {
  CstPdoLayout l;
  const AxisPdoConfig& p = axis.pdo;
  l.tpdo1.add(cia402::kObjStatusword, 0, 16);
  if (axis.uses_tpdo2()) l.tpdo2_cob = axis.tpdo2_cob();
  if (axis.sample_counter_mapped()) {
    l.counter_entry = static_cast<std::uint8_t>(l.tpdo2.count);
    l.tpdo2.add(p.sample_counter_index, p.sample_counter_subindex, 8);
  }
  if (axis.sensor_node) {
    const SensorNodeConfig& sn = *axis.sensor_node;
    l.sensor_pdo = CstPdoLayout::kSensorNodePdo;
    l.sensor_entry = 0;
    l.sensor_tpdo.add(sn.index, sn.subindex, sn.bits);
    l.sensor_cob = sn.tpdo_cob();
  } else {
    canopen::PdoMapping& sensor_pdo = axis.sensor_in_tpdo2() ? l.tpdo2 : l.tpdo1;
    l.sensor_pdo = axis.sensor_in_tpdo2() ? 2 : 1;
    l.sensor_entry = static_cast<std::uint8_t>(sensor_pdo.count);
    sensor_pdo.add(p.torque_sensor_index, p.torque_sensor_subindex, p.torque_sensor_bits);
  }
  l.position_entry = static_cast<std::uint8_t>(l.tpdo1.count);
  l.tpdo1.add(p.position_index, p.position_subindex, p.position_bits);
  if (p.torque_actual) {
    canopen::PdoMapping& ap = axis.torque_actual_in_tpdo1() ? l.tpdo1 : l.tpdo2;
    l.actual_pdo = axis.torque_actual_in_tpdo1() ? 1 : 2;
    l.actual_entry = static_cast<std::uint8_t>(ap.count);
    ap.add(cia402::kObjTorqueActualValue, 0, 16);
  }
  l.rpdo1.add(cia402::kObjControlword, 0, 16);
  l.rpdo1.add(cia402::kObjTargetTorque, 0, 16);
  l.tpdo1_cob = axis.tpdo_cob();
  l.rpdo1_cob = axis.rpdo_cob();
  l.sensor_bits = axis.sensor_node ? axis.sensor_node->bits : p.torque_sensor_bits;
  l.sensor_signed = axis.sensor_node ? axis.sensor_node->is_signed : p.torque_sensor_signed;
  l.position_bits = p.position_bits;
  l.sensor_nm_per_lsb = axis.scaling.sensor_nm_per_lsb;
  l.sensor_offset_nm = axis.scaling.sensor_offset_nm;
  // Known before the start-up only from the configuration; the service sets the drive's after it.
  l.rated_output_nm = axis.scaling.rated_given ? axis.scaling.rated_output_nm(axis.scaling.rated_torque_nm) : 0.0;
  return l;
}

BusCycleConfig make_bus_cycle_config_non_rt(const DaemonConfig& cfg) {
  BusCycleConfig c;
  c.period_us = cfg.cycle.period_us;
  c.tpdo_deadline_us = cfg.cycle.tpdo_deadline_us;
  c.lockstep = cfg.cycle.lockstep;
  c.lockstep_tpdo_timeout_ms = cfg.cycle.lockstep_tpdo_timeout_ms;
  c.max_missed_tpdos = cfg.cycle.max_missed_tpdos;
  c.sync_counter_overflow = cfg.cycle.sync_counter_overflow;
  c.decimation = cfg.telemetry.decimation;
  c.ramp_ms = cfg.shutdown.ramp_ms;
  c.master_node_id = cfg.canopen.master_node_id;
  c.master_heartbeat_ms = cfg.canopen.master_heartbeat_ms;
  c.off_cycles = cfg.safety.off_cycles;
  c.off_controlword = static_cast<std::uint16_t>(cfg.safety.off_controlword);
  for (const auto& ax : cfg.axes) {
    BusCycleAxisConfig a;
    a.node_id = ax.node_id;
    a.pdo = make_cst_pdo_layout(ax);
    a.torque_limit_nm = ax.scaling.torque_limit_nm;
    a.counts_per_rev = ax.scaling.counts_per_rev;
    a.sample_counter_mapped = ax.sample_counter_mapped();
    a.position_identity = ax.pdo.position_bits == 32 && ax.pdo.position_side == AxisPdoConfig::Side::motor;
    a.counts_scale = ax.pdo.position_side == AxisPdoConfig::Side::output ? ax.scaling.gear_ratio : 1.0;
    a.tare_max_travel_rad = cfg.identification.locked_max_travel_rad;
    c.axes.push_back(a);
  }
  return c;
}

}  // namespace hdtorque::daemon
