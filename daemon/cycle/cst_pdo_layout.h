// CstPdoLayout: the process data of one axis in cyclic synchronous torque mode, described once and
// used both to write the PDO mapping at start-up (boot_config.h) and to decode / pack the frames in
// the RT cycle (cycle.h).
//
//   TPDO1 (drive -> master, every SYNC, COB-ID axes[].pdo.tpdo_cob_id or 0x180 + node), <= 8 bytes:
//     0x6041:00 statusword      U16
//     sensor torque object      I16|U16|I32|U32 (pdo.torque_sensor_index:subindex, _bits, _signed)
//                               y = raw · sensors.torque_nm_per_lsb + sensors.offset_nm − tare  [output Nm]
//       — only when statusword + sensor + position fit 64 bits; else the sensor is in TPDO2
//     position object           I32|I16 (pdo.position_index:subindex, _bits; default 0x6064:00 I32)
//                               counts of pdo.position_side (the cycle unwraps them and hands the
//                               law motor counts: output counts × gear ratio)
//     0x6077:00 torque actual   I16, ‰ of the rated torque (pdo.torque_actual, when it fits)
//   TPDO2 (with a sample counter, a sensor that did not fit TPDO1, or 0x6077 that did not; every
//          SYNC, COB-ID sample_counter_cob_id or 0x280 + node), <= 8 bytes:
//     sample counter object     U8    counter of the SYNC on which the values were sampled (when mapped)
//     sensor torque object            (when not in TPDO1)
//     0x6077:00 torque actual   I16   (when pdo.torque_actual and not in TPDO1)
//   RPDO1 (master -> drive, COB-ID axes[].pdo.rpdo_cob_id or 0x200 + node), 4 bytes:
//     0x6040:00 controlword     U16
//     0x6071:00 target torque   I16   round(u / step), clamped to the I16 range, where
//                               step = rated (motor side) · gear ratio · efficiency / 1000 [output Nm per ‰]
//                               (u in output Nm; step 0 = not known yet: 0 is sent)
//   sensor node TPDO (axes[].sensor_node: a CiA 404 amplifier on its own node, every SYNC, COB-ID
//          sensor_node.tpdo_cob_id or 0x180 + its node id), 2 or 4 bytes:
//     AI process value          I16|U16|I32|U32 (sensor_node.object, bits, signed; default 0x9130:01)
//                               y = raw · scale + offset − tare [output Nm]; TPDO1/TPDO2 then carry no sensor
// A sample is complete when every TPDO of the axis arrived (cycle.h), the sensor node's included.
//
// Receive rule of the cycle (unchanged from before this layout existed): a frame on a TPDO's COB-ID
// shorter than the mapping is not that TPDO; bytes beyond the mapping are ignored.
// The *_from_rt codecs allocate nothing (canopen::pdo_pack / pdo_unpack on the mappings here).
#pragma once

#include <cstdint>
#include <vector>

#include "common/rt_annotations.h"
#include "drivers/can/can_frame.h"
#include "drivers/canopen/pdo.h"

namespace hdtorque::daemon {

struct CstPdoLayout {
  // Entry positions in the mappings below.
  static constexpr std::size_t kTpdo1Statusword = 0;
  static constexpr std::size_t kRpdo1Controlword = 0, kRpdo1TargetTorque = 1;
  static constexpr std::uint8_t kNone = 0xFF;

