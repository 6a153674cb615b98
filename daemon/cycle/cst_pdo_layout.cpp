#include "daemon/cycle/cst_pdo_layout.h"

#include <algorithm>
#include <cmath>

#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

std::vector<std::uint32_t> CstPdoLayout::received_cob_ids() const {
  std::vector<std::uint32_t> ids = {tpdo1_cob};
  if (has_tpdo2()) ids.push_back(tpdo2_cob);
  if (has_sensor_node()) ids.push_back(sensor_cob);
  return ids;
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

bool decode_sample_from_rt(const CstPdoLayout& l, const can::CanFrame& t1, const can::CanFrame* t2,
                           Tpdo1Sample& out) noexcept {
  std::uint64_t v1[canopen::kPdoMaxEntries] = {};
  std::uint64_t v2[canopen::kPdoMaxEntries] = {};
  if (!is_tpdo1_from_rt(l, t1) || !unpack_head(l.tpdo1, t1, v1)) return false;
  if (l.has_tpdo2() && (l.sensor_pdo == 2 || l.actual_pdo == 2)) {
    if (t2 == nullptr || !is_tpdo2_from_rt(l, *t2) || !unpack_head(l.tpdo2, *t2, v2)) return false;
  }
  out.statusword = static_cast<std::uint16_t>(v1[CstPdoLayout::kTpdo1Statusword]);
  if (l.sensor_pdo == CstPdoLayout::kSensorNodePdo) {
    out.sensor_torque_nm = 0.0;  // the sensor node's TPDO carries it (decode_sensor_tpdo_from_rt)
  } else {
    const std::uint64_t sraw = l.sensor_pdo == 2 ? v2[l.sensor_entry] : v1[l.sensor_entry];
    const double sensor = l.sensor_signed ? static_cast<double>(canopen::sign_extend(sraw, l.sensor_bits))
                                          : static_cast<double>(sraw);
    out.sensor_torque_nm = sensor * l.sensor_nm_per_lsb + l.sensor_offset_nm - l.tare_nm;
  }
  out.position_counts =
      static_cast<std::int32_t>(canopen::sign_extend(v1[l.position_entry], l.position_bits));
  out.torque_actual_nm = 0.0;
  if (l.actual_pdo != 0) {
    const std::uint64_t araw = l.actual_pdo == 2 ? v2[l.actual_entry] : v1[l.actual_entry];
    out.torque_actual_nm = static_cast<double>(canopen::sign_extend(araw, 16)) * l.rated_output_nm / 1000.0;
  }
  return true;
}

bool is_sensor_tpdo_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept {
  return is_pdo(l.sensor_tpdo, l.sensor_cob, f);
}

bool decode_sensor_tpdo_from_rt(const CstPdoLayout& l, const can::CanFrame& f, double& sensor_nm) noexcept {
  std::uint64_t v[canopen::kPdoMaxEntries] = {};
  if (!is_sensor_tpdo_from_rt(l, f) || !unpack_head(l.sensor_tpdo, f, v)) return false;
  const double raw = l.sensor_signed ? static_cast<double>(canopen::sign_extend(v[0], l.sensor_bits))
                                     : static_cast<double>(v[0]);
  sensor_nm = raw * l.sensor_nm_per_lsb + l.sensor_offset_nm - l.tare_nm;
  return true;
}

bool decode_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f, Tpdo1Sample& out) noexcept {
  return decode_sample_from_rt(l, f, nullptr, out);
}

bool decode_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f, std::uint8_t& counter) noexcept {
  std::uint64_t v[canopen::kPdoMaxEntries] = {};
  if (!l.has_sample_counter() || !is_tpdo2_from_rt(l, f) || !unpack_head(l.tpdo2, f, v)) return false;
  counter = static_cast<std::uint8_t>(v[l.counter_entry]);
  return true;
}

std::int16_t target_torque_permille_from_rt(const CstPdoLayout& l, double u_nm) noexcept {
  if (!(l.rated_output_nm > 0.0) || !std::isfinite(u_nm)) return 0;  // scale unknown: no torque
  const double permille = std::clamp(std::round(u_nm / l.rated_output_nm * 1000.0), -32768.0, 32767.0);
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
