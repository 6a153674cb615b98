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

// Master-side SYNC producer with optional counter (overflow value 0 or 1 = no counter, else 2..240).
class SyncProducer {
 public:
  explicit SyncProducer(std::uint8_t counter_overflow = 0) : overflow_(counter_overflow) {}
  can::CanFrame next_from_rt();
  std::uint8_t counter_overflow() const { return overflow_; }

 private:
  std::uint8_t overflow_;
  std::uint8_t counter_ = 0;
};

}  // namespace hdtorque::canopen
