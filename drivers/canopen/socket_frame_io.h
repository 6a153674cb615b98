// SocketFrameIo: FrameIo on a hdtorque::can::CanSocket, for the daemon's non-RT start-up thread and
// for vcan tests. send() reports a dropped or failed frame with the socket's own description
// (interface name, errno text); receive() waits until the absolute CLOCK_MONOTONIC deadline.
#pragma once

#include <string>

#include "drivers/can/can_socket.h"
#include "drivers/canopen/frame_io.h"

namespace hdtorque::canopen {

class SocketFrameIo final : public FrameIo {
 public:
  explicit SocketFrameIo(can::CanSocket& socket) : socket_(socket) {}

  bool send(const can::CanFrame& f) override;
  bool receive(can::CanFrame& out, std::int64_t deadline_ns) override;
  std::int64_t now_ns() override;
  std::string last_error() const override { return last_error_; }

 private:
  can::CanSocket& socket_;
  std::string last_error_;
};

}  // namespace hdtorque::canopen
