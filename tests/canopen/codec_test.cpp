#include <gtest/gtest.h>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/sync.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::C;
using test::F;

TEST(NmtCodec, commands_are_two_bytes_specifier_then_node) {
  EXPECT_EQ(C(encode_nmt(NmtCommand::start, 5)), "000#0105");
  EXPECT_EQ(C(encode_nmt(NmtCommand::stop, 5)), "000#0205");
  EXPECT_EQ(C(encode_nmt(NmtCommand::enter_pre_operational, 0)), "000#8000");
  EXPECT_EQ(C(encode_nmt(NmtCommand::reset_node, 127)), "000#817F");
  EXPECT_EQ(C(encode_nmt(NmtCommand::reset_communication, 5)), "000#8205");
  const auto m = decode_nmt(F("000#8205"));
  ASSERT_TRUE(m);
  EXPECT_EQ(m->command, NmtCommand::reset_communication);
  EXPECT_EQ(m->node, 5);
}

TEST(NmtCodec, rejects_wrong_length_unknown_specifier_and_node_above_127) {
  EXPECT_FALSE(decode_nmt(F("000#01")));
  EXPECT_FALSE(decode_nmt(F("000#010500")));
  EXPECT_FALSE(decode_nmt(F("000#0305")));
  EXPECT_FALSE(decode_nmt(F("000#0180")));
  EXPECT_FALSE(decode_nmt(F("001#0105")));
}

TEST(HeartbeatCodec, four_states_byte_exact_and_toggle_bit_masked) {
  EXPECT_EQ(C(encode_bootup(5)), "705#00");
  EXPECT_EQ(C(encode_heartbeat(5, NmtState::stopped)), "705#04");
  EXPECT_EQ(C(encode_heartbeat(5, NmtState::operational)), "705#05");
  EXPECT_EQ(C(encode_heartbeat(5, NmtState::pre_operational)), "705#7F");
  const auto hb = decode_heartbeat(F("77F#85"));  // node guarding toggle bit set
  ASSERT_TRUE(hb);
  EXPECT_EQ(hb->node, 127);
  EXPECT_EQ(hb->state, NmtState::operational);
}

TEST(HeartbeatCodec, rejects_bad_length_state_and_node_zero) {
  EXPECT_FALSE(decode_heartbeat(F("705#")));
  EXPECT_FALSE(decode_heartbeat(F("705#0500")));
  EXPECT_FALSE(decode_heartbeat(F("705#03")));
  EXPECT_FALSE(decode_heartbeat(F("700#05")));
  EXPECT_FALSE(decode_heartbeat(F("705#R")));
}

TEST(SyncCodec, zero_byte_and_counter_forms) {
  EXPECT_EQ(C(encode_sync()), "080#");
  EXPECT_EQ(C(encode_sync(7)), "080#07");
  ASSERT_TRUE(decode_sync(F("080#")));
  EXPECT_FALSE(decode_sync(F("080#"))->counter.has_value());
  EXPECT_EQ(decode_sync(F("080#2A"))->counter.value(), 42);
  EXPECT_FALSE(decode_sync(F("080#0102")));
  EXPECT_FALSE(decode_sync(F("081#")));
}

TEST(SyncProducer, counter_runs_one_to_overflow_and_wraps) {
  SyncProducer p(3);
  EXPECT_EQ(C(p.next_from_rt()), "080#01");
  EXPECT_EQ(C(p.next_from_rt()), "080#02");
  EXPECT_EQ(C(p.next_from_rt()), "080#03");
  EXPECT_EQ(C(p.next_from_rt()), "080#01");
  SyncProducer none;
  EXPECT_EQ(C(none.next_from_rt()), "080#");
}

TEST(SyncProducer, reports_the_counter_it_sent_and_treats_overflow_one_as_no_counter) {
  SyncProducer p(2);
  EXPECT_EQ(p.counter(), 0);
  (void)p.next_from_rt();
  EXPECT_EQ(p.counter(), 1);
  EXPECT_EQ(C(p.next_from_rt()), "080#02");
  EXPECT_EQ(p.counter(), 2);
  EXPECT_EQ(C(p.next_from_rt()), "080#01");
  EXPECT_EQ(p.counter(), 1);
  SyncProducer one(1);
  EXPECT_EQ(one.counter_overflow(), 0);
  EXPECT_EQ(C(one.next_from_rt()), "080#");
  EXPECT_EQ(one.counter(), 0);
}

