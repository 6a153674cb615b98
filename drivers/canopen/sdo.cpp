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

}  // namespace

std::optional<SdoFrame> decode_sdo_request(const can::CanFrame& f) {
  if (!basic_ok(f, kCobSdoRxBase)) return std::nullopt;
  SdoFrame s;
  s.node = static_cast<std::uint8_t>(f.id - kCobSdoRxBase);
  const unsigned ccs = f.data[0] >> 5;
  switch (ccs) {
    case 1:
      s.type = SdoFrameType::InitiateDownloadRequest;
      if (!decode_initiate(f, s)) return std::nullopt;
      break;
    case 0:
      s.type = SdoFrameType::DownloadSegmentRequest;
      decode_segment(f, s, true);
      break;
    case 2:
      s.type = SdoFrameType::InitiateUploadRequest;
      get_mux(f, s);
      break;
    case 3:
      s.type = SdoFrameType::UploadSegmentRequest;
      decode_segment(f, s, false);
      break;
    case 4:
      s.type = SdoFrameType::Abort;
      get_mux(f, s);
      s.abort_code = get_u32(f, 4);
      break;
    default:
      s.type = SdoFrameType::Unsupported;
      get_mux(f, s);
      break;
  }
  return s;
}

std::optional<SdoFrame> decode_sdo_response(const can::CanFrame& f) {
  if (!basic_ok(f, kCobSdoTxBase)) return std::nullopt;
  SdoFrame s;
  s.node = static_cast<std::uint8_t>(f.id - kCobSdoTxBase);
  const unsigned scs = f.data[0] >> 5;
  switch (scs) {
    case 3:
      s.type = SdoFrameType::InitiateDownloadResponse;
      get_mux(f, s);
      break;
    case 1:
      s.type = SdoFrameType::DownloadSegmentResponse;
      decode_segment(f, s, false);
      break;
    case 2:
      s.type = SdoFrameType::InitiateUploadResponse;
      if (!decode_initiate(f, s)) return std::nullopt;
      break;
    case 0:
      s.type = SdoFrameType::UploadSegmentResponse;
      decode_segment(f, s, true);
      break;
    case 4:
      s.type = SdoFrameType::Abort;
      get_mux(f, s);
      s.abort_code = get_u32(f, 4);
      break;
    default:
      s.type = SdoFrameType::Unsupported;
      get_mux(f, s);
      break;
  }
  return s;
}

can::CanFrame encode_sdo_download_expedited(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                            std::span<const std::uint8_t> data) {
  auto f = sdo_frame(sdo_rx_cob_id(node));
  const std::size_t n = std::min<std::size_t>(data.size(), 4);
  f.data[0] = static_cast<std::uint8_t>(0x23u | ((4u - n) << 2));
  put_mux(f, index, sub);
  for (std::size_t i = 0; i < n; ++i) f.data[4 + i] = data[i];
  return f;
}

can::CanFrame encode_sdo_download_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                           std::optional<std::uint32_t> size) {
  auto f = sdo_frame(sdo_rx_cob_id(node));
  f.data[0] = size ? 0x21 : 0x20;
  put_mux(f, index, sub);
  if (size) put_u32(f, 4, *size);
  return f;
}

can::CanFrame encode_sdo_download_segment(std::uint8_t node, bool toggle, bool last,
                                          std::span<const std::uint8_t> data) {
  auto f = sdo_frame(sdo_rx_cob_id(node));
  const std::size_t n = std::min<std::size_t>(data.size(), 7);
  f.data[0] = static_cast<std::uint8_t>((toggle ? 0x10u : 0u) | ((7u - n) << 1) | (last ? 1u : 0u));
  for (std::size_t i = 0; i < n; ++i) f.data[1 + i] = data[i];
  return f;
}

can::CanFrame encode_sdo_upload_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  auto f = sdo_frame(sdo_rx_cob_id(node));
  f.data[0] = 0x40;
  put_mux(f, index, sub);
  return f;
}

