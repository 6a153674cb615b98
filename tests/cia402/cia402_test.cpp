// CiA 402 state machine tables: statusword decoding (all 2^16 words), controlword commands (all
// low bytes), device transitions for every state x command, master controlword for every
// state x target, and master and device closed loop.
#include <gtest/gtest.h>

#include <map>
#include <string>

#include "drivers/cia402/cia402.h"
#include "drivers/cia402/device.h"
#include "drivers/cia402/master.h"

namespace hdtorque::cia402 {

namespace {
// CiA 402 Table "state coding" written as bit patterns of bits 6..0 (x = don't care), MSB first.
struct Pattern {
  const char* bits;  // 7 chars for bits 6,5,4,3,2,1,0
  State state;
};
constexpr Pattern kStatusTable[] = {
    {"0xx0000", State::not_ready_to_switch_on}, {"1xx0000", State::switch_on_disabled},
    {"01x0001", State::ready_to_switch_on},    {"01x0011", State::switched_on},
    {"01x0111", State::operation_enabled},   {"00x0111", State::quick_stop_active},
    {"0xx1111", State::fault_reaction_active}, {"0xx1000", State::fault},
};
bool matches(const char* bits, std::uint16_t sw) {
  for (int i = 0; i < 7; ++i) {
    const int bit = 6 - i;
    const bool v = ((static_cast<unsigned>(sw) >> bit) & 1u) != 0;
    if (bits[i] == '1' && !v) return false;
    if (bits[i] == '0' && v) return false;
  }
  return true;
}
}  // namespace

TEST(Cia402Statusword, every_16_bit_word_decodes_as_the_cia_table_says) {
  std::map<State, int> counts;
  for (std::uint32_t w = 0; w <= 0xFFFF; ++w) {
    const auto sw = static_cast<std::uint16_t>(w);
    State want = State::unknown;
    int hits = 0;
    for (const auto& p : kStatusTable) {
      if (matches(p.bits, sw)) {
        want = p.state;
        ++hits;
      }
    }
    ASSERT_LE(hits, 1) << std::hex << w;  // the table is unambiguous
    ASSERT_EQ(decode_statusword(sw), want) << std::hex << w;
    ++counts[want];
  }
  EXPECT_GT(counts[State::unknown], 0);  // e.g. 0x0001: no state
  EXPECT_EQ(decode_statusword(0x0001), State::unknown);
  EXPECT_EQ(decode_statusword(0x0250), State::switch_on_disabled);
  EXPECT_EQ(decode_statusword(0x0637), State::operation_enabled);
  EXPECT_EQ(decode_statusword(0x0218), State::fault);
}

TEST(Cia402Statusword, state_bits_decode_back_to_their_state) {
  for (State s :
       {State::not_ready_to_switch_on, State::switch_on_disabled, State::ready_to_switch_on, State::switched_on,
        State::operation_enabled, State::quick_stop_active, State::fault_reaction_active, State::fault}) {
    EXPECT_EQ(decode_statusword(state_bits(s)), s) << state_name(s);
    EXPECT_EQ(decode_statusword(static_cast<std::uint16_t>(state_bits(s) | 0xFF80u)), s) << state_name(s);
  }
}

TEST(Cia402Controlword, every_low_byte_maps_to_the_cia_command) {
  for (std::uint32_t w = 0; w <= 0xFF; ++w) {
    const auto cw = static_cast<std::uint16_t>(w);
    Command want;
    if (cw & 0x80) want = Command::fault_reset;
    else if ((cw & 0x02) == 0) want = Command::disable_voltage;       // 0xx0x
    else if ((cw & 0x04) == 0) want = Command::quick_stop;            // 0x01x
    else if ((cw & 0x01) == 0) want = Command::shutdown;             // 0x110
    else if ((cw & 0x08) == 0) want = Command::switch_on;             // 00111
    else want = Command::enable_operation;                            // 01111
    EXPECT_EQ(decode_controlword(cw), want) << std::hex << w;
  }
  for (Command c : {Command::shutdown, Command::switch_on, Command::enable_operation, Command::disable_voltage,
                    Command::quick_stop, Command::fault_reset}) {
    EXPECT_EQ(decode_controlword(encode_command(c)), c) << command_name(c);
  }
}

namespace {
// Brings a device into `s` by its own transitions.
DeviceStateMachine device_in(State s, std::int16_t qs_option = 2) {
  DeviceStateMachine::Config cfg;
  cfg.quick_stop_option_code = qs_option;
  DeviceStateMachine d(cfg);
  if (s == State::not_ready_to_switch_on) return d;
  d.init_done();
  auto cw = [&](std::uint16_t c) { d.on_controlword_from_rt(c); };
  switch (s) {
    case State::switch_on_disabled: break;
    case State::ready_to_switch_on: cw(0x06); break;
    case State::switched_on: cw(0x06); cw(0x07); break;
    case State::operation_enabled: cw(0x06); cw(0x07); cw(0x0F); break;
    case State::quick_stop_active: cw(0x06); cw(0x07); cw(0x0F); cw(0x02); break;
    case State::fault_reaction_active: d.raise_fault(0x2310); break;
    case State::fault: d.raise_fault(0x2310); d.fault_reaction_done(); break;
    default: break;
  }
  EXPECT_EQ(d.state(), s);
  return d;
}
}  // namespace

TEST(Cia402Device, transition_table_for_every_state_and_command) {
  using S = State;
  const S states[] = {S::not_ready_to_switch_on, S::switch_on_disabled, S::ready_to_switch_on, S::switched_on,
                      S::operation_enabled, S::quick_stop_active, S::fault_reaction_active, S::fault};
  const std::uint16_t cmds[] = {0x06, 0x07, 0x0F, 0x00, 0x02, 0x80};
  // expected[state][command], commands in the order above (fault reset sent after a 0 word).
  const S expected[8][6] = {
      /* NRTSO */ {S::not_ready_to_switch_on, S::not_ready_to_switch_on, S::not_ready_to_switch_on,
                   S::not_ready_to_switch_on, S::not_ready_to_switch_on, S::not_ready_to_switch_on},
      /* SOD   */ {S::ready_to_switch_on, S::switch_on_disabled, S::switch_on_disabled, S::switch_on_disabled,
                   S::switch_on_disabled, S::switch_on_disabled},
      /* RTSO  */ {S::ready_to_switch_on, S::switched_on, S::operation_enabled, S::switch_on_disabled,
                   S::switch_on_disabled, S::ready_to_switch_on},
      /* SO    */ {S::ready_to_switch_on, S::switched_on, S::operation_enabled, S::switch_on_disabled,
                   S::switch_on_disabled, S::switched_on},
      /* OE    */ {S::ready_to_switch_on, S::switched_on, S::operation_enabled, S::switch_on_disabled,
                   S::quick_stop_active, S::operation_enabled},
      /* QSA   */ {S::quick_stop_active, S::quick_stop_active, S::quick_stop_active, S::switch_on_disabled,
                   S::quick_stop_active, S::quick_stop_active},
      /* FRA   */ {S::fault_reaction_active, S::fault_reaction_active, S::fault_reaction_active,
                   S::fault_reaction_active, S::fault_reaction_active, S::fault_reaction_active},
      /* Fault */ {S::fault, S::fault, S::fault, S::fault, S::fault, S::switch_on_disabled},
  };
  // The fault-reset column sends bit 7 together with the word that holds each state (outside Fault
  // bit 7 is ignored and the rest of the word is obeyed).
  const std::uint16_t hold[8] = {0x00, 0x00, 0x06, 0x07, 0x0F, 0x02, 0x00, 0x00};
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 6; ++j) {
      DeviceStateMachine d = device_in(states[i]);
      const auto cw = static_cast<std::uint16_t>(cmds[j] == 0x80 ? (0x80u | hold[i]) : cmds[j]);
      d.on_controlword_from_rt(cw);
      EXPECT_EQ(d.state(), expected[i][j]) << state_name(states[i]) << " + 0x" << std::hex << cw;
    }
  }
}

