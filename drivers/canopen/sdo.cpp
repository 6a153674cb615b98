#include "drivers/canopen/sdo.h"

#include <algorithm>

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

namespace {

can::CanFrame sdo_frame(std::uint32_t id) {
  can::CanFrame f;
  f.id = id;
  f.len = 8;
  return f;
}

void put_mux(can::CanFrame& f, std::uint16_t index, std::uint8_t sub) {
  f.data[1] = static_cast<std::uint8_t>(index & 0xFFu);
  f.data[2] = static_cast<std::uint8_t>(index >> 8);
  f.data[3] = sub;
}

// An SDO frame with command byte `command` and the multiplexer index:sub in bytes 1..3.
can::CanFrame mux_frame(std::uint32_t cob_id, std::uint8_t command, std::uint16_t index, std::uint8_t sub) {
  auto f = sdo_frame(cob_id);
  f.data[0] = command;
  put_mux(f, index, sub);
  return f;
}

// An SDO frame of the command byte alone (segment requests and answers without data).
can::CanFrame command_frame(std::uint32_t cob_id, std::uint8_t command) {
  auto f = sdo_frame(cob_id);
  f.data[0] = command;
  return f;
}

void put_u32(can::CanFrame& f, std::size_t at, std::uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) f.data[at + i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}

std::uint32_t get_u32(const can::CanFrame& f, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(f.data[at + i]) << (8 * i);
  return v;
}

void get_mux(const can::CanFrame& f, SdoFrame& s) {
  s.index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
  s.subindex = f.data[3];
}

// Initiate frame bits (download request / upload response): n (2 bits), e, s.
bool decode_initiate(const can::CanFrame& f, SdoFrame& s) {
  const std::uint8_t b = f.data[0];
  get_mux(f, s);
  s.expedited = (b & 0x02u) != 0;
  s.size_indicated = (b & 0x01u) != 0;
  const unsigned n = (b >> 2) & 0x03u;
  if (s.expedited) {
    s.data_len = static_cast<std::uint8_t>(s.size_indicated ? 4u - n : 4u);
    for (std::size_t i = 0; i < s.data_len; ++i) s.data[i] = f.data[4 + i];
    s.size = s.data_len;
  } else {
    if (n != 0) return false;  // n only meaningful when expedited
    if (s.size_indicated) s.size = get_u32(f, 4);
  }
  return true;
}

void decode_segment(const can::CanFrame& f, SdoFrame& s, bool with_data) {
  const std::uint8_t b = f.data[0];
  s.toggle = (b & 0x10u) != 0;
  if (with_data) {
    s.last = (b & 0x01u) != 0;
    const unsigned n = (b >> 1) & 0x07u;
    s.data_len = static_cast<std::uint8_t>(7u - n);
    for (std::size_t i = 0; i < s.data_len; ++i) s.data[i] = f.data[1 + i];
  }
}

bool basic_ok(const can::CanFrame& f, std::uint32_t base) {
  if (f.extended || f.rtr || f.error || f.len != 8) return false;
  return f.id > base && f.id <= base + 0x7Fu;
}

// How the bytes after the command specifier read; the same five shapes serve both directions.
enum class Layout : std::uint8_t {
  initiate,      // mux, then expedited data or the size (download request / upload response)
  mux,           // mux only (upload request / download response)
  data_segment,  // toggle, n, c and up to 7 data bytes (download request / upload response)
  toggle_only,   // toggle only (upload request / download response)
  abort,         // mux and the abort code
};

struct Specifier {
  SdoFrameType type;
  Layout layout;
};

// Indexed by the command specifier (byte 0, bits 7..5); 5..7 (block transfer, ...) are Unsupported.
constexpr std::array<Specifier, 5> kClientSpecifiers{{
    {SdoFrameType::download_segment_request, Layout::data_segment},    // 0
    {SdoFrameType::initiate_download_request, Layout::initiate},      // 1
    {SdoFrameType::initiate_upload_request, Layout::mux},             // 2
    {SdoFrameType::upload_segment_request, Layout::toggle_only},       // 3
    {SdoFrameType::abort, Layout::abort},                           // 4
}};
constexpr std::array<Specifier, 5> kServerSpecifiers{{
    {SdoFrameType::upload_segment_response, Layout::data_segment},     // 0
    {SdoFrameType::download_segment_response, Layout::toggle_only},    // 1
    {SdoFrameType::initiate_upload_response, Layout::initiate},       // 2
    {SdoFrameType::initiate_download_response, Layout::mux},          // 3
    {SdoFrameType::abort, Layout::abort},                           // 4
}};

// Decodes an SDO frame of COB-ID base + node with the specifier table of its direction.
std::optional<SdoFrame> decode_sdo(const can::CanFrame& f, std::uint32_t base,
                                   const std::array<Specifier, 5>& specifiers) {
  if (!basic_ok(f, base)) return std::nullopt;
  SdoFrame s;
  s.node = static_cast<std::uint8_t>(f.id - base);
  const unsigned cs = f.data[0] >> 5;
  if (cs >= specifiers.size()) {
    s.type = SdoFrameType::unsupported;
    get_mux(f, s);
    return s;
  }
  s.type = specifiers[cs].type;
  switch (specifiers[cs].layout) {
    case Layout::initiate:
      if (!decode_initiate(f, s)) return std::nullopt;
      break;
    case Layout::mux:
      get_mux(f, s);
      break;
    case Layout::data_segment:
      decode_segment(f, s, true);
      break;
    case Layout::toggle_only:
      decode_segment(f, s, false);
      break;
    case Layout::abort:
      get_mux(f, s);
      s.abort_code = get_u32(f, 4);
      break;
  }
  return s;
}

// Segment frames of both directions: toggle, n (bytes without data), c (last), data in bytes 1..7.
can::CanFrame encode_segment(std::uint32_t cob_id, bool toggle, bool last, std::span<const std::uint8_t> data) {
  auto f = sdo_frame(cob_id);
  const std::size_t n = std::min<std::size_t>(data.size(), 7);
  f.data[0] = static_cast<std::uint8_t>((toggle ? 0x10u : 0u) | ((7u - n) << 1) | (last ? 1u : 0u));
  for (std::size_t i = 0; i < n; ++i) f.data[1 + i] = data[i];
  return f;
}

// Expedited initiate frames of both directions (command 0x20: download request, 0x40: upload
// answer): e set; s and n (bytes without data) when size_indicated; up to 4 data bytes in 4..7.
can::CanFrame expedited_frame(std::uint32_t cob_id, std::uint8_t command, std::uint16_t index, std::uint8_t sub,
                              std::span<const std::uint8_t> data, bool size_indicated) {
  const std::size_t n = std::min<std::size_t>(data.size(), 4);
  const unsigned bits = size_indicated ? 0x03u | static_cast<unsigned>((4u - n) << 2) : 0x02u;
  auto f = mux_frame(cob_id, static_cast<std::uint8_t>(command | bits), index, sub);
  for (std::size_t i = 0; i < n; ++i) f.data[4 + i] = data[i];
  return f;
}

// Initiate frames of a segmented transfer (command 0x20: download request, 0x40: upload answer):
// s and the total size in 4..7 when it is known.
can::CanFrame segmented_initiate_frame(std::uint32_t cob_id, std::uint8_t command, std::uint16_t index,
                                       std::uint8_t sub, std::optional<std::uint32_t> size) {
  auto f = mux_frame(cob_id, static_cast<std::uint8_t>(command | (size ? 0x01u : 0u)), index, sub);
  if (size) put_u32(f, 4, *size);
  return f;
}

}  // namespace

