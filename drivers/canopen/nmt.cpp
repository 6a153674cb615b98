#include "drivers/canopen/nmt.h"

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

const char* nmt_command_name(NmtCommand c) {
  switch (c) {
    case NmtCommand::start: return "start";
    case NmtCommand::stop: return "stop";
    case NmtCommand::enter_pre_operational: return "enter pre-operational";
    case NmtCommand::reset_node: return "reset node";
    case NmtCommand::reset_communication: return "reset communication";
  }
  return "unknown";
}

const char* nmt_state_name(NmtState s) {
  switch (s) {
    case NmtState::boot_up: return "boot-up";
    case NmtState::stopped: return "stopped";
    case NmtState::operational: return "operational";
    case NmtState::pre_operational: return "pre-operational";
  }
  return "unknown";
}

can::CanFrame encode_nmt(NmtCommand command, std::uint8_t node) {
  can::CanFrame f;
  f.id = kCobNmt;
  f.len = 2;
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

std::optional<NmtMessage> decode_nmt(const can::CanFrame& f) {
  if (f.id != kCobNmt || f.extended || f.rtr || f.error || f.len != 2) return std::nullopt;
  if (f.data[1] > 127) return std::nullopt;
  switch (f.data[0]) {
    case 0x01: case 0x02: case 0x80: case 0x81: case 0x82:
      return NmtMessage{static_cast<NmtCommand>(f.data[0]), f.data[1]};
    default:
      return std::nullopt;
  }
}

can::CanFrame encode_heartbeat(std::uint8_t node, NmtState state) {
  can::CanFrame f;
  f.id = heartbeat_cob_id(node);
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

std::optional<HeartbeatMessage> decode_heartbeat(const can::CanFrame& f) {
  if (f.extended || f.rtr || f.error || f.len != 1) return std::nullopt;
  if (f.id < 0x701 || f.id > 0x77F) return std::nullopt;
  const auto s = static_cast<std::uint8_t>(f.data[0] & 0x7Fu);
  switch (s) {
    case 0x00: case 0x04: case 0x05: case 0x7F:
      return HeartbeatMessage{static_cast<std::uint8_t>(f.id - kCobHeartbeatBase), static_cast<NmtState>(s)};
    default:
      return std::nullopt;
  }
}

NmtSlave::NmtSlave(std::uint8_t node_id) : node_(node_id) {}

void NmtSlave::queue(const can::CanFrame& f) {
  if (tx_count_ == 4) {  // drop the oldest: a newer state report supersedes it
    tx_head_ = static_cast<std::uint8_t>((tx_head_ + 1) % 4);
    --tx_count_;
  }
  tx_[(tx_head_ + tx_count_) % 4] = f;
  ++tx_count_;
}

bool NmtSlave::pop_tx(can::CanFrame& out) {
  if (tx_count_ == 0) return false;
  out = tx_[tx_head_];
  tx_head_ = static_cast<std::uint8_t>((tx_head_ + 1) % 4);
  --tx_count_;
  return true;
}

void NmtSlave::boot(std::int64_t now_ns) {
  booted_ = true;
  state_ = NmtState::pre_operational;
  tx_count_ = 0;
  queue(encode_bootup(node_));
  next_heartbeat_ns_ = now_ns + std::int64_t{heartbeat_ms_} * 1'000'000;
}

NmtSlave::Action NmtSlave::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  const auto m = decode_nmt(f);
  if (!m || !booted_) return Action::none;
  if (m->node != 0 && m->node != node_) return Action::none;
  NmtState next = state_;
  switch (m->command) {
    case NmtCommand::start: next = NmtState::operational; break;
    case NmtCommand::stop: next = NmtState::stopped; break;
    case NmtCommand::enter_pre_operational: next = NmtState::pre_operational; break;
    case NmtCommand::reset_node: booted_ = false; return Action::reset_node;
    case NmtCommand::reset_communication: booted_ = false; return Action::reset_communication;
  }
  if (next == state_) return Action::none;
  state_ = next;
  (void)now_ns;
  return Action::state_changed;
}

void NmtSlave::poll(std::int64_t now_ns) {
  if (!booted_ || heartbeat_ms_ == 0) return;
  if (now_ns < next_heartbeat_ns_) return;
  if (!muted_) queue(encode_heartbeat(node_, state_));
  const std::int64_t period = std::int64_t{heartbeat_ms_} * 1'000'000;
  next_heartbeat_ns_ += period;
  if (next_heartbeat_ns_ <= now_ns) next_heartbeat_ns_ = now_ns + period;  // no burst after a stall
}

void NmtSlave::set_heartbeat_period_ms(std::uint16_t ms, std::int64_t now_ns) {
  heartbeat_ms_ = ms;
  next_heartbeat_ns_ = now_ns + std::int64_t{ms} * 1'000'000;
}

}  // namespace hdtorque::canopen
