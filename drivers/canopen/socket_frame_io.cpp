#include "drivers/canopen/socket_frame_io.h"

#include <time.h>

namespace hdtorque::canopen {

bool SocketFrameIo::send(const can::CanFrame& f) {
  const can::SendResult r = socket_.send_from_any(f);
  if (r.ok()) return true;
  last_error_ = socket_.describe_non_rt(r);
  return false;
}

bool SocketFrameIo::receive(can::CanFrame& out, std::int64_t deadline_ns) {
  while (true) {
    const can::ReceiveResult r = socket_.receive_from_rt(out, deadline_ns);
    if (r.ok()) {
      if (out.error) continue;  // error frames belong to the bus monitor, not to a protocol exchange
      return true;
    }
    if (r.status == can::ReceiveStatus::kTimeout) return false;
    last_error_ = socket_.describe_non_rt(r);
    // Interface down or gone: nothing will arrive; report a timeout at the deadline's end.
    if (can::monotonic_now_ns() >= deadline_ns) return false;
    // Avoid spinning on a persistent error: wait out the rest with a short sleep.
    timespec ts{0, 1'000'000};
    nanosleep(&ts, nullptr);
  }
}

std::int64_t SocketFrameIo::now_ns() { return can::monotonic_now_ns(); }

}  // namespace hdtorque::canopen
