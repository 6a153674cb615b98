#include <gtest/gtest.h>
#include <linux/can/error.h>

#include "drivers/can/can_error_frame.h"

namespace hdtorque::can {
namespace {

// An error frame as a SocketCAN driver reports it: class bits in the id, 8 data bytes.
CanFrame error_frame(std::uint32_t classes, std::array<std::uint8_t, 8> data = {}) {
  CanFrame f;
  f.error = true;
  f.id = classes;
  f.len = 8;
  f.data = data;
  return f;
}

TEST(CanErrorFrame, data_frame_is_not_decoded) {
  CanFrame f;
  f.id = CAN_ERR_BUSOFF;
  CanErrorFrame e;
  e.bus_off = true;  // must stay untouched
  EXPECT_FALSE(decode_error_frame(f, e));
  EXPECT_TRUE(e.bus_off);
}

TEST(CanErrorFrame, bus_off) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_BUSOFF), e));
  EXPECT_TRUE(e.bus_off);
  EXPECT_EQ(e.bus_state(), CanBusState::bus_off);
  EXPECT_EQ(describe_error_frame(e), "bus-off");
}

TEST(CanErrorFrame, controller_error_passive_and_warning_with_counters) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(
      error_frame(CAN_ERR_CRTL | CAN_ERR_CNT, {0, CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_WARNING, 0, 0, 0, 0, 100, 130}), e));
  EXPECT_TRUE(e.controller_problem);
  EXPECT_TRUE(e.error_passive());
  EXPECT_TRUE(e.error_warning());
  EXPECT_FALSE(e.rx_overflow());
  EXPECT_EQ(e.bus_state(), CanBusState::error_passive);
  ASSERT_TRUE(e.counters_valid);
  EXPECT_EQ(e.tx_error_counter, 100);
  EXPECT_EQ(e.rx_error_counter, 130);
  EXPECT_EQ(describe_error_frame(e), "controller problem: rx error-passive, tx error-warning; error counters tx 100 rx 130");
}

TEST(CanErrorFrame, controller_warning_only) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_WARNING}), e));
  EXPECT_EQ(e.bus_state(), CanBusState::error_warning);
  EXPECT_FALSE(e.counters_valid);
}

TEST(CanErrorFrame, controller_overflow_and_recovery) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_RX_OVERFLOW}), e));
  EXPECT_TRUE(e.rx_overflow());
  EXPECT_EQ(e.bus_state(), CanBusState::unchanged);
  EXPECT_EQ(describe_error_frame(e), "controller problem: rx buffer overflow");
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_ACTIVE}), e));
  EXPECT_EQ(e.bus_state(), CanBusState::error_active);
  EXPECT_EQ(describe_error_frame(e), "controller problem: back to error-active");
}

TEST(CanErrorFrame, protocol_violation_type_and_location) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(
      error_frame(CAN_ERR_PROT | CAN_ERR_BUSERROR, {0, 0, CAN_ERR_PROT_STUFF | CAN_ERR_PROT_TX, CAN_ERR_PROT_LOC_ID28_21}), e));
  EXPECT_TRUE(e.protocol_violation);
  EXPECT_TRUE(e.bus_error);
  EXPECT_EQ(e.protocol_type, CAN_ERR_PROT_STUFF | CAN_ERR_PROT_TX);
  EXPECT_EQ(e.protocol_location, CAN_ERR_PROT_LOC_ID28_21);
  EXPECT_EQ(describe_error_frame(e),
            "protocol violation: bit-stuffing error, while transmitting in ID bits 28-21 (11-bit: 10-3); bus error");
}

TEST(CanErrorFrame, no_ack_restart_timeout_arbitration_transceiver) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_ACK), e));
  EXPECT_TRUE(e.no_ack);
  EXPECT_EQ(describe_error_frame(e), "no ACK on transmission");
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_RESTARTED), e));
  EXPECT_EQ(e.bus_state(), CanBusState::error_active);
  EXPECT_EQ(describe_error_frame(e), "controller restarted");
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB, {7}), e));
  EXPECT_TRUE(e.tx_timeout);
  EXPECT_EQ(e.arbitration_bit, 7);
  EXPECT_EQ(describe_error_frame(e), "tx timeout; lost arbitration at bit 7");
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_TRX, {0, 0, 0, 0, CAN_ERR_TRX_CANL_SHORT_TO_GND}), e));
  EXPECT_EQ(describe_error_frame(e), "transceiver problem: CANL short to GND");
}

TEST(CanErrorFrame, details_of_absent_classes_are_ignored) {
  // Bytes set but their class bit not: a driver's leftovers must not be reported.
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_ACK, {9, CAN_ERR_CRTL_TX_PASSIVE, 0xFF, 0xFF, 0xFF, 0, 200, 200}), e));
  EXPECT_FALSE(e.error_passive());
  EXPECT_EQ(e.arbitration_bit, 0);
  EXPECT_FALSE(e.counters_valid);
  EXPECT_EQ(e.bus_state(), CanBusState::unchanged);
}

TEST(CanErrorFrame, short_frame_reads_missing_bytes_as_zero) {
  CanFrame f = error_frame(CAN_ERR_CNT, {0, 0, 0, 0, 0, 0, 50, 60});
  f.len = 7;
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(f, e));
  EXPECT_EQ(e.tx_error_counter, 50);
  EXPECT_EQ(e.rx_error_counter, 0);
}

TEST(CanErrorFrame, unknown_class_is_named) {
  CanErrorFrame e;
  ASSERT_TRUE(decode_error_frame(error_frame(0x1000), e));
  EXPECT_EQ(describe_error_frame(e), "error frame without a known class (classes 0x1000)");
  EXPECT_EQ(to_string(CanBusState::bus_off), "bus-off");
}

}  // namespace
}  // namespace hdtorque::can