can::CanFrame encode_sdo_upload_segment_request(std::uint8_t node, bool toggle) {
  auto f = sdo_frame(sdo_rx_cob_id(node));
  f.data[0] = toggle ? 0x70 : 0x60;
  return f;
}

can::CanFrame encode_sdo_download_initiate_response(std::uint8_t node, std::uint16_t index,
                                                    std::uint8_t sub) {
  auto f = sdo_frame(sdo_tx_cob_id(node));
  f.data[0] = 0x60;
  put_mux(f, index, sub);
  return f;
}

can::CanFrame encode_sdo_download_segment_response(std::uint8_t node, bool toggle) {
  auto f = sdo_frame(sdo_tx_cob_id(node));
  f.data[0] = toggle ? 0x30 : 0x20;
  return f;
}

can::CanFrame encode_sdo_upload_expedited_response(std::uint8_t node, std::uint16_t index,
                                                   std::uint8_t sub, std::span<const std::uint8_t> data,
                                                   bool size_indicated) {
  auto f = sdo_frame(sdo_tx_cob_id(node));
  const std::size_t n = std::min<std::size_t>(data.size(), 4);
  f.data[0] = size_indicated ? static_cast<std::uint8_t>(0x43u | ((4u - n) << 2)) : std::uint8_t{0x42};
  put_mux(f, index, sub);
  for (std::size_t i = 0; i < n; ++i) f.data[4 + i] = data[i];
  return f;
}

can::CanFrame encode_sdo_upload_initiate_response(std::uint8_t node, std::uint16_t index,
                                                  std::uint8_t sub, std::optional<std::uint32_t> size) {
  auto f = sdo_frame(sdo_tx_cob_id(node));
  f.data[0] = size ? 0x41 : 0x40;
  put_mux(f, index, sub);
  if (size) put_u32(f, 4, *size);
  return f;
}

can::CanFrame encode_sdo_upload_segment_response(std::uint8_t node, bool toggle, bool last,
                                                 std::span<const std::uint8_t> data) {
  auto f = sdo_frame(sdo_tx_cob_id(node));
  const std::size_t n = std::min<std::size_t>(data.size(), 7);
  f.data[0] = static_cast<std::uint8_t>((toggle ? 0x10u : 0u) | ((7u - n) << 1) | (last ? 1u : 0u));
  for (std::size_t i = 0; i < n; ++i) f.data[1 + i] = data[i];
  return f;
}

