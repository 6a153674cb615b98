#include "drivers/canopen/frame_io.h"

namespace hdtorque::canopen {

std::string SdoResult::message() const {
  if (ok()) return "ok";
  std::string m = error.message();
  if (!send_error.empty()) m += ": " + send_error;
  return m;
}

namespace {

SdoResult run_transfer(FrameIo& io, SdoClient& client, const SdoPolicy& policy, const FrameSink& other,
                       bool upload, std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) {
  SdoResult r;
  const int attempts = policy.retries < 0 ? 1 : policy.retries + 1;
  for (int a = 0; a < attempts; ++a) {
    r.attempts = a + 1;
    const std::int64_t now = io.now_ns();
    if (upload) {
      client.start_upload(index, sub, now);
    } else {
      client.start_download(index, sub, data, now);
    }
    while (true) {
      can::CanFrame tx;
      while (client.pop_tx(tx)) {
        if (!io.send(tx)) {
          r.send_error = io.last_error();
          client.cancel(SdoAbort::general);
          while (client.pop_tx(tx)) {
          }
          r.error = client.error();
          return r;
        }
      }
      if (!client.busy()) break;
      can::CanFrame rx;
      if (io.receive(rx, client.deadline_ns())) {
        if (!client.on_frame(rx, io.now_ns()) && other) other(rx);
      } else {
        client.poll(io.now_ns());
      }
    }
    r.error = client.error();
    if (client.status() == SdoClient::Status::done) {
      r.error = SdoError{};
      const auto d = client.data();
      r.data.assign(d.begin(), d.end());
      return r;
    }
    if (!(r.error.code == SdoAbort::timeout && r.error.local)) return r;  // only timeouts are retried
  }
  return r;
}

}  // namespace

SdoResult sdo_upload_non_rt(FrameIo& io, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                            const SdoPolicy& policy, const FrameSink& other) {
  SdoClient c(node, policy.timeout_ns);
  return run_transfer(io, c, policy, other, true, index, sub, {});
}

SdoResult sdo_download_non_rt(FrameIo& io, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                              std::span<const std::uint8_t> data, const SdoPolicy& policy,
                              const FrameSink& other) {
  SdoClient c(node, policy.timeout_ns);
  return run_transfer(io, c, policy, other, false, index, sub, data);
}

}  // namespace hdtorque::canopen
