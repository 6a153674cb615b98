#include "daemon/hdtorqued/socket_io.h"

#include <spdlog/spdlog.h>

#include "daemon/rt/clock.h"

namespace hdtorque::daemon {

std::int64_t SocketCycleIo::now_ns() noexcept { return rt::monotonic_ns(); }
void SocketCycleIo::sleep_until_ns(std::int64_t t) noexcept { rt::sleep_until_ns_from_rt(t); }
bool SocketCycleIo::send_from_rt(const can::CanFrame& f) noexcept { return s_.send_from_any(f).ok(); }
bool SocketCycleIo::receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept {
  return s_.receive_from_rt(f, deadline).ok();
}

std::unique_ptr<canopen::SocketFrameIo> make_non_rt_io(can::CanSocket& s) {
  return std::make_unique<canopen::SocketFrameIo>(s, [](const std::string& text) { spdlog::warn("{}", text); });
}

}  // namespace hdtorque::daemon