can::CanFrame encode_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                               std::uint32_t code, bool to_server) {
  auto f = sdo_frame(to_server ? sdo_rx_cob_id(node) : sdo_tx_cob_id(node));
  f.data[0] = 0x80;
  put_mux(f, index, sub);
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

void SdoClient::start_upload(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) {
  tx_count_ = 0;
  upload_ = true;
  segmented_ = false;
  toggle_ = false;
  index_ = index;
  sub_ = sub;
  len_ = 0;
  sent_ = 0;
  expected_size_.reset();
  error_ = SdoError{};
  status_ = Status::Busy;
  deadline_ns_ = now_ns + timeout_ns_;
  queue(encode_sdo_upload_initiate(node_, index, sub));
}

void SdoClient::start_download(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                               std::int64_t now_ns) {
  tx_count_ = 0;
  upload_ = false;
  segmented_ = false;
  toggle_ = false;
  index_ = index;
  sub_ = sub;
  len_ = 0;
  sent_ = 0;
  expected_size_.reset();
  error_ = SdoError{};
  if (data.empty() || data.size() > kSdoMaxData) {
    status_ = Status::Busy;
    fail(SdoAbort::TypeLength, true, false);
    return;
  }
  std::copy(data.begin(), data.end(), buf_.begin());
  len_ = data.size();
  status_ = Status::Busy;
  deadline_ns_ = now_ns + timeout_ns_;
  if (len_ <= 4) {
    queue(encode_sdo_download_expedited(node_, index, sub, data));
  } else {
    queue(encode_sdo_download_initiate(node_, index, sub, static_cast<std::uint32_t>(len_)));
  }
}

void SdoClient::cancel(SdoAbort code) {
  if (status_ == Status::Busy) fail(code, true, true);
}

void SdoClient::fail(SdoAbort code, bool local, bool send_abort) {
  status_ = Status::Failed;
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
  if (status_ == Status::Busy && now_ns >= deadline_ns_) fail(SdoAbort::Timeout, true, true);
}

bool SdoClient::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  const auto s = decode_sdo_response(f);
  if (!s) {
    // An SDO answer of ours with a bad length or bits: a protocol error if we wait for one.
    if (!f.extended && !f.rtr && !f.error && f.id == sdo_tx_cob_id(node_)) {
      if (status_ == Status::Busy) fail(SdoAbort::BadCommand, true, true);
      return true;
    }
    return false;
  }
  if (s->node != node_) return false;
  if (status_ != Status::Busy) return true;  // stale answer; nothing waits for it
  if (s->type == SdoFrameType::Abort) {
    // An abort frame always means failure; a peer that sends code 0 ("no error") still refused.
    fail(s->abort_code == 0 ? SdoAbort::General : static_cast<SdoAbort>(s->abort_code), false, false);
    return true;
  }
  deadline_ns_ = now_ns + timeout_ns_;
  if (upload_) {
    if (!segmented_) {
      if (s->type != SdoFrameType::InitiateUploadResponse) {
        fail(SdoAbort::BadCommand, true, true);
        return true;
      }
      if (s->index != index_ || s->subindex != sub_) {
        fail(SdoAbort::General, true, true);
        return true;
      }
      if (s->expedited) {
        std::copy_n(s->data.begin(), s->data_len, buf_.begin());
        len_ = s->data_len;
        status_ = Status::Done;
        return true;
      }
      if (s->size_indicated) {
        if (s->size > kSdoMaxData) {
          fail(SdoAbort::OutOfMemory, true, true);
          return true;
        }
        expected_size_ = s->size;
      }
      segmented_ = true;
      toggle_ = false;
      queue(encode_sdo_upload_segment_request(node_, toggle_));
      return true;
    }
    if (s->type != SdoFrameType::UploadSegmentResponse) {
      fail(SdoAbort::BadCommand, true, true);
      return true;
    }
    if (s->toggle != toggle_) {
      fail(SdoAbort::ToggleBit, true, true);
      return true;
    }
    if (len_ + s->data_len > kSdoMaxData) {
      fail(SdoAbort::OutOfMemory, true, true);
      return true;
    }
    if (expected_size_ && len_ + s->data_len > *expected_size_) {
      fail(SdoAbort::TypeLengthHigh, true, true);
      return true;
    }
    std::copy_n(s->data.begin(), s->data_len, buf_.begin() + static_cast<std::ptrdiff_t>(len_));
    len_ += s->data_len;
    if (s->last) {
      if (expected_size_ && len_ != *expected_size_) {
        fail(SdoAbort::TypeLengthLow, true, true);
        return true;
      }
      status_ = Status::Done;
      return true;
    }
    toggle_ = !toggle_;
    queue(encode_sdo_upload_segment_request(node_, toggle_));
    return true;
  }
  // download
  if (!segmented_) {
    if (s->type != SdoFrameType::InitiateDownloadResponse) {
      fail(SdoAbort::BadCommand, true, true);
      return true;
    }
    if (s->index != index_ || s->subindex != sub_) {
      fail(SdoAbort::General, true, true);
      return true;
    }
    if (len_ <= 4) {
      status_ = Status::Done;
      return true;
    }
    segmented_ = true;
    toggle_ = false;
    send_next_download_segment();
    return true;
  }
  if (s->type != SdoFrameType::DownloadSegmentResponse) {
    fail(SdoAbort::BadCommand, true, true);
    return true;
  }
  if (s->toggle != toggle_) {
    fail(SdoAbort::ToggleBit, true, true);
    return true;
  }
  if (sent_ == len_) {
    status_ = Status::Done;
    return true;
  }
  toggle_ = !toggle_;
  send_next_download_segment();
  return true;
}

}  // namespace hdtorque::canopen
