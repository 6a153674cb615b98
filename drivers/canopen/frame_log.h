// Decoded frame log: a pure function CanFrame -> one line of text, so that a debug log and candump
// output explain each other. Examples (candump "605#2F60600000000000" etc.):
//   0x000 NMT reset communication -> node 5
//   0x080 SYNC
//   0x705 heartbeat node 5: pre-operational
//   0x605 SDO node 5 request: download 0x6060:00 = 10 (0x0a, expedited 1 byte)
//   0x585 SDO node 5 answer: download 0x6060:00 ok
//   0x585 SDO node 5 answer: abort 0x6060:00 0x06090030 (invalid value for parameter ...)
//   0x085 EMCY node 5: 0x2310 continuous over-current (device output side), register 0x03, mfr 00 ..
// PDOs are shown as raw bytes unless a PdoLogContext names their layout. Non-RT (allocates).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/sdo_abort.h"

namespace hdtorque::canopen {

// Optional PDO layouts to decode: COB-ID -> mapping and field names.
struct PdoLogLayout {
  std::uint32_t cob_id = 0;
  std::string name;                  // "RPDO1 node 5"
  PdoMapping mapping;
  std::vector<std::string> fields;   // "controlword", "target torque [per mille]"
  std::vector<bool> is_signed;
};

std::string describe_frame(const can::CanFrame& f);
std::string describe_frame(const can::CanFrame& f, std::span<const PdoLogLayout> pdos);

// Summary line of a finished transfer: "SDO download 0x6060:00 = 10 -> ok",
// "SDO upload 0x1000:00 -> 0x00020192", "SDO download 0x6060:00 = 10 -> abort 0x06090030 (...)".
std::string describe_sdo_result(bool upload, std::uint16_t index, std::uint8_t sub,
                                std::span<const std::uint8_t> data, const SdoError& err);

// candump-style "605#2F60600000000000" (and the reverse, for tests and tools).
std::string to_candump(const can::CanFrame& f);
bool from_candump(const std::string& text, can::CanFrame& out);

}  // namespace hdtorque::canopen
