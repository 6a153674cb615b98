#include "daemon/hdtorqued/socket_io.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <thread>

#include "daemon/rt/clock.h"
#include "drivers/can/can_error_frame.h"

namespace hdtorque::daemon {

std::int64_t SocketCycleIo::now_ns() noexcept { return rt::monotonic_ns(); }
void SocketCycleIo::sleep_until_ns(std::int64_t t) noexcept { rt::sleep_until_ns_from_rt(t); }
bool SocketCycleIo::send_from_rt(const can::CanFrame& f) noexcept { return s_.send_from_any(f).ok(); }
bool SocketCycleIo::receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept {
  return s_.receive_from_rt(f, deadline).ok();
}

bool NonRtIo::send(const can::CanFrame& f) {
  const auto r = s_.send_from_any(f);
  if (!r.ok()) last_error_ = s_.describe_non_rt(r);
  return r.ok();
}

bool NonRtIo::receive(can::CanFrame& out, std::int64_t deadline_ns) {
  for (;;) {
    const auto r = s_.receive_from_rt(out, deadline_ns);
    if (!r.ok()) {
      if (r.status != can::ReceiveStatus::kTimeout) {
        last_error_ = s_.describe_non_rt(r);
        if (last_error_ != last_logged_) {
          spdlog::warn("{}", last_error_);
          last_logged_ = last_error_;
        }
        // Avoid a busy loop on a persistent error.
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (now_ns() < deadline_ns) continue;
      }
      return false;
    }
    if (out.error) {
      bus_errors.fetch_add(1);
      can::CanErrorFrame ef;
      if (can::decode_error_frame(out, ef) && bus_errors.load() <= 20)
        spdlog::warn("CAN '{}': error frame: {}", s_.interface_name(), can::describe_error_frame(ef));
      continue;
    }
    return true;
  }
}

std::int64_t NonRtIo::now_ns() { return rt::monotonic_ns(); }

}  // namespace hdtorque::daemon
