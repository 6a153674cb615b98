#include "drivers/cia402/device.h"

namespace hdtorque::cia402 {

void DeviceStateMachine::go(State s) {
  if (s != state_) {
    state_ = s;
    ++transitions_;
  }
}

void DeviceStateMachine::init_done() {
  if (state_ == State::not_ready_to_switch_on) go(State::switch_on_disabled);
}

void DeviceStateMachine::reset() {
  state_ = State::not_ready_to_switch_on;
  last_cw_ = 0;
  error_code_ = 0;
}

bool DeviceStateMachine::on_controlword_from_rt(std::uint16_t cw) {
  const State before = state_;
  const bool reset_edge = (cw & kCwFaultReset) != 0 && (last_cw_ & kCwFaultReset) == 0;
  last_cw_ = cw;
  if (state_ == State::fault) {
    if (reset_edge) {
      error_code_ = 0;
      go(State::switch_on_disabled);  // transition 15
    }
    return state_ != before;
  }
  if (state_ == State::fault_reaction_active || state_ == State::not_ready_to_switch_on) return false;
  const Command c = decode_controlword(static_cast<std::uint16_t>(cw & ~kCwFaultReset));
  const bool qs_stays = cfg_.quick_stop_option_code >= 5 && cfg_.quick_stop_option_code <= 8;
  switch (state_) {
    case State::switch_on_disabled:
      if (c == Command::shutdown) go(State::ready_to_switch_on);  // 2
      break;
    case State::ready_to_switch_on:
      if (c == Command::switch_on) go(State::switched_on);                                  // 3
      else if (c == Command::enable_operation) go(State::operation_enabled);                // 3 + 4
      else if (c == Command::disable_voltage || c == Command::quick_stop) go(State::switch_on_disabled);  // 7
      break;
    case State::switched_on:
      if (c == Command::enable_operation) go(State::operation_enabled);  // 4
      else if (c == Command::shutdown) go(State::ready_to_switch_on);     // 6
      else if (c == Command::disable_voltage || c == Command::quick_stop) go(State::switch_on_disabled);  // 10
      break;
    case State::operation_enabled:
      if (c == Command::switch_on) go(State::switched_on);                  // 5
      else if (c == Command::shutdown) go(State::ready_to_switch_on);        // 8
      else if (c == Command::disable_voltage) go(State::switch_on_disabled); // 9
      else if (c == Command::quick_stop) go(State::quick_stop_active);       // 11
      break;
    case State::quick_stop_active:
      if (c == Command::disable_voltage) go(State::switch_on_disabled);                // 12
      else if (c == Command::enable_operation && qs_stays) go(State::operation_enabled);  // 16
      break;
    default:
      break;
  }
  return state_ != before;
}

void DeviceStateMachine::raise_fault(std::uint16_t code) {
  error_code_ = code;
  if (state_ == State::fault || state_ == State::fault_reaction_active) return;
  go(State::fault_reaction_active);  // 13
}

void DeviceStateMachine::fault_reaction_done() {
  if (state_ == State::fault_reaction_active) go(State::fault);  // 14
}

void DeviceStateMachine::quick_stop_done() {
  const bool qs_stays = cfg_.quick_stop_option_code >= 5 && cfg_.quick_stop_option_code <= 8;
  if (state_ == State::quick_stop_active && !qs_stays) go(State::switch_on_disabled);  // 12
}

std::uint16_t DeviceStateMachine::statusword() const {
  std::uint16_t sw = state_bits(state_);
  if (warning_) sw |= kSwWarning;
  if (cfg_.remote) sw |= kSwRemote;
  if (target_reached_) sw |= kSwTargetReached;
  if (internal_limit_) sw |= kSwInternalLimit;
  return sw;
}

}  // namespace hdtorque::cia402
