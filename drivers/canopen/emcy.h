// EMCY (CiA 301 §7.2.7): COB-ID 0x080 + node, 8 bytes:
//   [0..1] emergency error code (little endian), [2] error register (0x1001), [3..7] manufacturer.
// Error code 0x0000 = "error reset / no error". Codes are named by emcy_code_text() after the CiA 301
// table and the CiA 402 drive profile codes. Codecs are pure and RT-safe.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "drivers/can/can_frame.h"

namespace hdtorque::canopen {

struct EmcyMessage {
  std::uint8_t node = 0;
  std::uint16_t code = 0;
  std::uint8_t error_register = 0;
  std::array<std::uint8_t, 5> manufacturer{};
};

// Error register bits (0x1001).
inline constexpr std::uint8_t kErrRegGeneric = 0x01;
inline constexpr std::uint8_t kErrRegCurrent = 0x02;
inline constexpr std::uint8_t kErrRegVoltage = 0x04;
inline constexpr std::uint8_t kErrRegTemperature = 0x08;
inline constexpr std::uint8_t kErrRegCommunication = 0x10;
inline constexpr std::uint8_t kErrRegProfile = 0x20;
inline constexpr std::uint8_t kErrRegManufacturer = 0x80;

// A few codes the project uses by name.
inline constexpr std::uint16_t kEmcyNoError = 0x0000;
inline constexpr std::uint16_t kEmcyGeneric = 0x1000;
inline constexpr std::uint16_t kEmcyOverCurrent = 0x2310;
inline constexpr std::uint16_t kEmcyOverVoltage = 0x3210;
inline constexpr std::uint16_t kEmcyOverTemperature = 0x4210;
inline constexpr std::uint16_t kEmcyHeartbeat = 0x8130;      // life guard / heartbeat error
inline constexpr std::uint16_t kEmcyPdoLength = 0x8210;      // PDO not processed: length error
inline constexpr std::uint16_t kEmcyRpdoTimeout = 0x8250;    // RPDO timeout
inline constexpr std::uint16_t kEmcySyncLost = 0x8700;       // sync controller error (CiA 402)
inline constexpr std::uint16_t kEmcyTorqueSensor = 0x7305;   // sensor 1 fault (incremental/torque)

can::CanFrame encode_emcy(const EmcyMessage& m);
// nullopt: not 0x081..0x0FF, RTR, or length != 8.
std::optional<EmcyMessage> decode_emcy(const can::CanFrame& f);

// Text for a code: exact match first, then the class (0xFF00 / 0xF000 masks), e.g.
// 0x2310 -> "continuous over-current (device output side)", 0x2399 -> "current, device output side".
// Never null. RT-safe (static strings).
const char* emcy_code_text(std::uint16_t code);

}  // namespace hdtorque::canopen
