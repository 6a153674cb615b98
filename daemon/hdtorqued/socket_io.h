// hdtorqued's two CAN sockets as the interfaces the rest of the service uses:
//   SocketCycleIo  the RT socket as BusCycle's CycleIo (non-blocking send, receive until a deadline,
//                  the monotonic clock and the absolute-time wait); every method runs on the RT thread.
//   make_non_rt_io the non-RT socket as the blocking canopen::SocketFrameIo (SDO, boot, NMT on the
//                  supervisor thread), its warnings (error frames, receive errors) sent to the log.
#pragma once

#include <cstdint>
#include <memory>

#include "daemon/cycle/cycle.h"
#include "drivers/can/can_socket.h"
#include "drivers/canopen/socket_frame_io.h"

namespace hdtorque::daemon {

class SocketCycleIo final : public CycleIo {
 public:
  explicit SocketCycleIo(can::CanSocket& s) : s_(s) {}
  std::int64_t now_ns() noexcept override;
  void sleep_until_ns(std::int64_t t) noexcept override;
  bool send_from_rt(const can::CanFrame& f) noexcept override;
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override;

 private:
  can::CanSocket& s_;
};

// The non-RT socket's FrameIo; each warning is logged at level warn.
std::unique_ptr<canopen::SocketFrameIo> make_non_rt_io(can::CanSocket& s);

}  // namespace hdtorque::daemon
