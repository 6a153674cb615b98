// FrameIo: the blocking transport the non-RT start-up thread uses (send, receive with an absolute
// CLOCK_MONOTONIC deadline), and blocking SDO transfers with timeout and retry over it.
//
// The protocol state machines (SdoClient, BootSequence) never block; these adapters run them against
// a FrameIo. An implementation on hdtorque::can::CanSocket is in socket_frame_io.h; tests use scripted
// implementations. Non-RT only: these functions block and allocate.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/sdo.h"
#include "drivers/canopen/sdo_abort.h"

namespace hdtorque::canopen {

class FrameIo {
 public:
  virtual ~FrameIo() = default;
  // false on a send error; last_error() says why (interface name, errno text).
  virtual bool send(const can::CanFrame& f) = 0;
  // Waits until a frame arrives (true) or CLOCK_MONOTONIC reaches deadline_ns (false).
  virtual bool receive(can::CanFrame& out, std::int64_t deadline_ns) = 0;
  virtual std::int64_t now_ns() = 0;
  virtual std::string last_error() const { return {}; }
};

// Frames received while waiting that were not the awaited answer (heartbeats, EMCY, ...).
using FrameSink = std::function<void(const can::CanFrame&)>;

struct SdoPolicy {
  std::int64_t timeout_ns = 100'000'000;  // per request/answer exchange
  int retries = 2;                        // extra attempts after a timeout (aborts are not retried)
};

struct SdoResult {
  SdoError error;                   // code None = success
  std::vector<std::uint8_t> data;   // upload: the value
  int attempts = 0;
  std::string send_error;           // set when the FrameIo could not send (error.code = General)
  bool ok() const { return !error; }
  std::uint64_t value() const { return from_le(data); }
  std::string message() const;      // error.message() plus send_error
};

SdoResult sdo_upload_non_rt(FrameIo& io, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                            const SdoPolicy& policy, const FrameSink& other = {});
SdoResult sdo_download_non_rt(FrameIo& io, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                              std::span<const std::uint8_t> data, const SdoPolicy& policy,
                              const FrameSink& other = {});

template <typename T>
SdoResult sdo_write_non_rt(FrameIo& io, std::uint8_t node, std::uint16_t index, std::uint8_t sub, T value,
                           const SdoPolicy& policy, const FrameSink& other = {}) {
  const auto b = to_le(value);
  return sdo_download_non_rt(io, node, index, sub, b, policy, other);
}

}  // namespace hdtorque::canopen
