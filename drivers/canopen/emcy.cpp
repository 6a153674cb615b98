#include "drivers/canopen/emcy.h"

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

can::CanFrame encode_emcy(const EmcyMessage& m) {
  can::CanFrame f;
  f.id = emcy_cob_id(m.node);
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(m.code & 0xFFu);
  f.data[1] = static_cast<std::uint8_t>(m.code >> 8);
  f.data[2] = m.error_register;
  for (std::size_t i = 0; i < 5; ++i) f.data[3 + i] = m.manufacturer[i];
  return f;
}

std::optional<EmcyMessage> decode_emcy(const can::CanFrame& f) {
  if (f.extended || f.rtr || f.error || f.len != 8) return std::nullopt;
  if (f.id < 0x081 || f.id > 0x0FF) return std::nullopt;
  EmcyMessage m;
  m.node = static_cast<std::uint8_t>(f.id - kCobEmcyBase);
  m.code = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
  m.error_register = f.data[2];
  for (std::size_t i = 0; i < 5; ++i) m.manufacturer[i] = f.data[3 + i];
  return m;
}

namespace {

struct CodeText {
  std::uint16_t code;
  const char* text;
};

// CiA 301 Table 21 and the CiA 402 drive codes (exact codes first in each group).
constexpr CodeText kCodes[] = {
    {0x0000, "error reset or no error"},
    {0x1000, "generic error"},
    {0x2000, "current"},
    {0x2100, "current, device input side"},
    {0x2200, "current inside the device"},
    {0x2300, "current, device output side"},
    {0x2310, "continuous over-current (device output side)"},
    {0x2320, "short circuit/earth leakage (device output side)"},
    {0x2330, "earth leakage (device output side)"},
    {0x2340, "short circuit (device output side)"},
    {0x3000, "voltage"},
    {0x3100, "mains voltage"},
    {0x3200, "voltage inside the device"},
    {0x3210, "DC link over-voltage"},
    {0x3220, "DC link under-voltage"},
    {0x3300, "output voltage"},
    {0x4000, "temperature"},
    {0x4100, "ambient temperature"},
    {0x4200, "device temperature"},
    {0x4210, "excess temperature device"},
    {0x4300, "drive temperature"},
    {0x4310, "excess temperature drive"},
    {0x5000, "device hardware"},
    {0x5500, "device hardware: data storage"},
    {0x6000, "device software"},
    {0x6100, "internal software"},
    {0x6200, "user software"},
    {0x6300, "data set"},
    {0x6320, "parameter error"},
    {0x7000, "additional modules"},
    {0x7100, "power"},
    {0x7110, "brake chopper"},
    {0x7120, "motor"},
    {0x7121, "motor blocked"},
    {0x7200, "measurement circuit"},
    {0x7300, "sensor"},
    {0x7305, "incremental sensor 1 fault"},
    {0x7306, "incremental sensor 2 fault"},
    {0x7310, "speed"},
    {0x7320, "position"},
    {0x7400, "computation circuit"},
    {0x7500, "communication"},
    {0x7600, "data storage"},
    {0x8000, "monitoring"},
    {0x8100, "communication"},
    {0x8110, "CAN overrun (objects lost)"},
    {0x8120, "CAN in error passive mode"},
    {0x8130, "life guard error or heartbeat error"},
    {0x8140, "recovered from bus off"},
    {0x8150, "CAN-ID collision"},
    {0x8200, "protocol error"},
    {0x8210, "PDO not processed due to length error"},
    {0x8220, "PDO length exceeded"},
    {0x8230, "DAM MPDO not processed, destination object not available"},
    {0x8240, "unexpected SYNC data length"},
    {0x8250, "RPDO timeout"},
    {0x8300, "torque control"},
    {0x8311, "excess torque"},
    {0x8400, "velocity speed controller"},
    {0x8500, "position controller"},
    {0x8600, "positioning controller"},
    {0x8611, "following error"},
    {0x8700, "sync controller"},
    {0x8800, "winding controller"},
    {0x9000, "external error"},
    {0xF000, "additional functions"},
    {0xFF00, "device specific"},
};

}  // namespace

const char* emcy_code_text(std::uint16_t code) {
  for (const auto& c : kCodes) {
    if (c.code == code) return c.text;
  }
  const auto c16 = static_cast<std::uint16_t>(code & 0xFFF0u);
  for (const auto& c : kCodes) {
    if (c.code == c16) return c.text;
  }
  const auto c8 = static_cast<std::uint16_t>(code & 0xFF00u);
  for (const auto& c : kCodes) {
    if (c.code == c8) return c.text;
  }
  const auto c4 = static_cast<std::uint16_t>(code & 0xF000u);
  for (const auto& c : kCodes) {
    if (c.code == c4) return c.text;
  }
  return "unknown error code";
}

}  // namespace hdtorque::canopen