TEST(SyncCounter, lateness_of_a_sample_is_the_counter_difference_modulo_overflow) {
  EXPECT_EQ(sync_counter_lateness(7, 7, 240), 0);
  EXPECT_EQ(sync_counter_lateness(9, 7, 240), 2);
  EXPECT_EQ(sync_counter_lateness(1, 240, 240), 1);   // across the wrap
  EXPECT_EQ(sync_counter_lateness(2, 231, 240), 11);
  EXPECT_EQ(sync_counter_lateness(1, 2, 3), 2);
  EXPECT_EQ(sync_counter_lateness(3, 0, 240), -1);    // 0: the drive saw a SYNC without counter
  EXPECT_EQ(sync_counter_lateness(3, 241, 240), -1);  // not a counter value
  EXPECT_EQ(sync_counter_lateness(0, 3, 240), -1);
  EXPECT_EQ(sync_counter_lateness(3, 3, 0), -1);      // no counter configured
  EXPECT_EQ(next_sync_counter(0, 4), 1);
  EXPECT_EQ(next_sync_counter(3, 4), 4);
  EXPECT_EQ(next_sync_counter(4, 4), 1);
  EXPECT_TRUE(valid_sync_counter_overflow(0));
  EXPECT_FALSE(valid_sync_counter_overflow(1));
  EXPECT_TRUE(valid_sync_counter_overflow(2));
  EXPECT_TRUE(valid_sync_counter_overflow(240));
  EXPECT_FALSE(valid_sync_counter_overflow(241));
}

TEST(EmcyCodec, code_little_endian_register_then_five_manufacturer_bytes) {
  EmcyMessage m;
  m.node = 5;
  m.code = 0x2310;
  m.error_register = 0x03;
  m.manufacturer = {1, 2, 3, 4, 5};
  EXPECT_EQ(C(encode_emcy(m)), "085#1023030102030405");
  const auto d = decode_emcy(F("085#1023030102030405"));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->node, 5);
  EXPECT_EQ(d->code, 0x2310);
  EXPECT_EQ(d->error_register, 0x03);
  EXPECT_EQ(d->manufacturer[4], 5);
  EXPECT_FALSE(decode_emcy(F("085#10230301")));  // short
  EXPECT_FALSE(decode_emcy(F("080#1023030102030405")));  // that is SYNC
}

TEST(EmcyCodec, code_table_names_exact_codes_and_falls_back_to_class) {
  EXPECT_STREQ(emcy_code_text(0x0000), "error reset or no error");
  EXPECT_STREQ(emcy_code_text(0x2310), "continuous over-current (device output side)");
  EXPECT_STREQ(emcy_code_text(0x8130), "life guard error or heartbeat error");
  EXPECT_STREQ(emcy_code_text(0x8250), "RPDO timeout");
  EXPECT_STREQ(emcy_code_text(0x2399), "current, device output side");  // class 0x23xx
  EXPECT_STREQ(emcy_code_text(0x4321), "drive temperature");
  EXPECT_STREQ(emcy_code_text(0xFF42), "device specific");
}

