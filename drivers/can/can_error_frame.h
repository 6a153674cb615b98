// CanErrorFrame: what a SocketCAN error frame (CAN_ERR_FLAG, see <linux/can/error.h>) says.
//
// The kernel reports controller and bus problems as frames whose identifier holds error classes
// (CAN_ERR_TX_TIMEOUT ... CAN_ERR_CNT) and whose 8 data bytes hold the details:
//   data[0] bit of lost arbitration     data[1] controller status (CAN_ERR_CRTL_*)
//   data[2] protocol violation type     data[3] protocol violation location (CAN_ERR_PROT_LOC_*)
//   data[4] transceiver status          data[6] / data[7] tx / rx error counter (CAN_ERR_CNT)
// A socket receives them only with an error mask (CanSocketOptions::error_mask).
//
// decode_error_frame is pure and allocation-free (usable on the RT thread); describe_error_frame
// builds text for logs (non-RT).
#pragma once

#include <cstdint>
#include <string>

#include "drivers/can/can_frame.h"

namespace hdtorque::can {

// The bus state an error frame announces, most severe first.
enum class CanBusState : std::uint8_t {
  unchanged = 0,    // the frame does not announce a state change
  error_active,     // recovered (CAN_ERR_CRTL_ACTIVE, CAN_ERR_PROT_ACTIVE) or restarted
  error_warning,    // an error counter reached 96
  error_passive,    // an error counter reached 128
  bus_off,          // the controller left the bus (tx error counter > 255)
};

struct CanErrorFrame {
  std::uint32_t classes = 0;  // CAN_ERR_* class bits of the identifier

  bool tx_timeout = false;         // CAN_ERR_TX_TIMEOUT
  bool lost_arbitration = false;   // CAN_ERR_LOSTARB
  std::uint8_t arbitration_bit = 0;  // data[0]; 0 = unspecified
  bool controller_problem = false; // CAN_ERR_CRTL
  std::uint8_t controller_status = 0;  // data[1]
  bool protocol_violation = false; // CAN_ERR_PROT
  std::uint8_t protocol_type = 0;      // data[2]
  std::uint8_t protocol_location = 0;  // data[3]
  bool transceiver_problem = false;  // CAN_ERR_TRX
  std::uint8_t transceiver_status = 0;  // data[4]
  bool no_ack = false;             // CAN_ERR_ACK: nobody acknowledged a transmitted frame
  bool bus_off = false;            // CAN_ERR_BUSOFF
  bool bus_error = false;          // CAN_ERR_BUSERROR
  bool restarted = false;          // CAN_ERR_RESTARTED: controller restarted after bus-off
  bool counters_valid = false;     // CAN_ERR_CNT
  std::uint8_t tx_error_counter = 0;   // data[6]
  std::uint8_t rx_error_counter = 0;   // data[7]

  // Controller status details (data[1]).
  bool rx_overflow() const noexcept;
  bool tx_overflow() const noexcept;
  bool error_warning() const noexcept;  // rx or tx reached the warning level
  bool error_passive() const noexcept;  // rx or tx reached the error-passive level
  CanBusState bus_state() const noexcept;
};

// Decodes `frame`. Returns false (out untouched) when frame.error is not set.
bool decode_error_frame(const CanFrame& frame, CanErrorFrame& out) noexcept;

// "bus-off", "controller problem: rx error-passive, tx error-warning", "protocol violation:
// bit-stuffing error in ID bits 28-21", "no ACK", "error counters tx 128 rx 0", joined by "; ".
std::string describe_error_frame(const CanErrorFrame& e);
std::string_view to_string(CanBusState s) noexcept;

}  // namespace hdtorque::can
