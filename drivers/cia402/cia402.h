// CiA 402 (IEC 61800-7-201) drive state machine: statusword decoding, controlword commands,
// and the object indices this project uses. Pure functions, RT-safe.
//
// Statusword 0x6041 bits: 0 ready to switch on, 1 switched on, 2 operation enabled, 3 fault,
// 4 voltage enabled, 5 quick stop (0 = active), 6 switch on disabled, 7 warning, 9 remote,
// 10 target reached, 11 internal limit active, 12/13 mode specific, 8/14/15 manufacturer.
//   state                  mask   value      state                  mask   value
//   Not ready to switch on 0x4F   0x00       Operation enabled      0x6F   0x27
//   Switch on disabled     0x4F   0x40       Quick stop active      0x6F   0x07
//   Ready to switch on     0x6F   0x21       Fault reaction active  0x4F   0x0F
//   Switched on            0x6F   0x23       Fault                  0x4F   0x08
// Controlword 0x6040 commands (bits 7, 3, 2, 1, 0):
//   Shutdown 0x06 (0xxx110), Switch on 0x07 (00111), Enable operation 0x0F (01111),
//   Disable voltage 0x00 (0xx0x), Quick stop 0x02 (0x01x), Disable operation 0x07 (00111),
//   Fault reset: rising edge of bit 7 (0x80).
#pragma once

#include <cstdint>

namespace hdtorque::cia402 {

enum class State : std::uint8_t {
  not_ready_to_switch_on,
  switch_on_disabled,
  ready_to_switch_on,
  switched_on,
  operation_enabled,
  quick_stop_active,
  fault_reaction_active,
  fault,
  unknown,  // a statusword that matches no state (bad input)
};

const char* state_name(State s);

// Statusword bits.
inline constexpr std::uint16_t kSwReadyToSwitchOn = 1u << 0;
inline constexpr std::uint16_t kSwSwitchedOn = 1u << 1;
inline constexpr std::uint16_t kSwOperationEnabled = 1u << 2;
inline constexpr std::uint16_t kSwFault = 1u << 3;
inline constexpr std::uint16_t kSwVoltageEnabled = 1u << 4;
inline constexpr std::uint16_t kSwQuickStop = 1u << 5;  // 0 = quick stop active
inline constexpr std::uint16_t kSwSwitchOnDisabled = 1u << 6;
inline constexpr std::uint16_t kSwWarning = 1u << 7;
inline constexpr std::uint16_t kSwRemote = 1u << 9;
inline constexpr std::uint16_t kSwTargetReached = 1u << 10;
inline constexpr std::uint16_t kSwInternalLimit = 1u << 11;

// Controlword bits and commands.
inline constexpr std::uint16_t kCwSwitchOn = 1u << 0;
inline constexpr std::uint16_t kCwEnableVoltage = 1u << 1;
inline constexpr std::uint16_t kCwQuickStop = 1u << 2;  // 0 = quick stop
inline constexpr std::uint16_t kCwEnableOperation = 1u << 3;
inline constexpr std::uint16_t kCwFaultReset = 1u << 7;
inline constexpr std::uint16_t kCwHalt = 1u << 8;

inline constexpr std::uint16_t kCmdShutdown = 0x0006;
inline constexpr std::uint16_t kCmdSwitchOn = 0x0007;
inline constexpr std::uint16_t kCmdDisableOperation = 0x0007;
inline constexpr std::uint16_t kCmdEnableOperation = 0x000F;
inline constexpr std::uint16_t kCmdDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCmdQuickStop = 0x0002;
inline constexpr std::uint16_t kCmdFaultReset = 0x0080;

enum class Command : std::uint8_t {
  shutdown,
  switch_on,         // = disable operation when in Operation enabled
  enable_operation,  // switch on + enable operation
  disable_voltage,
  quick_stop,
  fault_reset,  // bit 7 set (the edge is detected by the device)
  none,         // never returned by decode_controlword (every pattern is a command); a placeholder
};

const char* command_name(Command c);

// Statusword -> state (masks above). RT-safe.
State decode_statusword(std::uint16_t statusword);
// The state bits a device in `s` reports (bits 0,1,2,3,5,6; plus 4 voltage enabled where applicable).
std::uint16_t state_bits(State s);
// Controlword -> command (bit 7 set -> FaultReset). RT-safe.
Command decode_controlword(std::uint16_t controlword);
// The controlword for a command.
std::uint16_t encode_command(Command c);

// Objects (index, subindex 0).
inline constexpr std::uint16_t kObjErrorCode = 0x603F;
inline constexpr std::uint16_t kObjControlword = 0x6040;
inline constexpr std::uint16_t kObjStatusword = 0x6041;
inline constexpr std::uint16_t kObjQuickStopOptionCode = 0x605A;
inline constexpr std::uint16_t kObjModesOfOperation = 0x6060;
inline constexpr std::uint16_t kObjModesOfOperationDisplay = 0x6061;
inline constexpr std::uint16_t kObjPositionActualValue = 0x6064;
inline constexpr std::uint16_t kObjVelocityActualValue = 0x606C;
inline constexpr std::uint16_t kObjTargetTorque = 0x6071;       // I16, per mille of 0x6076
inline constexpr std::uint16_t kObjMaxTorque = 0x6072;          // U16, per mille of 0x6076
inline constexpr std::uint16_t kObjRatedTorque = 0x6076;        // U32, mNm
inline constexpr std::uint16_t kObjTorqueActualValue = 0x6077;  // I16, per mille of 0x6076
inline constexpr std::uint16_t kObjSupportedDriveModes = 0x6502;
inline constexpr std::int8_t kModeCst = 10;

}  // namespace hdtorque::cia402
