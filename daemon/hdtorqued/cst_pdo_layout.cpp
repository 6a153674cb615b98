#include "daemon/hdtorqued/cst_pdo_layout.h"

#include <algorithm>
#include <cmath>

#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

CstPdoLayout make_cst_pdo_layout(const AxisConfig& axis) {
  CstPdoLayout l;
  l.tpdo1.add(cia402::kObjStatusword, 0, 16);
  l.tpdo1.add(axis.pdo.torque_sensor_index, axis.pdo.torque_sensor_subindex, 16);
  l.tpdo1.add(cia402::kObjPositionActualValue, 0, 32);
  l.rpdo1.add(cia402::kObjControlword, 0, 16);
  l.rpdo1.add(cia402::kObjTargetTorque, 0, 16);
  l.tpdo1_cob = axis.tpdo_cob();
  l.rpdo1_cob = axis.rpdo_cob();
  if (axis.sample_counter_mapped()) {
    l.tpdo2.add(axis.pdo.sample_counter_index, axis.pdo.sample_counter_subindex, 8);
    l.tpdo2_cob = axis.sample_counter_cob();
  }
  l.sensor_nm_per_lsb = axis.scaling.sensor_nm_per_lsb;
  l.rated_torque_nm = axis.scaling.rated_torque_nm;
  return l;
}

namespace {
bool is_pdo(const canopen::PdoMapping& m, std::uint32_t cob, const can::CanFrame& f) noexcept {
  return m.count != 0 && !f.error && !f.rtr && f.id == cob && f.len >= m.frame_length();
}

// pdo_unpack() of the mapped head of the frame (longer frames: the rest is ignored).
bool unpack_head(const canopen::PdoMapping& m, const can::CanFrame& f, std::uint64_t* values) noexcept {
  can::CanFrame head = f;
  head.len = m.frame_length();
  return canopen::pdo_unpack(m, head, {values, m.count});
}
}  // namespace

bool is_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept {
  return is_pdo(l.tpdo1, l.tpdo1_cob, f);
}

bool is_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept {
  return is_pdo(l.tpdo2, l.tpdo2_cob, f);
}

bool decode_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f, Tpdo1Sample& out) noexcept {
  std::uint64_t v[canopen::kPdoMaxEntries] = {};
  if (!is_tpdo1_from_rt(l, f) || !unpack_head(l.tpdo1, f, v)) return false;
  out.statusword = static_cast<std::uint16_t>(v[CstPdoLayout::kTpdo1Statusword]);
  out.sensor_torque_nm = static_cast<double>(canopen::sign_extend(v[CstPdoLayout::kTpdo1SensorTorque], 16)) *
                         l.sensor_nm_per_lsb;
  out.position_counts = static_cast<std::int32_t>(canopen::sign_extend(v[CstPdoLayout::kTpdo1Position], 32));
  return true;
}

bool decode_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f, std::uint8_t& counter) noexcept {
  std::uint64_t v[canopen::kPdoMaxEntries] = {};
  if (!is_tpdo2_from_rt(l, f) || !unpack_head(l.tpdo2, f, v)) return false;
  counter = static_cast<std::uint8_t>(v[0]);
  return true;
}

std::int16_t target_torque_permille_from_rt(const CstPdoLayout& l, double u_nm) noexcept {
  const double permille = std::clamp(std::round(u_nm / l.rated_torque_nm * 1000.0), -32768.0, 32767.0);
  return static_cast<std::int16_t>(permille);
}

void pack_rpdo1_from_rt(const CstPdoLayout& l, std::uint16_t controlword, double u_nm, can::CanFrame& out) noexcept {
  std::uint64_t v[2] = {};
  v[CstPdoLayout::kRpdo1Controlword] = controlword;
  v[CstPdoLayout::kRpdo1TargetTorque] =
      static_cast<std::uint16_t>(target_torque_permille_from_rt(l, u_nm));
  out.id = l.rpdo1_cob;
  (void)canopen::pdo_pack(l.rpdo1, v, out);  // the layout's own mapping: always valid
}

}  // namespace hdtorque::daemon