  canopen::PdoMapping tpdo1, tpdo2, rpdo1;  // tpdo2.count == 0 when TPDO1 carries everything
  std::uint32_t tpdo1_cob = 0, tpdo2_cob = 0, rpdo1_cob = 0;  // tpdo2_cob 0 without TPDO2
  // The sensor node's TPDO (sensor_pdo == kSensorNodePdo); count 0 without a sensor node.
  static constexpr std::uint8_t kSensorNodePdo = 3;
  canopen::PdoMapping sensor_tpdo;
  std::uint32_t sensor_cob = 0;
  // Where the values are: TPDO (1 or 2, or kSensorNodePdo) and entry.
  std::uint8_t sensor_pdo = 1, sensor_entry = 1;
  std::uint8_t position_entry = 2;            // in TPDO1
  std::uint8_t counter_entry = kNone;         // in TPDO2 (entry 0) with a sample counter
  std::uint8_t actual_pdo = 0, actual_entry = kNone;  // 0x6077: pdo 0 = not mapped
  std::uint8_t sensor_bits = 16;
  bool sensor_signed = true;
  std::uint8_t position_bits = 32;
  double sensor_nm_per_lsb = 0.01;  // sensor scale
  double sensor_offset_nm = 0.0;    // sensors.offset_nm
  double tare_nm = 0.0;             // subtracted from the sensor (hdtorquectl tare)
  // Rated torque at the output: motor rated torque · gear ratio · efficiency (0x6071 is in ‰ of
  // it, one step = rated_output_nm / 1000); 0 = not known yet (target torque 0).
  double rated_output_nm = 100.0;

  bool has_sample_counter() const noexcept { return counter_entry != kNone; }
  bool has_tpdo2() const noexcept { return tpdo2.count != 0; }
  bool has_sensor_node() const noexcept { return sensor_tpdo.count != 0; }
  // Every COB-ID the cycle receives for this axis (TPDO1[, TPDO2][, the sensor node's TPDO]): the
  // RT socket's filter is built from it. Non-RT.
  std::vector<std::uint32_t> received_cob_ids() const;
};

// What one sample (TPDO1, and TPDO2 when the layout has one) carries, raw and scaled.
struct Tpdo1Sample {
  std::uint16_t statusword = 0;
  double sensor_torque_nm = 0.0;      // raw · lsb + offset − tare
  std::int32_t position_counts = 0;   // sign-extended from position_bits
  double torque_actual_nm = 0.0;      // 0x6077 in output Nm (0 when not mapped)
};

// TPDO1 of this layout? (COB-ID and at least the mapped length; RTR and error frames are not.)
bool is_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept HDT_NONBLOCKING;
// TPDO2 of this layout? Always false without TPDO2.
bool is_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept HDT_NONBLOCKING;
// Decodes a frame for which is_tpdo1_from_rt() holds (and, when the layout has a TPDO2, `t2`, for
// which is_tpdo2_from_rt() holds); false (out untouched) otherwise.
bool decode_tpdo1_from_rt(const CstPdoLayout& l, const can::CanFrame& f, Tpdo1Sample& out) noexcept HDT_NONBLOCKING;
bool decode_sample_from_rt(const CstPdoLayout& l, const can::CanFrame& t1, const can::CanFrame* t2,
                           Tpdo1Sample& out) noexcept HDT_NONBLOCKING;
// The sensor node's TPDO of this layout? Always false without a sensor node.
bool is_sensor_tpdo_from_rt(const CstPdoLayout& l, const can::CanFrame& f) noexcept HDT_NONBLOCKING;
// Its torque (raw · scale + offset − tare, output Nm) for a frame for which is_sensor_tpdo_from_rt()
// holds; false (out untouched) otherwise. With a sensor node decode_sample_from_rt() leaves
// Tpdo1Sample::sensor_torque_nm at 0: the sensor is this frame's.
bool decode_sensor_tpdo_from_rt(const CstPdoLayout& l, const can::CanFrame& f, double& sensor_nm) noexcept HDT_NONBLOCKING;
// The sample counter of a frame for which is_tpdo2_from_rt() holds; false otherwise or without counter.
bool decode_tpdo2_from_rt(const CstPdoLayout& l, const can::CanFrame& f, std::uint8_t& counter) noexcept HDT_NONBLOCKING;
// Target torque [‰ of the rated torque] for a command u [output Nm]: round, clamp to the I16 range.
std::int16_t target_torque_permille_from_rt(const CstPdoLayout& l, double u_nm) noexcept HDT_NONBLOCKING;
// RPDO1 (id, length, data) with controlword and the command u [output Nm].
void pack_rpdo1_from_rt(const CstPdoLayout& l, std::uint16_t controlword, double u_nm,
                        can::CanFrame& out) noexcept HDT_NONBLOCKING;

}  // namespace hdtorque::daemon
