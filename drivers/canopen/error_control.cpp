#include "drivers/canopen/error_control.h"

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

HeartbeatConsumer::HeartbeatConsumer(std::uint8_t node, std::int64_t timeout_ns)
    : node_(node), timeout_ns_(timeout_ns) {}

void HeartbeatConsumer::arm(std::int64_t now_ns) {
  armed_ = true;
  timed_out_ = false;
  last_ns_ = now_ns;
}

HeartbeatConsumer::Event HeartbeatConsumer::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  if (f.extended || f.error || f.id != heartbeat_cob_id(node_)) return Event::none;
  const auto hb = decode_heartbeat(f);
  if (!hb) return Event::malformed;
  const bool was_timed_out = timed_out_;
  const bool first = !seen_;
  const NmtState prev = state_;
  armed_ = true;
  seen_ = true;
  timed_out_ = false;
  last_ns_ = now_ns;
  state_ = hb->state;
  if (hb->state == NmtState::boot_up) {
    if (bootup_expected_) {
      bootup_expected_ = false;
      return Event::boot_up;
    }
    ++reboots_;
    return Event::rebooted;
  }
  if (was_timed_out) return Event::recovered;
  if (first || prev != hb->state) return Event::state_changed;
  return Event::none;
}

HeartbeatConsumer::Event HeartbeatConsumer::poll(std::int64_t now_ns) {
  if (!armed_ || timed_out_ || timeout_ns_ <= 0) return Event::none;
  if (now_ns - last_ns_ > timeout_ns_) {
    timed_out_ = true;
    ++timeouts_;
    return Event::timed_out;
  }
  return Event::none;
}

EmcyConsumer::EmcyConsumer(std::uint8_t node, std::uint32_t storm_max, std::int64_t storm_window_ns)
    : node_(node), storm_max_(storm_max), window_ns_(storm_window_ns) {}

const EmcyMessage& EmcyConsumer::history(std::size_t i) const {
  static const EmcyMessage kNone{};
  if (i >= hist_count_) return kNone;
  return hist_[(hist_head_ + hist_.size() - 1 - i) % hist_.size()];
}

EmcyConsumer::Event EmcyConsumer::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  if (f.extended || f.error || f.id != emcy_cob_id(node_)) return Event::none;
  const auto m = decode_emcy(f);
  if (!m) {
    ++malformed_;
    return Event::malformed;
  }
  ++received_;
  last_ = *m;
  hist_[hist_head_] = *m;
  hist_head_ = (hist_head_ + 1) % hist_.size();
  if (hist_count_ < hist_.size()) ++hist_count_;
  active_ = m->code != kEmcyNoError;

  if (in_window_ == 0 || now_ns - window_start_ns_ > window_ns_) {
    window_start_ns_ = now_ns;
    in_window_ = 0;
    storm_ = false;
  }
  ++in_window_;
  if (in_window_ > storm_max_) {
    if (!storm_) {
      storm_ = true;
      return Event::storm;
    }
    ++suppressed_;
    return Event::suppressed;
  }
  return m->code == kEmcyNoError ? Event::error_reset : Event::emcy;
}

}  // namespace hdtorque::canopen
