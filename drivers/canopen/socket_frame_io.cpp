#include "drivers/canopen/socket_frame_io.h"

#include <chrono>
#include <thread>

#include "common/clock.h"
#include "drivers/can/can_error_frame.h"

namespace hdtorque::canopen {

bool SocketFrameIo::send(const can::CanFrame& f) {
  const can::SendResult r = socket_.send_from_any(f);
  if (r.ok()) return true;
  last_error_ = socket_.describe_non_rt(r);
  return false;
}

bool SocketFrameIo::receive(can::CanFrame& out, std::int64_t deadline_ns) {
  for (;;) {
    const can::ReceiveResult r = socket_.receive_from_rt(out, deadline_ns);
    if (!r.ok()) {
      if (r.status != can::ReceiveStatus::timeout) {
        last_error_ = socket_.describe_non_rt(r);
        if (last_error_ != last_reported_) {
          warn(last_error_);
          last_reported_ = last_error_;
        }
        // Interface down or gone: nothing will arrive. Avoid a busy loop until the deadline.
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (now_ns() < deadline_ns) continue;
      }
      return false;
    }
    if (out.error) {  // error frames belong to the bus monitor, not to a protocol exchange
      bus_errors.fetch_add(1);
      can::CanErrorFrame ef;
      if (can::decode_error_frame(out, ef) && bus_errors.load() <= 20)
        warn("CAN '" + socket_.interface_name() + "': error frame: " + can::describe_error_frame(ef));
      continue;
    }
    return true;
  }
}

std::int64_t SocketFrameIo::now_ns() { return monotonic_ns(); }

}  // namespace hdtorque::canopen
