// CstPdoLayout: the process data of one axis in cyclic synchronous torque mode, described once and
// used both to write the PDO mapping at start-up (boot_config.h) and to decode / pack the frames in
// the RT cycle (cycle.h).
//
//   TPDO1 (drive -> master, every SYNC, COB-ID axes[].pdo.tpdo_cob_id or 0x180 + node), 8 bytes:
//     0x6041:00 statusword      U16
//     sensor torque object      I16   y = raw · sensors.torque_nm_per_lsb            [Nm]
//       (axes[].pdo.torque_sensor_index:subindex)
//     0x6064:00 position        I32   motor counts (the cycle accumulates wrap-safe differences)
//   TPDO2 (only with axes[].pdo.sample_counter_index; every SYNC, COB-ID sample_counter_cob_id or
//          0x280 + node), 1 byte:
//     sample counter object     U8    counter of the SYNC on which TPDO1's values were sampled
//   RPDO1 (master -> drive, COB-ID axes[].pdo.rpdo_cob_id or 0x200 + node), 4 bytes:
//     0x6040:00 controlword     U16
//     0x6071:00 target torque   I16   round(u / rated · 1000), clamped to the I16 range  [‰ of 0x6076]
//
// Receive rule of the cycle (unchanged from before this layout existed): a frame on a TPDO's COB-ID
// shorter than the mapping is not that TPDO; bytes beyond the mapping are ignored.
// The *_from_rt codecs allocate nothing (canopen::pdo_pack / pdo_unpack on the mappings here).
#pragma once

#include <cstdint>

#include "common/rt_annotations.h"
#include "daemon/hdtorqued/daemon_config.h"
#include "drivers/can/can_frame.h"
#include "drivers/canopen/pdo.h"

namespace hdtorque::daemon {

struct CstPdoLayout {
  // Entry positions in the mappings below.
  static constexpr std::size_t kTpdo1Statusword = 0, kTpdo1SensorTorque = 1, kTpdo1Position = 2;
  static constexpr std::size_t kRpdo1Controlword = 0, kRpdo1TargetTorque = 1;

  canopen::PdoMapping tpdo1, tpdo2, rpdo1;  // tpdo2.count == 0 without a sample counter
  std::uint32_t tpdo1_cob = 0, tpdo2_cob = 0, rpdo1_cob = 0;  // tpdo2_cob 0 without a sample counter
  double sensor_nm_per_lsb = 0.01;  // TPDO1 sensor torque scale
  double rated_torque_nm = 100.0;   // RPDO1 target torque is in ‰ of it (0x6076)

  bool has_sample_counter() const noexcept { return tpdo2.count != 0; }
};

// The layout of one configured axis. Non-RT (set-up).
CstPdoLayout make_cst_pdo_layout(const AxisConfig& axis);

// What TPDO1 carries, raw and scaled.
struct Tpdo1Sample {
  std::uint16_t statusword = 0;
  double sensor_torque_nm = 0.0;
  std::int32_t position_counts = 0;
};

// TPDO1 of this layout? (COB-ID and at least the mapped length; RTR and error frames are not.)
bool is_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept HDT_NONBLOCKING;
// TPDO2 (sample counter) of this layout? Always false without a sample counter.
bool is_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept HDT_NONBLOCKING;
// Decodes a frame for which is_tpdo1_from_rt() holds; false (out untouched) otherwise.
bool decode_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f, Tpdo1Sample& out) noexcept HDT_NONBLOCKING;
// The sample counter of a frame for which is_tpdo2_from_rt() holds; false otherwise.
bool decode_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f, std::uint8_t& counter) noexcept HDT_NONBLOCKING;
// Target torque [‰ of the rated torque] for a command u [Nm]: round, clamp to the I16 range.
std::int16_t target_torque_permille_from_rt(const CstPdoLayout& l, double u_nm) noexcept HDT_NONBLOCKING;
// RPDO1 (id, length, data) with controlword and the command u [Nm].
void pack_rpdo1_from_rt(const CstPdoLayout& l, std::uint16_t controlword, double u_nm,
                        can::CanFrame& out) noexcept HDT_NONBLOCKING;

}  // namespace hdtorque::daemon
