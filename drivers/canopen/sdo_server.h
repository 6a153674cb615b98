// SDO server (device side, CiA 301 §7.2.4): answers expedited and segmented upload/download requests
// on 0x600 + node from an ObjectDictionary, transport-free.
//
//   SdoServer srv(od, node);  on every frame: if (auto r = srv.on_frame(f, now)) send(*r);
//   poll(now) ends a segmented transfer that the client abandoned (abort 0x05040000 after timeout).
//
// Downloads are written to the OD only when complete (a segmented download is collected first).
// Uploads of up to 4 bytes are answered expedited with size; longer ones segmented with size.
// Protocol errors answered with an abort: toggle (0x05030000), unknown command or a segment without
// a transfer (0x05040001), size mismatch (0x06070010), block transfer requested (0x05040001),
// too much data (0x05040005). OD errors: the OD's code. `enabled` = NMT allows SDO (not Stopped).
// One allocation-free step per frame (OD hooks may allocate: they belong to the device).
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo.h"

namespace hdtorque::canopen {

class SdoServer {
 public:
  SdoServer(ObjectDictionary& od, std::uint8_t node_id, std::int64_t timeout_ns = 1'000'000'000);

  // Answer for a request to this node, or nullopt (other frame, other node, or a client abort).
  std::optional<can::CanFrame> on_frame(const can::CanFrame& f, std::int64_t now_ns);
  // Abort of an abandoned segmented transfer, when due.
  std::optional<can::CanFrame> poll(std::int64_t now_ns);
  // Drop any transfer in progress (NMT reset).
  void reset() { state_ = State::idle; }

  void set_enabled(bool enabled) { enabled_ = enabled; }
  std::uint8_t node_id() const { return node_; }
  bool in_transfer() const { return state_ != State::idle; }
  std::uint32_t aborts_sent() const { return aborts_sent_; }
  std::uint32_t last_abort_code() const { return last_abort_; }

 private:
  enum class State : std::uint8_t { idle, downloading, uploading };
  can::CanFrame abort(std::uint16_t index, std::uint8_t sub, SdoAbort code);
  // The answers to the requests of on_frame(), one per request type.
  can::CanFrame on_initiate_download(const SdoFrame& s);
  can::CanFrame on_download_segment(const SdoFrame& s);
  can::CanFrame on_initiate_upload(const SdoFrame& s);
  can::CanFrame on_upload_segment(const SdoFrame& s);

  ObjectDictionary& od_;
  std::uint8_t node_;
  std::int64_t timeout_ns_;
  bool enabled_ = true;
  State state_ = State::idle;
  std::uint16_t index_ = 0;
  std::uint8_t sub_ = 0;
  bool toggle_ = false;
  std::optional<std::uint32_t> expected_size_;
  std::size_t len_ = 0;
  std::size_t pos_ = 0;
  std::int64_t deadline_ns_ = 0;
  std::array<std::uint8_t, kSdoMaxData> buf_{};
  std::uint32_t aborts_sent_ = 0;
  std::uint32_t last_abort_ = 0;
};

}  // namespace hdtorque::canopen
