#include "drivers/cia402/cia402.h"

namespace hdtorque::cia402 {

const char* state_name(State s) {
  switch (s) {
    case State::NotReadyToSwitchOn: return "not ready to switch on";
    case State::SwitchOnDisabled: return "switch on disabled";
    case State::ReadyToSwitchOn: return "ready to switch on";
    case State::SwitchedOn: return "switched on";
    case State::OperationEnabled: return "operation enabled";
    case State::QuickStopActive: return "quick stop active";
    case State::FaultReactionActive: return "fault reaction active";
    case State::Fault: return "fault";
    case State::Unknown: break;
  }
  return "unknown";
}

const char* command_name(Command c) {
  switch (c) {
    case Command::Shutdown: return "shutdown";
    case Command::SwitchOn: return "switch on / disable operation";
    case Command::EnableOperation: return "enable operation";
    case Command::DisableVoltage: return "disable voltage";
    case Command::QuickStop: return "quick stop";
    case Command::FaultReset: return "fault reset";
    case Command::None: break;
  }
  return "none";
}

State decode_statusword(std::uint16_t sw) {
  switch (sw & 0x4Fu) {
    case 0x00: return State::NotReadyToSwitchOn;
    case 0x40: return State::SwitchOnDisabled;
    case 0x0F: return State::FaultReactionActive;
    case 0x08: return State::Fault;
    default: break;
  }
  switch (sw & 0x6Fu) {
    case 0x21: return State::ReadyToSwitchOn;
    case 0x23: return State::SwitchedOn;
    case 0x27: return State::OperationEnabled;
    case 0x07: return State::QuickStopActive;
    default: break;
  }
  return State::Unknown;
}

std::uint16_t state_bits(State s) {
  switch (s) {
    case State::NotReadyToSwitchOn: return 0x0000;
    case State::SwitchOnDisabled: return 0x0040;
    case State::ReadyToSwitchOn: return 0x0021 | kSwVoltageEnabled;
    case State::SwitchedOn: return 0x0023 | kSwVoltageEnabled;
    case State::OperationEnabled: return 0x0027 | kSwVoltageEnabled;
    case State::QuickStopActive: return 0x0007 | kSwVoltageEnabled;
    case State::FaultReactionActive: return 0x000F | kSwVoltageEnabled;
    case State::Fault: return 0x0008;
    case State::Unknown: break;
  }
  return 0x0000;
}

Command decode_controlword(std::uint16_t cw) {
  if ((cw & kCwFaultReset) != 0) return Command::FaultReset;
  if ((cw & 0x02u) == 0x00u) return Command::DisableVoltage;
  if ((cw & 0x06u) == 0x02u) return Command::QuickStop;
  if ((cw & 0x07u) == 0x06u) return Command::Shutdown;
  if ((cw & 0x0Fu) == 0x07u) return Command::SwitchOn;
  return Command::EnableOperation;  // (cw & 0x0F) == 0x0F: the only pattern left
}

std::uint16_t encode_command(Command c) {
  switch (c) {
    case Command::Shutdown: return kCmdShutdown;
    case Command::SwitchOn: return kCmdSwitchOn;
    case Command::EnableOperation: return kCmdEnableOperation;
    case Command::DisableVoltage: return kCmdDisableVoltage;
    case Command::QuickStop: return kCmdQuickStop;
    case Command::FaultReset: return kCmdFaultReset;
    case Command::None: break;
  }
  return kCmdDisableVoltage;
}

}  // namespace hdtorque::cia402