TEST(Cia402Device, quick_stop_option_codes_decide_between_staying_and_disabling) {
  DeviceStateMachine d = device_in(State::quick_stop_active, 2);
  EXPECT_FALSE(d.torque_allowed());
  EXPECT_TRUE(d.quick_stop_active());
  d.on_controlword_from_rt(0x0F);
  EXPECT_EQ(d.state(), State::quick_stop_active);  // 16 not allowed with option 2
  d.quick_stop_done();
  EXPECT_EQ(d.state(), State::switch_on_disabled);
  DeviceStateMachine s = device_in(State::quick_stop_active, 6);
  s.quick_stop_done();
  EXPECT_EQ(s.state(), State::quick_stop_active);
  s.on_controlword_from_rt(0x0F);
  EXPECT_EQ(s.state(), State::operation_enabled);  // 16
}

TEST(Cia402Device, fault_needs_a_rising_edge_of_bit_7_and_clears_the_error_code) {
  DeviceStateMachine d = device_in(State::operation_enabled);
  EXPECT_TRUE(d.torque_allowed());
  d.raise_fault(0x8130);
  EXPECT_FALSE(d.torque_allowed());
  EXPECT_EQ(d.state(), State::fault_reaction_active);
  d.on_controlword_from_rt(0x80);  // ignored during the reaction
  d.fault_reaction_done();
  EXPECT_EQ(d.state(), State::fault);
  EXPECT_EQ(d.error_code(), 0x8130);
  d.on_controlword_from_rt(0x80);  // bit 7 was already high: no edge
  EXPECT_EQ(d.state(), State::fault);
  d.on_controlword_from_rt(0x00);
  d.on_controlword_from_rt(0x80);
  EXPECT_EQ(d.state(), State::switch_on_disabled);
  EXPECT_EQ(d.error_code(), 0);
}

