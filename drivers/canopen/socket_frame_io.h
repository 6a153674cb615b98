// SocketFrameIo: the one FrameIo on a hdtorque::can::CanSocket, for the daemon's non-RT supervisor
// thread (SDO, boot, NMT) and for vcan tests. Non-RT only: it blocks, allocates and may log.
//
//   send()     false on a dropped or failed frame; last_error() then holds the socket's own
//              description (interface name, errno text).
//   receive()  waits until a data frame arrives or the absolute CLOCK_MONOTONIC deadline passes.
//              Error frames are never returned: they are counted in bus_errors (readable from any
//              thread) and the first 20 are reported decoded to the warning sink. A persistent
//              receive error (interface down or gone) is reported once per distinct text and paced
//              at 5 ms, so that it does not spin, until the deadline; it then reads as a timeout.
//
// The warning sink is optional (none: nothing is reported); the daemon passes its log's warn.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>

#include "drivers/can/can_socket.h"
#include "drivers/canopen/frame_io.h"

namespace hdtorque::canopen {

class SocketFrameIo final : public FrameIo {
 public:
  using WarningSink = std::function<void(const std::string&)>;

  explicit SocketFrameIo(can::CanSocket& socket, WarningSink warn = {})
      : socket_(socket), warn_(std::move(warn)) {}

  bool send(const can::CanFrame& f) override;
  bool receive(can::CanFrame& out, std::int64_t deadline_ns) override;
  std::int64_t now_ns() override;
  std::string last_error() const override { return last_error_; }

  std::atomic<std::uint64_t> bus_errors{0};  // CAN error frames seen by receive()

 private:
  void warn(const std::string& text) const {
    if (warn_) warn_(text);
  }

  can::CanSocket& socket_;
  WarningSink warn_;
  std::string last_error_, last_reported_;
};

}  // namespace hdtorque::canopen
