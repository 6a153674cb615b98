#include "drivers/cia402/cia402.h"

namespace hdtorque::cia402 {

const char* state_name(State s) {
  switch (s) {
    case State::not_ready_to_switch_on: return "not ready to switch on";
    case State::switch_on_disabled: return "switch on disabled";
    case State::ready_to_switch_on: return "ready to switch on";
    case State::switched_on: return "switched on";
    case State::operation_enabled: return "operation enabled";
    case State::quick_stop_active: return "quick stop active";
    case State::fault_reaction_active: return "fault reaction active";
    case State::fault: return "fault";
    case State::unknown: break;
  }
  return "unknown";
}

const char* command_name(Command c) {
  switch (c) {
    case Command::shutdown: return "shutdown";
    case Command::switch_on: return "switch on / disable operation";
    case Command::enable_operation: return "enable operation";
    case Command::disable_voltage: return "disable voltage";
    case Command::quick_stop: return "quick stop";
    case Command::fault_reset: return "fault reset";
    case Command::none: break;
  }
  return "none";
}

State decode_statusword(std::uint16_t sw) {
  switch (sw & 0x4Fu) {
    case 0x00: return State::not_ready_to_switch_on;
    case 0x40: return State::switch_on_disabled;
    case 0x0F: return State::fault_reaction_active;
    case 0x08: return State::fault;
    default: break;
  }
  switch (sw & 0x6Fu) {
    case 0x21: return State::ready_to_switch_on;
    case 0x23: return State::switched_on;
    case 0x27: return State::operation_enabled;
    case 0x07: return State::quick_stop_active;
    default: break;
  }
  return State::unknown;
}

std::uint16_t state_bits(State s) {
  switch (s) {
    case State::not_ready_to_switch_on: return 0x0000;
    case State::switch_on_disabled: return 0x0040;
    case State::ready_to_switch_on: return 0x0021 | kSwVoltageEnabled;
    case State::switched_on: return 0x0023 | kSwVoltageEnabled;
    case State::operation_enabled: return 0x0027 | kSwVoltageEnabled;
    case State::quick_stop_active: return 0x0007 | kSwVoltageEnabled;
    case State::fault_reaction_active: return 0x000F | kSwVoltageEnabled;
    case State::fault: return 0x0008;
    case State::unknown: break;
  }
  return 0x0000;
}

Command decode_controlword(std::uint16_t cw) {
  if ((cw & kCwFaultReset) != 0) return Command::fault_reset;
  if ((cw & 0x02u) == 0x00u) return Command::disable_voltage;
  if ((cw & 0x06u) == 0x02u) return Command::quick_stop;
  if ((cw & 0x07u) == 0x06u) return Command::shutdown;
  if ((cw & 0x0Fu) == 0x07u) return Command::switch_on;
  return Command::enable_operation;  // (cw & 0x0F) == 0x0F: the only pattern left
}

std::uint16_t encode_command(Command c) {
  switch (c) {
    case Command::shutdown: return kCmdShutdown;
    case Command::switch_on: return kCmdSwitchOn;
    case Command::enable_operation: return kCmdEnableOperation;
    case Command::disable_voltage: return kCmdDisableVoltage;
    case Command::quick_stop: return kCmdQuickStop;
    case Command::fault_reset: return kCmdFaultReset;
    case Command::none: break;
  }
  return kCmdDisableVoltage;
}

}  // namespace hdtorque::cia402
