#include "drivers/cia402/master.h"

namespace hdtorque::cia402 {

const char* target_name(Target t) {
  switch (t) {
    case Target::switch_on_disabled: return "switch on disabled";
    case Target::ready_to_switch_on: return "ready to switch on";
    case Target::switched_on: return "switched on";
    case Target::operation_enabled: return "operation enabled";
    case Target::quick_stop: return "quick stop";
  }
  return "?";
}

std::uint16_t next_controlword(State s, Target t) {
  switch (s) {
    case State::switch_on_disabled:
      return (t == Target::ready_to_switch_on || t == Target::switched_on || t == Target::operation_enabled)
                 ? kCmdShutdown
                 : kCmdDisableVoltage;
    case State::ready_to_switch_on:
      switch (t) {
        case Target::operation_enabled:
        case Target::switched_on: return kCmdSwitchOn;
        case Target::ready_to_switch_on: return kCmdShutdown;
        case Target::switch_on_disabled: return kCmdDisableVoltage;
        case Target::quick_stop: return kCmdQuickStop;
      }
      break;
    case State::switched_on:
      switch (t) {
        case Target::operation_enabled: return kCmdEnableOperation;
        case Target::switched_on: return kCmdSwitchOn;
        case Target::ready_to_switch_on:
        case Target::switch_on_disabled: return kCmdShutdown;
        case Target::quick_stop: return kCmdQuickStop;
      }
      break;
    case State::operation_enabled:
      switch (t) {
        case Target::operation_enabled: return kCmdEnableOperation;
        case Target::switched_on:
        case Target::ready_to_switch_on:
        case Target::switch_on_disabled: return kCmdDisableOperation;
        case Target::quick_stop: return kCmdQuickStop;
      }
      break;
    case State::quick_stop_active:
      return t == Target::quick_stop ? kCmdQuickStop : kCmdDisableVoltage;
    case State::not_ready_to_switch_on:
    case State::fault_reaction_active:
    case State::fault:
    case State::unknown:
      break;
  }
  return kCmdDisableVoltage;
}

bool MasterStateMachine::at_target() const {
  switch (target_) {
    case Target::switch_on_disabled: return state_ == State::switch_on_disabled;
    case Target::ready_to_switch_on: return state_ == State::ready_to_switch_on;
    case Target::switched_on: return state_ == State::switched_on;
    case Target::operation_enabled: return state_ == State::operation_enabled;
    case Target::quick_stop: return state_ == State::quick_stop_active || state_ == State::switch_on_disabled;
  }
  return false;
}

std::uint16_t MasterStateMachine::step_from_rt(std::uint16_t statusword) {
  const bool was_fault = fault();
  state_ = decode_statusword(statusword);
  std::uint16_t cw = kCmdDisableVoltage;
  if (state_ == State::unknown) {
    ++unknown_;
  } else if (fault()) {
    if (!was_fault) ++faults_;
    if (state_ == State::fault_reaction_active && reset_requested_ &&
        ++reset_armed_cycles_ > cfg_.fault_reset_cycles) {
      // The drive never reached Fault: the request does not wait for a later fault.
      reset_requested_ = false;
      ++dropped_resets_;
    }
    if (state_ == State::fault && reset_requested_) {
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
