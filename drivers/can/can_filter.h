// CanFilter: one kernel receive filter (CAN_RAW_FILTER), built from what a caller means.
//
// The kernel passes a received frame when (frame.can_id & mask) == (filter.can_id & mask), or the
// opposite when the filter is inverted (CAN_INV_FILTER); several filters are OR-ed. The builders
// below always put the frame-format bit (CAN_EFF_FLAG) into the mask, so an 11-bit filter never
// passes a 29-bit frame with the same low bits, and put CAN_RTR_FLAG into the mask unless remote
// frames are wanted too.
//
// All functions here are pure and allocate nothing.
#pragma once

#include <linux/can.h>

#include <cstdint>

#include "drivers/can/can_frame.h"

namespace hdtorque::can {

struct CanFilter {
  std::uint32_t id = 0;       // identifier bits to compare (no flag bits)
  std::uint32_t mask = 0;     // identifier bits that must match (no flag bits); 0 = any id
  bool extended = false;      // match 29-bit (true) or 11-bit (false) frames
  bool remote_too = false;    // also pass remote (RTR) frames with a matching id
  bool invert = false;        // pass what does NOT match

  // Exactly one identifier.
  static constexpr CanFilter exact(std::uint32_t id, bool extended = false) noexcept {
    return CanFilter{id, extended ? CAN_EFF_MASK : CAN_SFF_MASK, extended, false, false};
  }
  // Identifiers equal to `id` in the bits set in `mask`, e.g. masked(0x180, 0x780): every TPDO1
  // (0x181..0x1FF), masked(0x700, 0x780): every heartbeat.
  static constexpr CanFilter masked(std::uint32_t id, std::uint32_t mask, bool extended = false) noexcept {
    return CanFilter{id, mask, extended, false, false};
  }
  // Every frame of one format (all 11-bit or all 29-bit identifiers), data and remote.
  static constexpr CanFilter all_of_format(bool extended) noexcept {
    return CanFilter{0, 0, extended, true, false};
  }
};

// The kernel's struct can_filter for f.
struct can_filter to_kernel_filter(const CanFilter& f) noexcept;

// Whether the kernel would pass `frame` through the single filter `f` (the same arithmetic as
// net/can/af_can.c; for tests and for documenting a configuration). Error frames never match a
// data filter: they are selected by the error mask instead.
bool kernel_filter_passes(const struct can_filter& f, const CanFrame& frame) noexcept;

// The can_id the kernel sees for a frame (identifier plus EFF/RTR/ERR flag bits).
canid_t kernel_can_id(const CanFrame& frame) noexcept;

}  // namespace hdtorque::can