std::optional<SdoFrame> decode_sdo_request(const can::CanFrame& f) {
  return decode_sdo(f, kCobSdoRxBase, kClientSpecifiers);
}

std::optional<SdoFrame> decode_sdo_response(const can::CanFrame& f) {
  return decode_sdo(f, kCobSdoTxBase, kServerSpecifiers);
}

can::CanFrame encode_sdo_download_expedited(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                            std::span<const std::uint8_t> data) {
  return expedited_frame(sdo_rx_cob_id(node), 0x20, index, sub, data, true);
}

can::CanFrame encode_sdo_download_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                           std::optional<std::uint32_t> size) {
  return segmented_initiate_frame(sdo_rx_cob_id(node), 0x20, index, sub, size);
}

can::CanFrame encode_sdo_download_segment(std::uint8_t node, bool toggle, bool last,
                                          std::span<const std::uint8_t> data) {
  return encode_segment(sdo_rx_cob_id(node), toggle, last, data);
}

can::CanFrame encode_sdo_upload_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  return mux_frame(sdo_rx_cob_id(node), 0x40, index, sub);
}

can::CanFrame encode_sdo_upload_segment_request(std::uint8_t node, bool toggle) {
  return command_frame(sdo_rx_cob_id(node), toggle ? 0x70 : 0x60);
}

