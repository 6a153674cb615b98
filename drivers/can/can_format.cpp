#include "drivers/can/can_format.h"

#include <linux/can.h>

#include <algorithm>

namespace hdtorque::can {
namespace {

constexpr char kHex[] = "0123456789ABCDEF";

// A bounded writer that never overruns buf and always leaves room for the NUL.
struct LineWriter {
  char* buf;
  std::size_t cap;
  std::size_t len = 0;
  void put(char c) noexcept {
    if (len + 1 < cap) buf[len] = c;
    ++len;
  }
  void put(std::string_view s) noexcept {
    for (char c : s) put(c);
  }
  void hex(std::uint32_t v, int digits) noexcept {
    for (int i = digits - 1; i >= 0; --i) put(kHex[(v >> (4 * i)) & 0xFu]);
  }
  std::size_t finish() noexcept {
    if (cap == 0) return 0;
    const std::size_t n = std::min(len, cap - 1);
    buf[n] = '\0';
    return n;
  }
};

}  // namespace

std::size_t format_candump_to(char* buf, std::size_t cap, std::string_view iface, const CanFrame& frame,
                              const CandumpStyle& style) noexcept {
  LineWriter w{buf, cap};
  w.put("  ");
  for (std::size_t i = iface.size(); i < style.iface_width; ++i) w.put(' ');
  w.put(iface);
  w.put("  ");
  if (frame.error) {
    w.hex((frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG, 8);
  } else if (frame.extended) {
    w.hex(frame.id & CAN_EFF_MASK, 8);
  } else {
    if (style.indent_sff) w.put("     ");
    w.hex(frame.id & CAN_SFF_MASK, 3);
  }
  const std::uint8_t len = std::min<std::uint8_t>(frame.len, 8);
  w.put("   [");
  w.put(static_cast<char>('0' + len));
  w.put("] ");
  if (frame.rtr && !frame.error) {
    w.put(" remote request");
    return w.finish();
  }
  for (std::uint8_t i = 0; i < len; ++i) {
    w.put(' ');
    w.hex(frame.data[i], 2);
  }
  if (frame.error) w.put("   ERRORFRAME");
  return w.finish();
}

std::string format_candump(std::string_view iface, const CanFrame& frame, const CandumpStyle& style) {
  char line[kCandumpMaxLine + 16];
  const std::size_t n = format_candump_to(line, sizeof line, iface, frame, style);
  return std::string(line, n);
}

}  // namespace hdtorque::can