TEST(Cia402Device, statusword_carries_state_voltage_remote_and_flags) {
  DeviceStateMachine d = device_in(State::operation_enabled);
  EXPECT_EQ(d.statusword(), 0x0237);
  d.set_target_reached(true);
  d.set_warning(true);
  d.set_internal_limit(true);
  EXPECT_EQ(d.statusword(), 0x0237 | 0x0400 | 0x0080 | 0x0800);
  EXPECT_EQ(device_in(State::switch_on_disabled).statusword(), 0x0240);
  EXPECT_EQ(device_in(State::fault).statusword(), 0x0208);
}

TEST(Cia402Master, next_controlword_for_every_state_and_target) {
  using S = State;
  using T = Target;
  const S states[] = {S::not_ready_to_switch_on, S::switch_on_disabled, S::ready_to_switch_on, S::switched_on,
                      S::operation_enabled, S::quick_stop_active, S::fault_reaction_active, S::fault, S::unknown};
  const T targets[] = {T::switch_on_disabled, T::ready_to_switch_on, T::switched_on, T::operation_enabled,
                       T::quick_stop};
  const std::uint16_t expected[9][5] = {
      /* NRTSO */ {0x00, 0x00, 0x00, 0x00, 0x00},
      /* SOD   */ {0x00, 0x06, 0x06, 0x06, 0x00},
      /* RTSO  */ {0x00, 0x06, 0x07, 0x07, 0x02},
      /* SO    */ {0x06, 0x06, 0x07, 0x0F, 0x02},
      /* OE    */ {0x07, 0x07, 0x07, 0x0F, 0x02},
      /* QSA   */ {0x00, 0x00, 0x00, 0x00, 0x02},
      /* FRA   */ {0x00, 0x00, 0x00, 0x00, 0x00},
      /* Fault */ {0x00, 0x00, 0x00, 0x00, 0x00},
      /* ?     */ {0x00, 0x00, 0x00, 0x00, 0x00},
  };
  for (int i = 0; i < 9; ++i) {
    for (int j = 0; j < 5; ++j) {
      EXPECT_EQ(next_controlword(states[i], targets[j]), expected[i][j])
          << state_name(states[i]) << " -> " << target_name(targets[j]);
    }
  }
}

