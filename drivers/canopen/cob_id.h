// COB-ID conventions of the CiA 301 predefined connection set, and frame classification.
//
// 11-bit identifier = function code (4 bits) << 7 | node id (7 bits):
//   0x000 NMT command            0x080 SYNC (node 0)         0x080+n EMCY
//   0x180+n TPDO1  0x200+n RPDO1  0x280+n TPDO2  0x300+n RPDO2  0x380+n TPDO3  0x400+n RPDO3
//   0x480+n TPDO4  0x500+n RPDO4  0x580+n SDO server->client  0x600+n SDO client->server
//   0x700+n NMT error control (boot-up, heartbeat)
// "TPDO"/"RPDO" are named from the device's point of view (TPDO: device transmits).
// PDO and EMCY COB-ID objects (0x1400.., 0x1800.., 0x1014) carry flags: bit 31 = "not valid"
// (PDO disabled), bit 30 = no RTR allowed, bit 29 = 29-bit frame. All functions are pure and RT-safe.
#pragma once

#include <cstdint>

#include "drivers/can/can_frame.h"

namespace hdtorque::canopen {

inline constexpr std::uint32_t kCobNmt = 0x000;
inline constexpr std::uint32_t kCobSync = 0x080;
inline constexpr std::uint32_t kCobEmcyBase = 0x080;
inline constexpr std::uint32_t kCobTpdo1Base = 0x180;
inline constexpr std::uint32_t kCobRpdo1Base = 0x200;
inline constexpr std::uint32_t kCobSdoTxBase = 0x580;  // server -> client (answers)
inline constexpr std::uint32_t kCobSdoRxBase = 0x600;  // client -> server (requests)
inline constexpr std::uint32_t kCobHeartbeatBase = 0x700;

inline constexpr std::uint32_t kCobIdInvalidBit = 0x80000000u;  // bit 31: PDO/EMCY disabled
inline constexpr std::uint32_t kCobIdNoRtrBit = 0x40000000u;    // bit 30: no RTR on this PDO
inline constexpr std::uint32_t kCobIdFrameBit = 0x20000000u;    // bit 29: 29-bit identifier
inline constexpr std::uint32_t kCobIdMask11 = 0x7FFu;

constexpr bool valid_node_id(unsigned node) { return node >= 1 && node <= 127; }

// pdo_number 1..4 (predefined set); other numbers have no default COB-ID.
constexpr std::uint32_t tpdo_cob_id(unsigned pdo_number, std::uint8_t node) {
  return 0x180u + 0x100u * (pdo_number - 1u) + node;
}
constexpr std::uint32_t rpdo_cob_id(unsigned pdo_number, std::uint8_t node) {
  return 0x200u + 0x100u * (pdo_number - 1u) + node;
}
constexpr std::uint32_t emcy_cob_id(std::uint8_t node) { return kCobEmcyBase + node; }
constexpr std::uint32_t sdo_tx_cob_id(std::uint8_t node) { return kCobSdoTxBase + node; }
constexpr std::uint32_t sdo_rx_cob_id(std::uint8_t node) { return kCobSdoRxBase + node; }
constexpr std::uint32_t heartbeat_cob_id(std::uint8_t node) { return kCobHeartbeatBase + node; }

enum class FrameKind : std::uint8_t {
  nmt,                // 0x000
  sync,               // 0x080
  emcy,               // 0x081..0x0FF
  time,               // 0x100
  tpdo,               // 0x180.., 0x280.., 0x380.., 0x480.. (+ node)
  rpdo,               // 0x200.., 0x300.., 0x400.., 0x500.. (+ node)
  sdo_tx,             // 0x581..0x5FF (server answers)
  sdo_rx,             // 0x601..0x67F (client requests)
  nmt_error_control,  // 0x701..0x77F (boot-up / heartbeat)
  unknown,            // anything else (extended, RTR, error frames, LSS, ...)
};

struct FrameClass {
  FrameKind kind = FrameKind::unknown;
  std::uint8_t node = 0;        // 0 for NMT/SYNC/TIME
  std::uint8_t pdo_number = 0;  // 1..4 for Tpdo/Rpdo in the predefined set
};

// Classifies by the predefined connection set. RT-safe.
FrameClass classify(const can::CanFrame& f);

const char* frame_kind_name(FrameKind k);

}  // namespace hdtorque::canopen
