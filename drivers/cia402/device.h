// CiA 402 device-side state machine (for the virtual drive): controlword -> state transitions
// 2..16 of the CiA 402 state diagram, statusword generation, fault and quick stop. RT-safe: no
// allocation; call on_controlword_from_rt() when the RPDO is latched (at SYNC) and statusword() when
// the TPDO is built.
//
// Transitions: 0/1 automatic at start-up (init_done()); 2 SOD->RTSO shutdown; 3 RTSO->SO switch on
// (3+4 when enable operation arrives in RTSO); 4 SO->OE enable operation; 5 OE->SO disable operation;
// 6 SO->RTSO shutdown; 7 RTSO->SOD disable voltage/quick stop; 8 OE->RTSO shutdown; 9 OE->SOD disable
// voltage; 10 SO->SOD disable voltage/quick stop; 11 OE->QSA quick stop; 12 QSA->SOD disable voltage
// or quick_stop_done() (option codes 0..4); 13 any -> FRA on raise_fault(); 14 FRA->Fault on
// fault_reaction_done(); 15 Fault->SOD on a rising edge of controlword bit 7; 16 QSA->OE enable
// operation (option codes 5..8 only).
// Torque: torque_allowed() only in Operation enabled; in Quick stop active the device ramps its
// torque to zero (quick_stop_active()); in every other state the output is off.
#pragma once

#include <cstdint>

#include "drivers/cia402/cia402.h"

namespace hdtorque::cia402 {

class DeviceStateMachine {
 public:
  struct Config {
    std::int16_t quick_stop_option_code = 2;  // 0x605A: 1..4 -> SOD after the stop, 5..8 stay in QSA
    bool remote = true;                       // statusword bit 9
  };

  DeviceStateMachine() : DeviceStateMachine(Config{}) {}
  explicit DeviceStateMachine(const Config& c) : cfg_(c) {}

  // Transition 1 (after power-on initialisation): NRTSO -> SOD.
  void init_done();
  // Applies the controlword; returns true if the state changed.
  bool on_controlword_from_rt(std::uint16_t controlword);
  // Transition 13: any state -> FRA, with 0x603F error code. No effect in FRA/Fault except the code.
  void raise_fault(std::uint16_t error_code);
  // Transition 14: FRA -> Fault (call when the fault reaction, e.g. torque ramp to zero, is done).
  void fault_reaction_done();
  // Transition 12 (automatic part): QSA -> SOD when the option code says so.
  void quick_stop_done();
  // Power cycle / NMT reset node: back to NRTSO.
  void reset();

  State state() const { return state_; }
  std::uint16_t statusword() const;
  bool torque_allowed() const { return state_ == State::operation_enabled; }
  bool quick_stop_active() const { return state_ == State::quick_stop_active; }
  bool fault() const { return state_ == State::fault || state_ == State::fault_reaction_active; }
  std::uint16_t error_code() const { return error_code_; }
  std::uint16_t last_controlword() const { return last_cw_; }

  void set_warning(bool on) { warning_ = on; }
  void set_target_reached(bool on) { target_reached_ = on; }
  void set_internal_limit(bool on) { internal_limit_ = on; }
  void set_quick_stop_option_code(std::int16_t c) { cfg_.quick_stop_option_code = c; }
  std::uint32_t transitions() const { return transitions_; }

 private:
  void go(State s);
  Config cfg_;
  State state_ = State::not_ready_to_switch_on;
  std::uint16_t last_cw_ = 0;
  std::uint16_t error_code_ = 0;
  bool warning_ = false;
  bool target_reached_ = false;
  bool internal_limit_ = false;
  std::uint32_t transitions_ = 0;
};

}  // namespace hdtorque::cia402
