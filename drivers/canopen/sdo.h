// SDO frame codec and the SDO client (CiA 301 §7.2.4.3), transport-free.
//
// Requests go client -> server on 0x600 + node, answers server -> client on 0x580 + node; every SDO
// frame has 8 bytes. Byte 0 is the command specifier:
//   client: 0x2n initiate download (n: bits 3..2 = bytes without data, bit 1 expedited, bit 0 size
//           indicated), 0x0n download segment (bit 4 toggle, bits 3..1 bytes without data, bit 0 last),
//           0x40 initiate upload, 0x60/0x70 upload segment (toggle 0/1), 0x80 abort.
//   server: 0x60 initiate download response, 0x20/0x30 download segment response (toggle),
//           0x4n initiate upload response (like initiate download), 0x0n upload segment response,
//           0x80 abort.
// Bytes 1..3 = index (LE) and subindex in initiate frames and aborts; bytes 4..7 = expedited data, or
// the size (LE, when indicated), or the abort code (LE). Segments carry up to 7 data bytes in 1..7.
// Block transfer (0xA0/0xC0) is not implemented: a client request for it is aborted with BadCommand.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <type_traits>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/sdo_abort.h"

namespace hdtorque::canopen {

// Largest value a transfer in this project carries (strings such as 0x1008 included).
inline constexpr std::size_t kSdoMaxData = 1024;

enum class SdoFrameType : std::uint8_t {
  // client -> server
  initiate_download_request,
  download_segment_request,
  initiate_upload_request,
  upload_segment_request,
  // server -> client
  initiate_download_response,
  download_segment_response,
  initiate_upload_response,
  upload_segment_response,
  // both
  abort,
  // block transfer and anything else we do not speak
  unsupported,
};

// One decoded SDO frame (either direction). Fields not used by `type` are zero.
struct SdoFrame {
  SdoFrameType type = SdoFrameType::unsupported;
  std::uint8_t node = 0;
  std::uint16_t index = 0;      // initiate frames and abort
  std::uint8_t subindex = 0;
  bool expedited = false;       // initiate frames
  bool size_indicated = false;  // initiate frames
  std::uint32_t size = 0;       // initiate frames with size_indicated (segmented: total size)
  bool toggle = false;          // segment frames
  bool last = false;            // segment frames: c bit (no more segments)
  std::uint8_t data_len = 0;    // expedited or segment payload length
  std::array<std::uint8_t, 7> data{};
  std::uint32_t abort_code = 0;  // Abort
};

// Decoding needs the direction: the command specifiers overlap. nullopt: wrong COB-ID range,
// length != 8, RTR, or inconsistent bits (e.g. expedited with n giving > 4 bytes). RT-safe.
std::optional<SdoFrame> decode_sdo_request(const can::CanFrame& f);   // 0x601..0x67F
std::optional<SdoFrame> decode_sdo_response(const can::CanFrame& f);  // 0x581..0x5FF

// Encoders (byte-exact; unused bytes are 0). RT-safe.
// client -> server
can::CanFrame encode_sdo_download_expedited(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                            std::span<const std::uint8_t> data /* 1..4 */);
can::CanFrame encode_sdo_download_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                           std::optional<std::uint32_t> size);
can::CanFrame encode_sdo_download_segment(std::uint8_t node, bool toggle, bool last,
                                          std::span<const std::uint8_t> data /* 0..7 */);
can::CanFrame encode_sdo_upload_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t sub);
can::CanFrame encode_sdo_upload_segment_request(std::uint8_t node, bool toggle);
// server -> client
can::CanFrame encode_sdo_download_initiate_response(std::uint8_t node, std::uint16_t index,
                                                    std::uint8_t sub);
can::CanFrame encode_sdo_download_segment_response(std::uint8_t node, bool toggle);
can::CanFrame encode_sdo_upload_expedited_response(std::uint8_t node, std::uint16_t index,
                                                   std::uint8_t sub, std::span<const std::uint8_t> data,
                                                   bool size_indicated = true);
can::CanFrame encode_sdo_upload_initiate_response(std::uint8_t node, std::uint16_t index,
                                                  std::uint8_t sub, std::optional<std::uint32_t> size);
can::CanFrame encode_sdo_upload_segment_response(std::uint8_t node, bool toggle, bool last,
                                                 std::span<const std::uint8_t> data /* 0..7 */);
// abort, either direction: to_server = true -> 0x600 + node, else 0x580 + node.
can::CanFrame encode_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                               std::uint32_t code, bool to_server);

