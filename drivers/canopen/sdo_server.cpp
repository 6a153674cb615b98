#include "drivers/canopen/sdo_server.h"

#include <algorithm>

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

SdoServer::SdoServer(ObjectDictionary& od, std::uint8_t node_id, std::int64_t timeout_ns)
    : od_(od), node_(node_id), timeout_ns_(timeout_ns) {}

can::CanFrame SdoServer::abort(std::uint16_t index, std::uint8_t sub, SdoAbort code) {
  state_ = State::idle;
  ++aborts_sent_;
  last_abort_ = static_cast<std::uint32_t>(code);
  return encode_sdo_abort(node_, index, sub, static_cast<std::uint32_t>(code), false);
}

std::optional<can::CanFrame> SdoServer::poll(std::int64_t now_ns) {
  if (state_ != State::idle && now_ns >= deadline_ns_) return abort(index_, sub_, SdoAbort::timeout);
  return std::nullopt;
}

std::optional<can::CanFrame> SdoServer::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  if (f.extended || f.error || f.id != sdo_rx_cob_id(node_)) return std::nullopt;
  if (!enabled_) return std::nullopt;
  const auto s = decode_sdo_request(f);
  if (!s) {
    // Our COB-ID but not a valid SDO request (wrong length, RTR, inconsistent bits).
    return abort(0, 0, SdoAbort::bad_command);
  }
  deadline_ns_ = now_ns + timeout_ns_;
  switch (s->type) {
    case SdoFrameType::abort:
      state_ = State::idle;
      return std::nullopt;

    case SdoFrameType::initiate_download_request:
      return on_initiate_download(*s);
    case SdoFrameType::download_segment_request:
      return on_download_segment(*s);
    case SdoFrameType::initiate_upload_request:
      return on_initiate_upload(*s);
    case SdoFrameType::upload_segment_request:
      return on_upload_segment(*s);

    default:
      return abort(s->index, s->subindex, SdoAbort::bad_command);
  }
}

can::CanFrame SdoServer::on_initiate_download(const SdoFrame& s) {
  state_ = State::idle;
  index_ = s.index;
  sub_ = s.subindex;
  if (s.expedited) {
    std::size_t n = s.data_len;
    if (!s.size_indicated) {
      // Size not given: use the object's own length when it is numeric and shorter.
      const OdEntry* e = od_.find(s.index, s.subindex);
      if (e != nullptr && data_type_size(e->type) != 0 && data_type_size(e->type) < n) {
        n = data_type_size(e->type);
      }
    }
    const SdoAbort a = od_.write(s.index, s.subindex, {s.data.data(), n});
    if (a != SdoAbort::none) return abort(s.index, s.subindex, a);
    return encode_sdo_download_initiate_response(node_, s.index, s.subindex);
  }
  const OdEntry* e = od_.find(s.index, s.subindex);
  if (e == nullptr) {
    return abort(s.index, s.subindex, od_.has_index(s.index) ? SdoAbort::no_subindex : SdoAbort::no_object);
  }
  if (!access_writable(e->access)) return abort(s.index, s.subindex, SdoAbort::read_only);
  if (s.size_indicated) {
    if (s.size > kSdoMaxData) return abort(s.index, s.subindex, SdoAbort::out_of_memory);
    const std::size_t n = data_type_size(e->type);
    if (n != 0 && s.size != n) return abort(s.index, s.subindex, SdoAbort::type_length);
    expected_size_ = s.size;
  } else {
    expected_size_.reset();
  }
  state_ = State::downloading;
  toggle_ = false;
  len_ = 0;
  return encode_sdo_download_initiate_response(node_, s.index, s.subindex);
}

can::CanFrame SdoServer::on_download_segment(const SdoFrame& s) {
  if (state_ != State::downloading) return abort(index_, sub_, SdoAbort::bad_command);
  if (s.toggle != toggle_) return abort(index_, sub_, SdoAbort::toggle_bit);
  if (len_ + s.data_len > kSdoMaxData) return abort(index_, sub_, SdoAbort::out_of_memory);
  if (expected_size_ && len_ + s.data_len > *expected_size_) {
    return abort(index_, sub_, SdoAbort::type_length_high);
  }
  std::copy_n(s.data.begin(), s.data_len, buf_.begin() + static_cast<std::ptrdiff_t>(len_));
  len_ += s.data_len;
  const bool t = toggle_;
  toggle_ = !toggle_;
  if (s.last) {
    state_ = State::idle;
    if (expected_size_ && len_ != *expected_size_) return abort(index_, sub_, SdoAbort::type_length_low);
    const SdoAbort a = od_.write(index_, sub_, {buf_.data(), len_});
    if (a != SdoAbort::none) return abort(index_, sub_, a);
  }
  return encode_sdo_download_segment_response(node_, t);
}

can::CanFrame SdoServer::on_initiate_upload(const SdoFrame& s) {
  state_ = State::idle;
  index_ = s.index;
  sub_ = s.subindex;
  std::size_t n = 0;
  const SdoAbort a = od_.read(s.index, s.subindex, buf_, n);
  if (a != SdoAbort::none) return abort(s.index, s.subindex, a);
  if (n >= 1 && n <= 4) {
    return encode_sdo_upload_expedited_response(node_, s.index, s.subindex, {buf_.data(), n}, true);
  }
  state_ = State::uploading;
  toggle_ = false;
  len_ = n;
  pos_ = 0;
  return encode_sdo_upload_initiate_response(node_, s.index, s.subindex, static_cast<std::uint32_t>(n));
}

can::CanFrame SdoServer::on_upload_segment(const SdoFrame& s) {
  if (state_ != State::uploading) return abort(index_, sub_, SdoAbort::bad_command);
  if (s.toggle != toggle_) return abort(index_, sub_, SdoAbort::toggle_bit);
  const std::size_t chunk = std::min<std::size_t>(7, len_ - pos_);
  const bool last = pos_ + chunk == len_;
  auto r = encode_sdo_upload_segment_response(node_, toggle_, last, {buf_.data() + pos_, chunk});
  pos_ += chunk;
  toggle_ = !toggle_;
  if (last) state_ = State::idle;
  return r;
}

}  // namespace hdtorque::canopen
