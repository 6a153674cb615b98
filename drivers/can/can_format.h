// candump-style text for one frame, for logs and tests, character for character what
// `candump IFACE` (can-utils) prints without options:
//
//   "  vcan0  701   [1]  05"
//   "  vcan0  12345678   [2]  01 02"       29-bit identifier
//   "  vcan0  123   [0]  remote request"   remote frame
//   "  vcan0  20000004   [8]  00 04 00 00 00 00 00 00"   error frame (class bits | CAN_ERR_FLAG)
//
// candump right-aligns the interface name to the longest name it listens on (iface_width) and,
// once it has seen a 29-bit frame, indents 11-bit identifiers to line up with them (indent_sff).
// format_candump_to is allocation-free (RT-safe); format_candump returns a std::string.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "drivers/can/can_frame.h"

namespace hdtorque::can {

struct CandumpStyle {
  std::size_t iface_width = 0;  // minimum width of the right-aligned interface name
  bool indent_sff = false;      // "       701" instead of "701"
};

// Longest line: 2 + 15 (IFNAMSIZ-1) + 2 + 8 + 3 + 3 + 2 + 8*3 = 59 characters, plus NUL.
inline constexpr std::size_t kCandumpMaxLine = 64;

// Writes the line (NUL-terminated, truncated to cap-1) into buf; returns its length without NUL.
std::size_t format_candump_to(char* buf, std::size_t cap, std::string_view iface, const CanFrame& frame,
                              const CandumpStyle& style = {}) noexcept;
std::string format_candump(std::string_view iface, const CanFrame& frame, const CandumpStyle& style = {});

}  // namespace hdtorque::can