// SDO client: one transfer at a time, fed frames and CLOCK_MONOTONIC time, emitting frames.
//
//   client.start_upload(0x1000, 0, now);   while (client.pop_tx(f)) send(f);
//   on every received frame: client.on_frame(f, now); periodically client.poll(now);
//   client.status() == Done -> client.data(), Failed -> client.error()
//
// Downloads of up to 4 bytes are expedited, longer ones segmented with size indicated. Uploads accept
// expedited (with or without size) and segmented (with or without size) answers. Errors:
//   - peer abort                        -> Failed, error().code = peer's code, local = false
//   - no answer within timeout_ns       -> abort 0x05040000 sent, Failed(Timeout, local)
//   - toggle bit wrong in a segment     -> abort 0x05030000 sent, Failed(ToggleBit, local)
//   - answer for another index/subindex -> abort 0x08000000 sent, Failed(General, local)
//   - unexpected command specifier      -> abort 0x05040001 sent, Failed(BadCommand, local)
//   - more data than kSdoMaxData or than indicated -> abort 0x05040005 / 0x06070012, Failed
// An initiate answer naming another index or subindex is treated as a protocol error: abort
// 0x08000000 (general) sent, Failed(General, local); so a late answer of a timed-out transfer can
// never be taken for the current one. Frames for other nodes or not SDO answers are ignored
// (on_frame returns false). No allocation; the daemon uses it on its non-RT start-up thread.
class SdoClient {
 public:
  enum class Status : std::uint8_t { idle, busy, done, failed };

  SdoClient(std::uint8_t node_id, std::int64_t timeout_ns);

  void start_upload(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns);
  // data.size() 1..kSdoMaxData; an empty or oversized value fails at once (TypeLength).
  void start_download(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                      std::int64_t now_ns);
  // Aborts a running transfer (sends an abort with `code`).
  void cancel(SdoAbort code = SdoAbort::general);

  // Returns true if the frame was an SDO answer from our node (consumed), even if it failed us.
  bool on_frame(const can::CanFrame& f, std::int64_t now_ns);
  void poll(std::int64_t now_ns);
  bool pop_tx(can::CanFrame& out);
  // Absolute time of the current deadline (for a blocking receive); 0 when idle.
  std::int64_t deadline_ns() const { return status_ == Status::busy ? deadline_ns_ : 0; }

  Status status() const { return status_; }
  bool busy() const { return status_ == Status::busy; }
  const SdoError& error() const { return error_; }
  std::span<const std::uint8_t> data() const { return {buf_.data(), len_}; }
  std::uint8_t node_id() const { return node_; }
  std::uint16_t index() const { return index_; }
  std::uint8_t subindex() const { return sub_; }
  bool is_upload() const { return upload_; }
  void set_timeout_ns(std::int64_t t) { timeout_ns_ = t; }

 private:
  // Resets the transfer state for a new transfer of index:sub; status Busy.
  void begin(bool upload, std::uint16_t index, std::uint8_t sub);
  void fail(SdoAbort code, bool local, bool send_abort);
  // The answer is of the expected type and, in an initiate answer, names our index:sub, in a segment
  // answer carries our toggle bit; otherwise the transfer fails (abort sent) and this returns false.
  bool answer_fits(const SdoFrame& s, SdoFrameType expected);
  void send_next_download_segment();
  void queue(const can::CanFrame& f);

  std::uint8_t node_;
  std::int64_t timeout_ns_;
  Status status_ = Status::idle;
  SdoError error_{};
  bool upload_ = false;
  bool segmented_ = false;
  bool toggle_ = false;
  std::uint16_t index_ = 0;
  std::uint8_t sub_ = 0;
  std::int64_t deadline_ns_ = 0;
  std::size_t len_ = 0;          // bytes in buf_ (upload: received so far; download: total)
  std::size_t sent_ = 0;         // download: bytes sent
  std::optional<std::uint32_t> expected_size_;  // upload with size indicated
  std::array<std::uint8_t, kSdoMaxData> buf_{};
  can::CanFrame tx_[2]{};
  std::uint8_t tx_count_ = 0;
};

// Little-endian helpers for SDO/PDO values. RT-safe.
template <typename T>
inline std::array<std::uint8_t, sizeof(T)> to_le(T v) {
  std::array<std::uint8_t, sizeof(T)> b{};
  using U = std::make_unsigned_t<T>;
  const auto u = static_cast<std::uint64_t>(static_cast<U>(v));
  for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = static_cast<std::uint8_t>((u >> (8 * i)) & 0xFFu);
  return b;
}
// Reads up to 8 bytes little-endian (missing bytes = 0).
std::uint64_t from_le(std::span<const std::uint8_t> bytes);

}  // namespace hdtorque::canopen
