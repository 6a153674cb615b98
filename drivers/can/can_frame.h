// CanFrame: one classic CAN 2.0 frame as the project passes it around.
//
// Independent of the socket layer so that codecs, the virtual drive and fuzzers use it
// without a bus. `timestamp_ns` is the kernel receive time (CLOCK_REALTIME-based SO_TIMESTAMPNS
// or 0 when not known); it is never used for control decisions, only for logs and statistics.
#pragma once

#include <array>
#include <cstdint>

namespace hdtorque::can {

struct CanFrame {
  std::uint32_t id = 0;          // 11-bit (or 29-bit when extended) identifier, no flag bits
  std::uint8_t len = 0;          // data length 0..8
  std::array<std::uint8_t, 8> data{};
  bool extended = false;         // 29-bit identifier
  bool rtr = false;              // remote transmission request
  bool error = false;            // kernel error frame (CAN_ERR_FLAG); id holds the error class
  std::int64_t timestamp_ns = 0;
};

inline bool operator==(const CanFrame& a, const CanFrame& b) {
  if (a.id != b.id || a.len != b.len || a.extended != b.extended || a.rtr != b.rtr || a.error != b.error) {
    return false;
  }
  for (std::uint8_t i = 0; i < a.len && i < 8; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

}  // namespace hdtorque::can
