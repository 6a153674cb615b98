// SYNC (CiA 301 §7.2.5): COB-ID 0x080, 0 bytes, or 1 byte = counter 1..max (0x1019 > 1).
// The counter, when used, counts 1, 2, ..., overflow, 1, ... Pure and RT-safe.
#pragma once

#include <cstdint>
#include <optional>

#include "drivers/can/can_frame.h"

namespace hdtorque::canopen {

struct SyncMessage {
  std::optional<std::uint8_t> counter;  // absent: 0-byte SYNC
};

can::CanFrame encode_sync();
can::CanFrame encode_sync(std::uint8_t counter);
// nullopt: not 0x080 / RTR / length not 0 or 1.
std::optional<SyncMessage> decode_sync(const can::CanFrame& f);

// Valid values of 0x1019 "synchronous counter overflow value": 0 (no counter) or 2..240.
constexpr bool valid_sync_counter_overflow(unsigned v) { return v == 0 || (v >= 2 && v <= 240); }

// The counter that follows `c` (1..overflow, then 1 again). overflow >= 2. RT-safe.
constexpr std::uint8_t next_sync_counter(std::uint8_t c, std::uint8_t overflow) {
  return static_cast<std::uint8_t>(c >= overflow || c == 0 ? 1 : c + 1);
}

// How many SYNCs before the SYNC with counter `current` the one with counter `sampled` was sent,
// for a counter running 1..overflow (0..overflow-1; a lateness of overflow cycles or more aliases).
// -1 when `sampled` or `current` is not a counter value (0 or above overflow), or overflow < 2. RT-safe.
constexpr int sync_counter_lateness(std::uint8_t current, std::uint8_t sampled, std::uint8_t overflow) {
  if (overflow < 2 || current < 1 || current > overflow || sampled < 1 || sampled > overflow) return -1;
  return (static_cast<int>(current) - static_cast<int>(sampled) + overflow) % overflow;
}

// Master-side SYNC producer with optional counter (overflow value 0 or 1 = no counter, else 2..240):
// the one place SYNC frames are framed for hdtorqued's bus cycle and the test masters.
class SyncProducer {
 public:
  explicit SyncProducer(std::uint8_t counter_overflow = 0)
      : overflow_(counter_overflow >= 2 ? counter_overflow : 0) {}
  // The next SYNC: 0 bytes, or 1 byte with the counter 1, 2, ..., overflow, 1, ...
  can::CanFrame next_from_rt() noexcept;
  // 0 when SYNC carries no counter.
  std::uint8_t counter_overflow() const noexcept { return overflow_; }
  // The counter of the SYNC last produced (0 before the first, and without a counter).
  std::uint8_t counter() const noexcept { return counter_; }

 private:
  std::uint8_t overflow_;
  std::uint8_t counter_ = 0;
};

}  // namespace hdtorque::canopen
