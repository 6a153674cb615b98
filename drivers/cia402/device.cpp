#include "drivers/cia402/device.h"

namespace hdtorque::cia402 {

void DeviceStateMachine::go(State s) {
  if (s != state_) {
    state_ = s;
    ++transitions_;
  }
}

void DeviceStateMachine::init_done() {
  if (state_ == State::NotReadyToSwitchOn) go(State::SwitchOnDisabled);
}

void DeviceStateMachine::reset() {
  state_ = State::NotReadyToSwitchOn;
  last_cw_ = 0;
  error_code_ = 0;
}

bool DeviceStateMachine::on_controlword_from_rt(std::uint16_t cw) {
  const State before = state_;
  const bool reset_edge = (cw & kCwFaultReset) != 0 && (last_cw_ & kCwFaultReset) == 0;
  last_cw_ = cw;
  if (state_ == State::Fault) {
    if (reset_edge) {
      error_code_ = 0;
      go(State::SwitchOnDisabled);  // transition 15
    }
    return state_ != before;
  }
  if (state_ == State::FaultReactionActive || state_ == State::NotReadyToSwitchOn) return false;
  const Command c = decode_controlword(static_cast<std::uint16_t>(cw & ~kCwFaultReset));
  const bool qs_stays = cfg_.quick_stop_option_code >= 5 && cfg_.quick_stop_option_code <= 8;
  switch (state_) {
    case State::SwitchOnDisabled:
      if (c == Command::Shutdown) go(State::ReadyToSwitchOn);  // 2
      break;
    case State::ReadyToSwitchOn:
      if (c == Command::SwitchOn) go(State::SwitchedOn);                                  // 3
      else if (c == Command::EnableOperation) go(State::OperationEnabled);                // 3 + 4
      else if (c == Command::DisableVoltage || c == Command::QuickStop) go(State::SwitchOnDisabled);  // 7
      break;
    case State::SwitchedOn:
      if (c == Command::EnableOperation) go(State::OperationEnabled);  // 4
      else if (c == Command::Shutdown) go(State::ReadyToSwitchOn);     // 6
      else if (c == Command::DisableVoltage || c == Command::QuickStop) go(State::SwitchOnDisabled);  // 10
      break;
    case State::OperationEnabled:
      if (c == Command::SwitchOn) go(State::SwitchedOn);                  // 5
      else if (c == Command::Shutdown) go(State::ReadyToSwitchOn);        // 8
      else if (c == Command::DisableVoltage) go(State::SwitchOnDisabled); // 9
      else if (c == Command::QuickStop) go(State::QuickStopActive);       // 11
      break;
    case State::QuickStopActive:
      if (c == Command::DisableVoltage) go(State::SwitchOnDisabled);                // 12
      else if (c == Command::EnableOperation && qs_stays) go(State::OperationEnabled);  // 16
      break;
    default:
      break;
  }
  return state_ != before;
}

void DeviceStateMachine::raise_fault(std::uint16_t code) {
  error_code_ = code;
  if (state_ == State::Fault || state_ == State::FaultReactionActive) return;
  go(State::FaultReactionActive);  // 13
}

void DeviceStateMachine::fault_reaction_done() {
  if (state_ == State::FaultReactionActive) go(State::Fault);  // 14
}

void DeviceStateMachine::quick_stop_done() {
  const bool qs_stays = cfg_.quick_stop_option_code >= 5 && cfg_.quick_stop_option_code <= 8;
  if (state_ == State::QuickStopActive && !qs_stays) go(State::SwitchOnDisabled);  // 12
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
