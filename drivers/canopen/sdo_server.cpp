#include "drivers/canopen/sdo_server.h"

#include <algorithm>

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

SdoServer::SdoServer(ObjectDictionary& od, std::uint8_t node_id, std::int64_t timeout_ns)
    : od_(od), node_(node_id), timeout_ns_(timeout_ns) {}

can::CanFrame SdoServer::abort(std::uint16_t index, std::uint8_t sub, SdoAbort code) {
  state_ = State::Idle;
  ++aborts_sent_;
  last_abort_ = static_cast<std::uint32_t>(code);
  return encode_sdo_abort(node_, index, sub, static_cast<std::uint32_t>(code), false);
}

std::optional<can::CanFrame> SdoServer::poll(std::int64_t now_ns) {
  if (state_ != State::Idle && now_ns >= deadline_ns_) return abort(index_, sub_, SdoAbort::Timeout);
  return std::nullopt;
}

std::optional<can::CanFrame> SdoServer::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  if (f.extended || f.error || f.id != sdo_rx_cob_id(node_)) return std::nullopt;
  if (!enabled_) return std::nullopt;
  const auto s = decode_sdo_request(f);
  if (!s) {
    // Our COB-ID but not a valid SDO request (wrong length, RTR, inconsistent bits).
    return abort(0, 0, SdoAbort::BadCommand);
  }
  deadline_ns_ = now_ns + timeout_ns_;
  switch (s->type) {
    case SdoFrameType::Abort:
      state_ = State::Idle;
      return std::nullopt;

    case SdoFrameType::InitiateDownloadRequest: {
      state_ = State::Idle;
      index_ = s->index;
      sub_ = s->subindex;
      if (s->expedited) {
        std::size_t n = s->data_len;
        if (!s->size_indicated) {
          // Size not given: use the object's own length when it is numeric and shorter.
          const OdEntry* e = od_.find(s->index, s->subindex);
          if (e != nullptr && data_type_size(e->type) != 0 && data_type_size(e->type) < n) {
            n = data_type_size(e->type);
          }
        }
        const SdoAbort a = od_.write(s->index, s->subindex, {s->data.data(), n});
        if (a != SdoAbort::None) return abort(s->index, s->subindex, a);
        return encode_sdo_download_initiate_response(node_, s->index, s->subindex);
      }
      const OdEntry* e = od_.find(s->index, s->subindex);
      if (e == nullptr) {
        return abort(s->index, s->subindex, od_.has_index(s->index) ? SdoAbort::NoSubindex : SdoAbort::NoObject);
      }
      if (!access_writable(e->access)) return abort(s->index, s->subindex, SdoAbort::ReadOnly);
      if (s->size_indicated) {
        if (s->size > kSdoMaxData) return abort(s->index, s->subindex, SdoAbort::OutOfMemory);
        const std::size_t n = data_type_size(e->type);
        if (n != 0 && s->size != n) return abort(s->index, s->subindex, SdoAbort::TypeLength);
        expected_size_ = s->size;
      } else {
        expected_size_.reset();
      }
      state_ = State::Downloading;
      toggle_ = false;
      len_ = 0;
      return encode_sdo_download_initiate_response(node_, s->index, s->subindex);
    }

    case SdoFrameType::DownloadSegmentRequest: {
      if (state_ != State::Downloading) return abort(index_, sub_, SdoAbort::BadCommand);
      if (s->toggle != toggle_) return abort(index_, sub_, SdoAbort::ToggleBit);
      if (len_ + s->data_len > kSdoMaxData) return abort(index_, sub_, SdoAbort::OutOfMemory);
      if (expected_size_ && len_ + s->data_len > *expected_size_) {
        return abort(index_, sub_, SdoAbort::TypeLengthHigh);
      }
      std::copy_n(s->data.begin(), s->data_len, buf_.begin() + static_cast<std::ptrdiff_t>(len_));
      len_ += s->data_len;
      const bool t = toggle_;
      toggle_ = !toggle_;
      if (s->last) {
        state_ = State::Idle;
        if (expected_size_ && len_ != *expected_size_) return abort(index_, sub_, SdoAbort::TypeLengthLow);
        const SdoAbort a = od_.write(index_, sub_, {buf_.data(), len_});
        if (a != SdoAbort::None) return abort(index_, sub_, a);
      }
      return encode_sdo_download_segment_response(node_, t);
    }

    case SdoFrameType::InitiateUploadRequest: {
      state_ = State::Idle;
      index_ = s->index;
      sub_ = s->subindex;
      std::size_t n = 0;
      const SdoAbort a = od_.read(s->index, s->subindex, buf_, n);
      if (a != SdoAbort::None) return abort(s->index, s->subindex, a);
      if (n >= 1 && n <= 4) {
        return encode_sdo_upload_expedited_response(node_, s->index, s->subindex, {buf_.data(), n}, true);
      }
      state_ = State::Uploading;
      toggle_ = false;
      len_ = n;
      pos_ = 0;
      return encode_sdo_upload_initiate_response(node_, s->index, s->subindex, static_cast<std::uint32_t>(n));
    }

    case SdoFrameType::UploadSegmentRequest: {
      if (state_ != State::Uploading) return abort(index_, sub_, SdoAbort::BadCommand);
      if (s->toggle != toggle_) return abort(index_, sub_, SdoAbort::ToggleBit);
      const std::size_t chunk = std::min<std::size_t>(7, len_ - pos_);
      const bool last = pos_ + chunk == len_;
      auto r = encode_sdo_upload_segment_response(node_, toggle_, last, {buf_.data() + pos_, chunk});
      pos_ += chunk;
      toggle_ = !toggle_;
      if (last) state_ = State::Idle;
      return r;
    }

    default:
      return abort(s->index, s->subindex, SdoAbort::BadCommand);
  }
}

}  // namespace hdtorque::canopen