can::CanFrame encode_sdo_download_initiate_response(std::uint8_t node, std::uint16_t index,
                                                    std::uint8_t sub) {
  return mux_frame(sdo_tx_cob_id(node), 0x60, index, sub);
}

can::CanFrame encode_sdo_download_segment_response(std::uint8_t node, bool toggle) {
  return command_frame(sdo_tx_cob_id(node), toggle ? 0x30 : 0x20);
}

can::CanFrame encode_sdo_upload_expedited_response(std::uint8_t node, std::uint16_t index,
                                                   std::uint8_t sub, std::span<const std::uint8_t> data,
                                                   bool size_indicated) {
  return expedited_frame(sdo_tx_cob_id(node), 0x40, index, sub, data, size_indicated);
}

can::CanFrame encode_sdo_upload_initiate_response(std::uint8_t node, std::uint16_t index,
                                                  std::uint8_t sub, std::optional<std::uint32_t> size) {
  return segmented_initiate_frame(sdo_tx_cob_id(node), 0x40, index, sub, size);
}

can::CanFrame encode_sdo_upload_segment_response(std::uint8_t node, bool toggle, bool last,
                                                 std::span<const std::uint8_t> data) {
  return encode_segment(sdo_tx_cob_id(node), toggle, last, data);
}

can::CanFrame encode_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                               std::uint32_t code, bool to_server) {
  auto f = mux_frame(to_server ? sdo_rx_cob_id(node) : sdo_tx_cob_id(node), 0x80, index, sub);
  put_u32(f, 4, code);
  return f;
}

std::uint64_t from_le(std::span<const std::uint8_t> bytes) {
  std::uint64_t v = 0;
  const std::size_t n = std::min<std::size_t>(bytes.size(), 8);
  for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(bytes[i]) << (8 * i);
  return v;
}

// ---- client --------------------------------------------------------------------------------------

SdoClient::SdoClient(std::uint8_t node_id, std::int64_t timeout_ns) : node_(node_id), timeout_ns_(timeout_ns) {}

void SdoClient::queue(const can::CanFrame& f) {
  if (tx_count_ < 2) {
    tx_[tx_count_++] = f;
  } else {
    tx_[1] = f;
  }
}

bool SdoClient::pop_tx(can::CanFrame& out) {
  if (tx_count_ == 0) return false;
  out = tx_[0];
  tx_[0] = tx_[1];
  --tx_count_;
  return true;
}

void SdoClient::begin(bool upload, std::uint16_t index, std::uint8_t sub) {
  tx_count_ = 0;
  upload_ = upload;
  segmented_ = false;
  toggle_ = false;
  index_ = index;
  sub_ = sub;
  len_ = 0;
  sent_ = 0;
  expected_size_.reset();
  error_ = SdoError{};
  status_ = Status::busy;
}

void SdoClient::start_upload(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) {
  begin(true, index, sub);
  deadline_ns_ = now_ns + timeout_ns_;
  queue(encode_sdo_upload_initiate(node_, index, sub));
}

void SdoClient::start_download(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                               std::int64_t now_ns) {
  begin(false, index, sub);
  if (data.empty() || data.size() > kSdoMaxData) {
    fail(SdoAbort::type_length, true, false);
    return;
  }
  std::copy(data.begin(), data.end(), buf_.begin());
  len_ = data.size();
  deadline_ns_ = now_ns + timeout_ns_;
  if (len_ <= 4) {
    queue(encode_sdo_download_expedited(node_, index, sub, data));
  } else {
    queue(encode_sdo_download_initiate(node_, index, sub, static_cast<std::uint32_t>(len_)));
  }
}

void SdoClient::cancel(SdoAbort code) {
  if (status_ == Status::busy) fail(code, true, true);
}

