#include "drivers/canopen/sync.h"

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

can::CanFrame encode_sync() {
  can::CanFrame f;
  f.id = kCobSync;
  f.len = 0;
  return f;
}

can::CanFrame encode_sync(std::uint8_t counter) {
  can::CanFrame f;
  f.id = kCobSync;
  f.len = 1;
  f.data[0] = counter;
  return f;
}

std::optional<SyncMessage> decode_sync(const can::CanFrame& f) {
  if (f.id != kCobSync || f.extended || f.rtr || f.error || f.len > 1) return std::nullopt;
  SyncMessage m;
  if (f.len == 1) m.counter = f.data[0];
  return m;
}

can::CanFrame SyncProducer::next_from_rt() noexcept {
  if (overflow_ == 0) return encode_sync();
  counter_ = next_sync_counter(counter_, overflow_);
  return encode_sync(counter_);
}

}  // namespace hdtorque::canopen