namespace {
// One bus cycle: the master reads the statusword, the device latches the controlword.
std::uint16_t cycle(MasterStateMachine& m, DeviceStateMachine& d) {
  const std::uint16_t cw = m.step_from_rt(d.statusword());
  d.on_controlword_from_rt(cw);
  return cw;
}
}  // namespace

TEST(Cia402MasterDevice, reaches_operation_enabled_in_three_cycles_and_back_in_three) {
  DeviceStateMachine d;
  d.init_done();
  MasterStateMachine m;
  m.set_target(Target::operation_enabled);
  EXPECT_EQ(cycle(m, d), 0x06);
  EXPECT_EQ(cycle(m, d), 0x07);
  EXPECT_FALSE(m.torque_allowed());
  EXPECT_EQ(cycle(m, d), 0x0F);
  EXPECT_EQ(d.state(), State::operation_enabled);
  EXPECT_EQ(cycle(m, d), 0x0F);
  EXPECT_TRUE(m.torque_allowed());
  EXPECT_TRUE(m.at_target());
  m.set_target(Target::switch_on_disabled);
  EXPECT_FALSE(m.torque_allowed());  // torque off at once, before the drive even answers
  EXPECT_EQ(cycle(m, d), 0x07);
  EXPECT_EQ(cycle(m, d), 0x06);
  EXPECT_EQ(cycle(m, d), 0x00);
  EXPECT_EQ(d.state(), State::switch_on_disabled);
  cycle(m, d);
  EXPECT_TRUE(m.at_target());
}

TEST(Cia402MasterDevice, quick_stop_then_back_to_operation) {
  DeviceStateMachine d;
  d.init_done();
  MasterStateMachine m;
  m.set_target(Target::operation_enabled);
  for (int i = 0; i < 4; ++i) cycle(m, d);
  m.set_target(Target::quick_stop);
  EXPECT_EQ(cycle(m, d), 0x02);
  EXPECT_EQ(d.state(), State::quick_stop_active);
  EXPECT_EQ(cycle(m, d), 0x02);
  d.quick_stop_done();
  cycle(m, d);
  EXPECT_TRUE(m.at_target());
  m.set_target(Target::operation_enabled);
  for (int i = 0; i < 4; ++i) cycle(m, d);
  EXPECT_TRUE(m.torque_allowed());
}

TEST(Cia402MasterDevice, fault_reset_only_on_request_with_one_rising_edge) {
  DeviceStateMachine d;
  d.init_done();
  MasterStateMachine m;
  m.set_target(Target::operation_enabled);
  for (int i = 0; i < 4; ++i) cycle(m, d);
  d.raise_fault(0x2310);
  EXPECT_EQ(cycle(m, d), 0x00);
  EXPECT_TRUE(m.fault());
  EXPECT_FALSE(m.torque_allowed());
  d.fault_reaction_done();
  for (int i = 0; i < 5; ++i) EXPECT_EQ(cycle(m, d), 0x00);  // no reset without a request
  EXPECT_EQ(m.faults_seen(), 1u);
  m.request_fault_reset();
  EXPECT_EQ(cycle(m, d), 0x00);  // low first
  EXPECT_EQ(cycle(m, d), 0x80);  // rising edge
  EXPECT_EQ(d.state(), State::switch_on_disabled);
  EXPECT_EQ(cycle(m, d), 0x06);
  EXPECT_EQ(cycle(m, d), 0x07);
  EXPECT_EQ(cycle(m, d), 0x0F);
  EXPECT_EQ(cycle(m, d), 0x0F);
  EXPECT_TRUE(m.torque_allowed());
}

