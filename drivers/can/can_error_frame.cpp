#include "drivers/can/can_error_frame.h"

#include <linux/can.h>
#include <linux/can/error.h>

#include <cstdio>
#include <string_view>

namespace hdtorque::can {

bool CanErrorFrame::rx_overflow() const noexcept {
  return controller_problem && (controller_status & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
}
bool CanErrorFrame::tx_overflow() const noexcept {
  return controller_problem && (controller_status & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
}
bool CanErrorFrame::error_warning() const noexcept {
  return controller_problem && (controller_status & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
}
bool CanErrorFrame::error_passive() const noexcept {
  return controller_problem && (controller_status & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0;
}

CanBusState CanErrorFrame::bus_state() const noexcept {
  if (bus_off) return CanBusState::bus_off;
  if (error_passive()) return CanBusState::error_passive;
  if (error_warning()) return CanBusState::error_warning;
  if (restarted) return CanBusState::error_active;
  if (controller_problem && (controller_status & CAN_ERR_CRTL_ACTIVE) != 0) return CanBusState::error_active;
  if (protocol_violation && (protocol_type & CAN_ERR_PROT_ACTIVE) != 0) return CanBusState::error_active;
  return CanBusState::unchanged;
}

bool decode_error_frame(const CanFrame& frame, CanErrorFrame& out) noexcept {
  if (!frame.error) return false;
  CanErrorFrame e;
  e.classes = frame.id & CAN_ERR_MASK;
  // Drivers always send 8 data bytes (CAN_ERR_DLC); treat missing bytes as zero.
  auto byte = [&](std::size_t i) -> std::uint8_t { return i < frame.len ? frame.data[i] : std::uint8_t{0}; };
  e.tx_timeout = (e.classes & CAN_ERR_TX_TIMEOUT) != 0;
  e.lost_arbitration = (e.classes & CAN_ERR_LOSTARB) != 0;
  if (e.lost_arbitration) e.arbitration_bit = byte(0);
  e.controller_problem = (e.classes & CAN_ERR_CRTL) != 0;
  if (e.controller_problem) e.controller_status = byte(1);
  e.protocol_violation = (e.classes & CAN_ERR_PROT) != 0;
  if (e.protocol_violation) {
    e.protocol_type = byte(2);
    e.protocol_location = byte(3);
  }
  e.transceiver_problem = (e.classes & CAN_ERR_TRX) != 0;
  if (e.transceiver_problem) e.transceiver_status = byte(4);
  e.no_ack = (e.classes & CAN_ERR_ACK) != 0;
  e.bus_off = (e.classes & CAN_ERR_BUSOFF) != 0;
  e.bus_error = (e.classes & CAN_ERR_BUSERROR) != 0;
  e.restarted = (e.classes & CAN_ERR_RESTARTED) != 0;
  e.counters_valid = (e.classes & CAN_ERR_CNT) != 0;
  if (e.counters_valid) {
    e.tx_error_counter = byte(6);
    e.rx_error_counter = byte(7);
  }
  out = e;
  return true;
}

namespace {

std::string_view protocol_location_text(std::uint8_t loc) {
  switch (loc) {
    case CAN_ERR_PROT_LOC_SOF: return "start of frame";
    case CAN_ERR_PROT_LOC_ID28_21: return "ID bits 28-21 (11-bit: 10-3)";
    case CAN_ERR_PROT_LOC_ID20_18: return "ID bits 20-18 (11-bit: 2-0)";
    case CAN_ERR_PROT_LOC_SRTR: return "substitute RTR (11-bit: RTR)";
    case CAN_ERR_PROT_LOC_IDE: return "identifier extension";
    case CAN_ERR_PROT_LOC_ID17_13: return "ID bits 17-13";
    case CAN_ERR_PROT_LOC_ID12_05: return "ID bits 12-5";
    case CAN_ERR_PROT_LOC_ID04_00: return "ID bits 4-0";
    case CAN_ERR_PROT_LOC_RTR: return "RTR";
    case CAN_ERR_PROT_LOC_RES1: return "reserved bit 1";
    case CAN_ERR_PROT_LOC_RES0: return "reserved bit 0";
    case CAN_ERR_PROT_LOC_DLC: return "data length code";
    case CAN_ERR_PROT_LOC_DATA: return "data field";
    case CAN_ERR_PROT_LOC_CRC_SEQ: return "CRC sequence";
    case CAN_ERR_PROT_LOC_CRC_DEL: return "CRC delimiter";
    case CAN_ERR_PROT_LOC_ACK: return "ACK slot";
    case CAN_ERR_PROT_LOC_ACK_DEL: return "ACK delimiter";
    case CAN_ERR_PROT_LOC_EOF: return "end of frame";
    case CAN_ERR_PROT_LOC_INTERM: return "intermission";
    default: return {};
  }
}

std::string_view transceiver_text(std::uint8_t s) {
  switch (s) {
    case CAN_ERR_TRX_CANH_NO_WIRE: return "CANH no wire";
    case CAN_ERR_TRX_CANH_SHORT_TO_BAT: return "CANH short to BAT";
    case CAN_ERR_TRX_CANH_SHORT_TO_VCC: return "CANH short to VCC";
    case CAN_ERR_TRX_CANH_SHORT_TO_GND: return "CANH short to GND";
    case CAN_ERR_TRX_CANL_NO_WIRE: return "CANL no wire";
    case CAN_ERR_TRX_CANL_SHORT_TO_BAT: return "CANL short to BAT";
    case CAN_ERR_TRX_CANL_SHORT_TO_VCC: return "CANL short to VCC";
    case CAN_ERR_TRX_CANL_SHORT_TO_GND: return "CANL short to GND";
    case CAN_ERR_TRX_CANL_SHORT_TO_CANH: return "CANL short to CANH";
    default: return {};
  }
}

std::string& append_hex(std::string& s, std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%02X", v);
  s += b;
  return s;
}

class Joiner {
 public:
  explicit Joiner(std::string& out, std::string_view sep) : out_(out), sep_(sep) {}
  std::string& next() {
    if (!first_) out_ += sep_;
    first_ = false;
    return out_;
  }
  bool empty() const { return first_; }

 private:
  std::string& out_;
  std::string_view sep_;
  bool first_ = true;
};

}  // namespace

std::string_view to_string(CanBusState s) noexcept {
  switch (s) {
    case CanBusState::unchanged: return "unchanged";
    case CanBusState::error_active: return "error-active";
    case CanBusState::error_warning: return "error-warning";
    case CanBusState::error_passive: return "error-passive";
    case CanBusState::bus_off: return "bus-off";
  }
  return "unknown";
}

std::string describe_error_frame(const CanErrorFrame& e) {
  std::string out;
  Joiner parts(out, "; ");
  if (e.bus_off) parts.next() += "bus-off";
  if (e.restarted) parts.next() += "controller restarted";
  if (e.controller_problem) {
    std::string& s = parts.next();
    s += "controller problem";
    const std::uint8_t c = e.controller_status;
    if (c == CAN_ERR_CRTL_UNSPEC) {
      s += " (unspecified)";
    } else {
      s += ": ";
      Joiner items(s, ", ");
      if (c & CAN_ERR_CRTL_RX_OVERFLOW) items.next() += "rx buffer overflow";
      if (c & CAN_ERR_CRTL_TX_OVERFLOW) items.next() += "tx buffer overflow";
      if (c & CAN_ERR_CRTL_RX_PASSIVE) items.next() += "rx error-passive";
      else if (c & CAN_ERR_CRTL_RX_WARNING) items.next() += "rx error-warning";
      if (c & CAN_ERR_CRTL_TX_PASSIVE) items.next() += "tx error-passive";
      else if (c & CAN_ERR_CRTL_TX_WARNING) items.next() += "tx error-warning";
      if (c & CAN_ERR_CRTL_ACTIVE) items.next() += "back to error-active";
      if (c & 0x80) {
        append_hex(items.next() += "unknown status ", c);
      }
    }
  }
  if (e.protocol_violation) {
    std::string& s = parts.next();
    s += "protocol violation";
    const std::uint8_t t = e.protocol_type;
    if (t != CAN_ERR_PROT_UNSPEC) {
      s += ": ";
      Joiner items(s, ", ");
      if (t & CAN_ERR_PROT_BIT) items.next() += "bit error";
      if (t & CAN_ERR_PROT_FORM) items.next() += "frame format error";
      if (t & CAN_ERR_PROT_STUFF) items.next() += "bit-stuffing error";
      if (t & CAN_ERR_PROT_BIT0) items.next() += "could not send a dominant bit";
      if (t & CAN_ERR_PROT_BIT1) items.next() += "could not send a recessive bit";
      if (t & CAN_ERR_PROT_OVERLOAD) items.next() += "bus overload";
      if (t & CAN_ERR_PROT_ACTIVE) items.next() += "active error announcement";
      if (t & CAN_ERR_PROT_TX) items.next() += "while transmitting";
    }
    const std::string_view loc = protocol_location_text(e.protocol_location);
    if (!loc.empty()) {
      s += " in ";
      s += loc;
    } else if (e.protocol_location != CAN_ERR_PROT_LOC_UNSPEC) {
      append_hex(s += " at location ", e.protocol_location);
    }
  }
  if (e.no_ack) parts.next() += "no ACK on transmission";
  if (e.bus_error) parts.next() += "bus error";
  if (e.tx_timeout) parts.next() += "tx timeout";
  if (e.lost_arbitration) {
    std::string& s = parts.next();
    s += "lost arbitration";
    if (e.arbitration_bit != 0) s += " at bit " + std::to_string(e.arbitration_bit);
  }
  if (e.transceiver_problem) {
    std::string& s = parts.next();
    s += "transceiver problem";
    const std::string_view t = transceiver_text(e.transceiver_status);
    if (!t.empty()) {
      s += ": ";
      s += t;
    } else if (e.transceiver_status != CAN_ERR_TRX_UNSPEC) {
      append_hex(s += ": status ", e.transceiver_status);
    }
  }
  if (e.counters_valid) {
    parts.next() += "error counters tx " + std::to_string(e.tx_error_counter) + " rx " +
                    std::to_string(e.rx_error_counter);
  }
  if (parts.empty()) {
    out = "error frame without a known class";
    if (e.classes != 0) append_hex(out += " (classes ", e.classes) += ")";
  }
  return out;
}

}  // namespace hdtorque::can
