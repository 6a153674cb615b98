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
  if (f.extended || f.error || f.id != heartbeat_cob_id(node_)) return Event::None;
  const auto hb = decode_heartbeat(f);
  if (!hb) return Event::Malformed;
  const bool was_timed_out = timed_out_;
  const bool first = !seen_;
  const NmtState prev = state_;
  armed_ = true;
  seen_ = true;
  timed_out_ = false;
  last_ns_ = now_ns;
  state_ = hb->state;
  if (hb->state == NmtState::BootUp) {
    if (bootup_expected_) {
      bootup_expected_ = false;
      return Event::BootUp;
    }
    ++reboots_;
    return Event::Rebooted;
  }
  if (was_timed_out) return Event::Recovered;
  if (first || prev != hb->state) return Event::StateChanged;
  return Event::None;
}

HeartbeatConsumer::Event HeartbeatConsumer::poll(std::int64_t now_ns) {
  if (!armed_ || timed_out_ || timeout_ns_ <= 0) return Event::None;
  if (now_ns - last_ns_ > timeout_ns_) {
    timed_out_ = true;
    ++timeouts_;
    return Event::TimedOut;
  }
  return Event::None;
}

EmcyConsumer::EmcyConsumer(std::uint8_t node, std::uint32_t storm_max, std::int64_t storm_window_ns)
    : node_(node), storm_max_(storm_max), window_ns_(storm_window_ns) {}

const EmcyMessage& EmcyConsumer::history(std::size_t i) const {
  static const EmcyMessage kNone{};
  if (i >= hist_count_) return kNone;
  return hist_[(hist_head_ + hist_.size() - 1 - i) % hist_.size()];
}

EmcyConsumer::Event EmcyConsumer::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  if (f.extended || f.error || f.id != emcy_cob_id(node_)) return Event::None;
  const auto m = decode_emcy(f);
  if (!m) {
    ++malformed_;
    return Event::Malformed;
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
      return Event::Storm;
    }
    ++suppressed_;
    return Event::Suppressed;
  }
  return m->code == kEmcyNoError ? Event::ErrorReset : Event::Emcy;
}

}  // namespace hdtorque::canopen
