#include "drivers/cia402/master.h"

namespace hdtorque::cia402 {

const char* target_name(Target t) {
  switch (t) {
    case Target::SwitchOnDisabled: return "switch on disabled";
    case Target::ReadyToSwitchOn: return "ready to switch on";
    case Target::SwitchedOn: return "switched on";
    case Target::OperationEnabled: return "operation enabled";
    case Target::QuickStop: return "quick stop";
  }
  return "?";
}

std::uint16_t next_controlword(State s, Target t) {
  switch (s) {
    case State::SwitchOnDisabled:
      return (t == Target::ReadyToSwitchOn || t == Target::SwitchedOn || t == Target::OperationEnabled)
                 ? kCmdShutdown
                 : kCmdDisableVoltage;
    case State::ReadyToSwitchOn:
      switch (t) {
        case Target::OperationEnabled:
        case Target::SwitchedOn: return kCmdSwitchOn;
        case Target::ReadyToSwitchOn: return kCmdShutdown;
        case Target::SwitchOnDisabled: return kCmdDisableVoltage;
        case Target::QuickStop: return kCmdQuickStop;
      }
      break;
    case State::SwitchedOn:
      switch (t) {
        case Target::OperationEnabled: return kCmdEnableOperation;
        case Target::SwitchedOn: return kCmdSwitchOn;
        case Target::ReadyToSwitchOn:
        case Target::SwitchOnDisabled: return kCmdShutdown;
        case Target::QuickStop: return kCmdQuickStop;
      }
      break;
    case State::OperationEnabled:
      switch (t) {
        case Target::OperationEnabled: return kCmdEnableOperation;
        case Target::SwitchedOn:
        case Target::ReadyToSwitchOn:
        case Target::SwitchOnDisabled: return kCmdDisableOperation;
        case Target::QuickStop: return kCmdQuickStop;
      }
      break;
    case State::QuickStopActive:
      return t == Target::QuickStop ? kCmdQuickStop : kCmdDisableVoltage;
    case State::NotReadyToSwitchOn:
    case State::FaultReactionActive:
    case State::Fault:
    case State::Unknown:
      break;
  }
  return kCmdDisableVoltage;
}

bool MasterStateMachine::at_target() const {
  switch (target_) {
    case Target::SwitchOnDisabled: return state_ == State::SwitchOnDisabled;
    case Target::ReadyToSwitchOn: return state_ == State::ReadyToSwitchOn;
    case Target::SwitchedOn: return state_ == State::SwitchedOn;
    case Target::OperationEnabled: return state_ == State::OperationEnabled;
    case Target::QuickStop: return state_ == State::QuickStopActive || state_ == State::SwitchOnDisabled;
  }
  return false;
}

std::uint16_t MasterStateMachine::step_from_rt(std::uint16_t statusword) {
  const bool was_fault = fault();
  state_ = decode_statusword(statusword);
  std::uint16_t cw = kCmdDisableVoltage;
  if (state_ == State::Unknown) {
    ++unknown_;
  } else if (fault()) {
    if (!was_fault) ++faults_;
    if (state_ == State::FaultReactionActive && reset_requested_ &&
        ++reset_armed_cycles_ > cfg_.fault_reset_cycles) {
      // The drive never reached Fault: the request does not wait for a later fault.
      reset_requested_ = false;
      ++dropped_resets_;
    }
    if (state_ == State::Fault && reset_requested_) {
      if (!reset_low_sent_) {
        reset_low_sent_ = true;  // bit 7 low for one cycle: the next 0x80 is a rising edge
      } else if (reset_phase_cycles_ < cfg_.fault_reset_cycles) {
        ++reset_phase_cycles_;
        cw = kCmdFaultReset;
      } else {
        // The drive did not leave Fault: give up this request; bit 7 goes low again.
        reset_requested_ = false;
        reset_low_sent_ = false;
        reset_phase_cycles_ = 0;
      }
    }
  } else {
    if (reset_phase_cycles_ > 0) {  // the reset worked
      reset_requested_ = false;
      reset_low_sent_ = false;
      reset_phase_cycles_ = 0;
    } else if (reset_requested_) {
      // Armed while the drive is not in Fault: nothing to reset now, and a fault that comes later
      // is not this request's to reset (the supervisor decides on it).
      reset_requested_ = false;
      reset_low_sent_ = false;
      ++dropped_resets_;
    }
    cw = next_controlword(state_, target_);
  }
  last_cw_ = cw;
  return cw;
}

}  // namespace hdtorque::cia402