TEST(CobId, predefined_connection_set_and_classification) {
  EXPECT_EQ(tpdo_cob_id(1, 5), 0x185u);
  EXPECT_EQ(rpdo_cob_id(1, 5), 0x205u);
  EXPECT_EQ(tpdo_cob_id(4, 5), 0x485u);
  EXPECT_EQ(rpdo_cob_id(4, 5), 0x505u);
  EXPECT_EQ(sdo_tx_cob_id(5), 0x585u);
  EXPECT_EQ(sdo_rx_cob_id(5), 0x605u);
  EXPECT_EQ(heartbeat_cob_id(5), 0x705u);
  EXPECT_EQ(emcy_cob_id(5), 0x085u);
  struct Row {
    std::uint32_t id;
    FrameKind kind;
    unsigned node, pdo;
  };
  const Row rows[] = {
      {0x000, FrameKind::nmt, 0, 0},   {0x080, FrameKind::sync, 0, 0},      {0x085, FrameKind::emcy, 5, 0},
      {0x100, FrameKind::time, 0, 0},  {0x185, FrameKind::tpdo, 5, 1},      {0x205, FrameKind::rpdo, 5, 1},
      {0x2FF, FrameKind::tpdo, 127, 2}, {0x305, FrameKind::rpdo, 5, 2},     {0x485, FrameKind::tpdo, 5, 4},
      {0x505, FrameKind::rpdo, 5, 4},  {0x585, FrameKind::sdo_tx, 5, 0},     {0x605, FrameKind::sdo_rx, 5, 0},
      {0x705, FrameKind::nmt_error_control, 5, 0}, {0x700, FrameKind::unknown, 0, 0},
      {0x7E5, FrameKind::unknown, 0, 0},  // LSS
      {0x180, FrameKind::unknown, 0, 0},
  };
  for (const auto& r : rows) {
    can::CanFrame f;
    f.id = r.id;
    const FrameClass c = classify(f);
    EXPECT_EQ(c.kind, r.kind) << std::hex << r.id;
    EXPECT_EQ(c.node, r.node) << std::hex << r.id;
    EXPECT_EQ(c.pdo_number, r.pdo) << std::hex << r.id;
  }
  can::CanFrame ext;
  ext.id = 0x185;
  ext.extended = true;
  EXPECT_EQ(classify(ext).kind, FrameKind::unknown);
}

TEST(NmtSlave, boots_to_preoperational_follows_commands_and_reports_resets) {
  NmtSlave s(5);
  can::CanFrame f;
  EXPECT_FALSE(s.pop_tx(f));
  s.boot(0);
  ASSERT_TRUE(s.pop_tx(f));
  EXPECT_EQ(C(f), "705#00");
  EXPECT_EQ(s.state(), NmtState::pre_operational);
  EXPECT_FALSE(s.pdo_allowed());
  EXPECT_EQ(s.on_frame(F("000#0105"), 1), NmtSlave::Action::state_changed);
  EXPECT_EQ(s.state(), NmtState::operational);
  EXPECT_TRUE(s.pdo_allowed());
  EXPECT_EQ(s.on_frame(F("000#0106"), 1), NmtSlave::Action::none);  // other node
  EXPECT_EQ(s.on_frame(F("000#0200"), 1), NmtSlave::Action::state_changed);  // broadcast stop
  EXPECT_EQ(s.state(), NmtState::stopped);
  EXPECT_FALSE(s.sdo_allowed());
  EXPECT_EQ(s.on_frame(F("000#8005"), 1), NmtSlave::Action::state_changed);
  EXPECT_EQ(s.state(), NmtState::pre_operational);
  EXPECT_EQ(s.on_frame(F("000#8205"), 1), NmtSlave::Action::reset_communication);
  EXPECT_FALSE(s.booted());
  s.boot(2);
  ASSERT_TRUE(s.pop_tx(f));
  EXPECT_EQ(C(f), "705#00");
  EXPECT_EQ(s.on_frame(F("000#8105"), 3), NmtSlave::Action::reset_node);
  EXPECT_EQ(s.on_frame(F("000#01"), 3), NmtSlave::Action::none);  // malformed ignored
}

TEST(NmtSlave, heartbeat_every_period_with_current_state_and_can_be_muted) {
  NmtSlave s(5);
  s.set_heartbeat_period_ms(100, 0);
  s.boot(0);
  can::CanFrame f;
  ASSERT_TRUE(s.pop_tx(f));  // boot-up
  s.poll(99'000'000);
  EXPECT_FALSE(s.pop_tx(f));
  s.poll(100'000'000);
  ASSERT_TRUE(s.pop_tx(f));
  EXPECT_EQ(C(f), "705#7F");
  s.on_frame(F("000#0105"), 150'000'000);
  s.poll(200'000'000);
  ASSERT_TRUE(s.pop_tx(f));
  EXPECT_EQ(C(f), "705#05");
  s.set_heartbeat_muted(true);
  s.poll(300'000'000);
  EXPECT_FALSE(s.pop_tx(f));
  // after a long stall only one heartbeat, not a burst
  s.set_heartbeat_muted(false);
  s.poll(2'000'000'000);
  s.poll(2'000'000'001);
  ASSERT_TRUE(s.pop_tx(f));
  EXPECT_FALSE(s.pop_tx(f));
}

}  // namespace hdtorque::canopen