TEST(Cia402MasterDevice, a_fault_that_does_not_clear_stops_the_reset_after_the_configured_cycles) {
  MasterStateMachine::Config cfg;
  cfg.fault_reset_cycles = 3;
  MasterStateMachine m(cfg);
  m.set_target(Target::operation_enabled);
  m.request_fault_reset();
  const std::uint16_t fault_sw = 0x0208;
  EXPECT_EQ(m.step_from_rt(fault_sw), 0x00);
  EXPECT_EQ(m.step_from_rt(fault_sw), 0x80);
  EXPECT_EQ(m.step_from_rt(fault_sw), 0x80);
  EXPECT_EQ(m.step_from_rt(fault_sw), 0x80);
  EXPECT_EQ(m.step_from_rt(fault_sw), 0x00);  // gave up
  EXPECT_EQ(m.step_from_rt(fault_sw), 0x00);
}

TEST(Cia402MasterDevice, a_reset_requested_while_not_in_fault_never_resets_a_later_fault) {
  DeviceStateMachine d;
  d.init_done();
  MasterStateMachine m;
  m.set_target(Target::operation_enabled);
  for (int i = 0; i < 4; ++i) cycle(m, d);
  ASSERT_TRUE(m.torque_allowed());
  m.request_fault_reset();  // the drive is operation enabled: nothing to reset
  for (int i = 0; i < 20; ++i) EXPECT_EQ(cycle(m, d), 0x0F);
  EXPECT_FALSE(m.fault_reset_pending());
  EXPECT_EQ(m.dropped_fault_resets(), 1u);
  // A fault much later: held (bit 7 low), whatever the old request was.
  d.raise_fault(0x7305);
  cycle(m, d);
  d.fault_reaction_done();
  for (int i = 0; i < 30; ++i) EXPECT_EQ(cycle(m, d), 0x00) << "cycle " << i;
  EXPECT_EQ(d.state(), State::fault);
  // A request made while it is in Fault resets it.
  m.request_fault_reset();
  EXPECT_EQ(cycle(m, d), 0x00);
  EXPECT_EQ(cycle(m, d), 0x80);
  EXPECT_EQ(d.state(), State::switch_on_disabled);
}

TEST(Cia402Master, a_reset_requested_in_fault_reaction_active_expires_when_fault_never_comes) {
  MasterStateMachine::Config cfg;
  cfg.fault_reset_cycles = 3;
  MasterStateMachine m(cfg);
  m.set_target(Target::operation_enabled);
  const std::uint16_t fra_sw = 0x021F, fault_sw = 0x0208;
  m.request_fault_reset();
  for (int i = 0; i < 3; ++i) EXPECT_EQ(m.step_from_rt(fra_sw), 0x00);
  EXPECT_TRUE(m.fault_reset_pending());
  EXPECT_EQ(m.step_from_rt(fra_sw), 0x00);  // the 4th: expired
  EXPECT_FALSE(m.fault_reset_pending());
  for (int i = 0; i < 5; ++i) EXPECT_EQ(m.step_from_rt(fault_sw), 0x00);
}

TEST(Cia402Master, garbage_statuswords_give_disable_voltage_and_are_counted) {
  MasterStateMachine m;
  m.set_target(Target::operation_enabled);
  EXPECT_EQ(m.step_from_rt(0x0001), 0x00);
  EXPECT_EQ(m.step_from_rt(0x0025), 0x00);  // 0x25: ready + op enabled without switched on
  EXPECT_EQ(m.unknown_statuswords(), 2u);
  EXPECT_FALSE(m.torque_allowed());
}

}  // namespace hdtorque::cia402