void SdoClient::fail(SdoAbort code, bool local, bool send_abort) {
  status_ = Status::failed;
  error_ = SdoError{node_, index_, sub_, code, local};
  if (send_abort) queue(encode_sdo_abort(node_, index_, sub_, static_cast<std::uint32_t>(code), true));
}

void SdoClient::send_next_download_segment() {
  const std::size_t chunk = std::min<std::size_t>(7, len_ - sent_);
  const bool last = sent_ + chunk == len_;
  queue(encode_sdo_download_segment(node_, toggle_, last, {buf_.data() + sent_, chunk}));
  sent_ += chunk;
}

void SdoClient::poll(std::int64_t now_ns) {
  if (status_ == Status::busy && now_ns >= deadline_ns_) fail(SdoAbort::timeout, true, true);
}

bool SdoClient::answer_fits(const SdoFrame& s, SdoFrameType expected) {
  if (s.type != expected) {
    fail(SdoAbort::bad_command, true, true);
    return false;
  }
  if (segmented_ && s.toggle != toggle_) {
    fail(SdoAbort::toggle_bit, true, true);
    return false;
  }
  if (!segmented_ && (s.index != index_ || s.subindex != sub_)) {
    fail(SdoAbort::general, true, true);
    return false;
  }
  return true;
}

bool SdoClient::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  const auto s = decode_sdo_response(f);
  if (!s) {
    // An SDO answer of ours with a bad length or bits: a protocol error if we wait for one.
    if (!f.extended && !f.rtr && !f.error && f.id == sdo_tx_cob_id(node_)) {
      if (status_ == Status::busy) fail(SdoAbort::bad_command, true, true);
      return true;
    }
    return false;
  }
  if (s->node != node_) return false;
  if (status_ != Status::busy) return true;  // stale answer; nothing waits for it
  if (s->type == SdoFrameType::abort) {
    // An abort frame always means failure; a peer that sends code 0 ("no error") still refused.
    fail(s->abort_code == 0 ? SdoAbort::general : static_cast<SdoAbort>(s->abort_code), false, false);
    return true;
  }
  deadline_ns_ = now_ns + timeout_ns_;
  if (upload_) {
    if (!segmented_) {
      if (!answer_fits(*s, SdoFrameType::initiate_upload_response)) return true;
      if (s->expedited) {
        std::copy_n(s->data.begin(), s->data_len, buf_.begin());
        len_ = s->data_len;
        status_ = Status::done;
        return true;
      }
      if (s->size_indicated) {
        if (s->size > kSdoMaxData) {
          fail(SdoAbort::out_of_memory, true, true);
          return true;
        }
        expected_size_ = s->size;
      }
      segmented_ = true;
      toggle_ = false;
      queue(encode_sdo_upload_segment_request(node_, toggle_));
      return true;
    }
    if (!answer_fits(*s, SdoFrameType::upload_segment_response)) return true;
    if (len_ + s->data_len > kSdoMaxData) {
      fail(SdoAbort::out_of_memory, true, true);
      return true;
    }
    if (expected_size_ && len_ + s->data_len > *expected_size_) {
      fail(SdoAbort::type_length_high, true, true);
      return true;
    }
    std::copy_n(s->data.begin(), s->data_len, buf_.begin() + static_cast<std::ptrdiff_t>(len_));
    len_ += s->data_len;
    if (s->last) {
      if (expected_size_ && len_ != *expected_size_) {
        fail(SdoAbort::type_length_low, true, true);
        return true;
      }
      status_ = Status::done;
      return true;
    }
    toggle_ = !toggle_;
    queue(encode_sdo_upload_segment_request(node_, toggle_));
    return true;
  }
  // download
  if (!segmented_) {
    if (!answer_fits(*s, SdoFrameType::initiate_download_response)) return true;
    if (len_ <= 4) {
      status_ = Status::done;
      return true;
    }
    segmented_ = true;
    toggle_ = false;
    send_next_download_segment();
    return true;
  }
  if (!answer_fits(*s, SdoFrameType::download_segment_response)) return true;
  if (sent_ == len_) {
    status_ = Status::done;
    return true;
  }
  toggle_ = !toggle_;
  send_next_download_segment();
  return true;
}

}  // namespace hdtorque::canopen
