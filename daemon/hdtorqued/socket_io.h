// hdtorqued's two CAN sockets as the interfaces the rest of the service uses:
//   SocketCycleIo  the RT socket as BusCycle's CycleIo (non-blocking send, receive until a deadline,
//                  the monotonic clock and the absolute-time wait); every method runs on the RT thread.
//   NonRtIo        the non-RT socket as a blocking canopen::FrameIo (SDO, boot, NMT on the supervisor
//                  thread). Error frames are counted in bus_errors (readable from any thread), the
//                  first 20 logged decoded, and never returned; a persistent receive error is logged
//                  once per distinct text and paced at 5 ms so that it does not spin.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "daemon/hdtorqued/cycle.h"
#include "drivers/can/can_socket.h"
#include "drivers/canopen/frame_io.h"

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

class NonRtIo final : public canopen::FrameIo {
 public:
  explicit NonRtIo(can::CanSocket& s) : s_(s) {}
  bool send(const can::CanFrame& f) override;
  bool receive(can::CanFrame& out, std::int64_t deadline_ns) override;
  std::int64_t now_ns() override;
  std::string last_error() const override { return last_error_; }
  std::atomic<std::uint64_t> bus_errors{0};

 private:
  can::CanSocket& s_;
  std::string last_error_, last_logged_;
};

}  // namespace hdtorque::daemon
