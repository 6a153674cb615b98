// CiA 402 master-side state machine for the RT loop: from the drive's statusword each cycle, the
// controlword that moves it one transition towards the requested target, and back. RT-safe: no
// allocation, no blocking; step_from_rt() is a few comparisons.
//
// Targets and the path taken (one transition per cycle; the drive answers in its next TPDO):
//   OperationEnabled: SOD -shutdown 0x06-> RTSO -switch on 0x07-> SO -enable 0x0F-> OE
//   SwitchedOn / ReadyToSwitchOn / SwitchOnDisabled: downwards one step at a time
//     OE -0x07-> SO -0x06-> RTSO -0x00-> SOD (graceful: torque off first, then voltage)
//   QuickStop: OE -0x02-> QSA (drive ramps to zero), then holds 0x02.
// From QSA towards any other target: disable voltage 0x00 (-> SOD), then up again.
// Fault: holds 0x00 (bit 7 low). request_fault_reset() sends one rising edge of bit 7: 0x00 for at
// least one cycle, then 0x80 for fault_reset_cycles cycles or until the drive leaves Fault.
// A reset request is honoured only for the fault the drive reports when it is taken: the next
// statusword decoded after the request must be Fault (or Fault reaction active, which the drive
// leaves for Fault by itself; at most fault_reset_cycles statuswords), else the request is dropped
// (counted in dropped_fault_resets()). A later fault is never reset by an old request.
// Unknown statusword: 0x00 (disable voltage), counted.
#pragma once

#include <cstdint>

#include "drivers/cia402/cia402.h"

namespace hdtorque::cia402 {

enum class Target : std::uint8_t { switch_on_disabled, ready_to_switch_on, switched_on, operation_enabled, quick_stop };

const char* target_name(Target t);

// The controlword that moves a drive in `current` one step towards `target` (pure, table-tested).
// Fault and FRA give 0x00 (the reset edge is the stateful part in MasterStateMachine).
std::uint16_t next_controlword(State current, Target target);

class MasterStateMachine {
 public:
  struct Config {
    std::uint32_t fault_reset_cycles = 10;  // how long bit 7 is held high at most
  };

  MasterStateMachine() : MasterStateMachine(Config{}) {}
  explicit MasterStateMachine(const Config& c) : cfg_(c) {}

  void set_target(Target t) { target_ = t; }
  Target target() const { return target_; }
  // Arms one fault reset (rising edge of bit 7) for the fault the drive is in now: dropped at the
  // next statusword that is not Fault / Fault reaction active (see the head of this file).
  void request_fault_reset() {
    reset_requested_ = true;
    reset_armed_cycles_ = 0;
  }
  bool fault_reset_pending() const { return reset_requested_; }
  std::uint32_t dropped_fault_resets() const { return dropped_resets_; }

  // One RT cycle: decode the statusword, return the controlword to send (bits 0..3 and 7).
  std::uint16_t step_from_rt(std::uint16_t statusword);

  State state() const { return state_; }
  bool at_target() const;
  // True only when the drive reports Operation enabled and the target is OperationEnabled: the
  // controller's torque may be sent; otherwise the target torque must be 0.
  bool torque_allowed() const { return state_ == State::operation_enabled && target_ == Target::operation_enabled; }
  bool fault() const { return state_ == State::fault || state_ == State::fault_reaction_active; }
  std::uint32_t unknown_statuswords() const { return unknown_; }
  std::uint32_t faults_seen() const { return faults_; }
  std::uint16_t last_controlword() const { return last_cw_; }

 private:
  Config cfg_;
  Target target_ = Target::switch_on_disabled;
  State state_ = State::unknown;
  bool reset_requested_ = false;
  std::uint32_t reset_phase_cycles_ = 0;  // 0: idle; >0: cycles with bit 7 high
  bool reset_low_sent_ = false;
  std::uint32_t reset_armed_cycles_ = 0;  // statuswords in Fault reaction active since the request
  std::uint32_t dropped_resets_ = 0;
  std::uint16_t last_cw_ = 0;
  std::uint32_t unknown_ = 0;
  std::uint32_t faults_ = 0;
};

}  // namespace hdtorque::cia402
