// Fuzz target cia402: the CiA 402 state machines (drivers/cia402) — the master side against arbitrary
// statuswords (a confused or hostile drive), the device side against arbitrary controlwords and
// events, and both closed in a loop.
//
// Input: byte 0 selects the mode (low 2 bits), then 2-byte words / 1-byte events until the end:
//   mode 0 master: per step 1 byte (bits 0..2 target, bit 3 request fault reset) + 2-byte statusword
//   mode 1 device: per step 1 byte event (0 controlword + 2 bytes, 1 raise_fault + 2 bytes,
//          2 fault_reaction_done, 3 quick_stop_done, 4 reset, 5 init_done, 6 option code + 1 byte)
//   mode 2/3 loop: per step 1 byte (bits 0..2 target, bit 3 fault reset, bit 4 raise a fault in the
//          device, bit 5 a corrupted statusword this cycle + 2 bytes)
// Properties besides "no crash, no UB":
//   master: the controlword is always one of the CiA 402 commands (0x00, 0x02, 0x06, 0x07, 0x0F,
//     0x80); enable operation (0x0F) only from Switched on / Operation enabled; torque only when the
//     statusword says Operation enabled and the target is Operation enabled; an undecodable or fault
//     statusword never gets anything but 0x00 / 0x80.
//   device: its statusword decodes to its own state; every state change is an edge of the CiA 402
//     diagram; torque only in Operation enabled.
//   loop: after the last disturbance, the pair reaches the requested target within 32 cycles
//     (with at most two fault reset requests).
#include <cstddef>
#include <cstdint>

#include "drivers/cia402/cia402.h"
#include "drivers/cia402/device.h"
#include "drivers/cia402/master.h"
#include "tests/fuzz/fuzz_input.h"

namespace c4 = hdtorque::cia402;
using c4::State;

namespace {

c4::Target target_of(std::uint8_t b) { return static_cast<c4::Target>((b & 0x07u) % 5u); }

bool is_command(std::uint16_t cw) {
  return cw == 0x00 || cw == 0x02 || cw == 0x06 || cw == 0x07 || cw == 0x0F || cw == 0x80;
}

void check_master_step(const c4::MasterStateMachine& m, std::uint16_t sw, std::uint16_t cw) {
  FUZZ_CHECK(is_command(cw));
  FUZZ_CHECK(m.last_controlword() == cw);
  const State s = c4::decode_statusword(sw);
  FUZZ_CHECK(m.state() == s);
  if (cw == c4::kCmdEnableOperation) FUZZ_CHECK(s == State::switched_on || s == State::operation_enabled);
  if (m.torque_allowed()) FUZZ_CHECK(s == State::operation_enabled && m.target() == c4::Target::operation_enabled);
  if (s == State::unknown || s == State::not_ready_to_switch_on || s == State::fault_reaction_active)
    FUZZ_CHECK(cw == 0x00);
  if (s == State::fault) FUZZ_CHECK(cw == 0x00 || cw == c4::kCmdFaultReset);
  FUZZ_CHECK(c4::state_name(s) != nullptr && c4::target_name(m.target()) != nullptr);
}

// Edges of the CiA 402 state diagram the device may take on a controlword.
bool legal_edge(State from, State to) {
  if (from == to) return true;
  switch (from) {
    case State::switch_on_disabled: return to == State::ready_to_switch_on;
    case State::ready_to_switch_on:
      return to == State::switched_on || to == State::operation_enabled || to == State::switch_on_disabled;
    case State::switched_on:
      return to == State::operation_enabled || to == State::ready_to_switch_on || to == State::switch_on_disabled;
    case State::operation_enabled:
      return to == State::switched_on || to == State::ready_to_switch_on || to == State::switch_on_disabled ||
             to == State::quick_stop_active;
    case State::quick_stop_active: return to == State::switch_on_disabled || to == State::operation_enabled;
    case State::fault: return to == State::switch_on_disabled;
    default: return false;
  }
}

void check_device(const c4::DeviceStateMachine& d) {
  FUZZ_CHECK(c4::decode_statusword(d.statusword()) == d.state());
  FUZZ_CHECK(d.torque_allowed() == (d.state() == State::operation_enabled));
  FUZZ_CHECK(d.fault() == (d.state() == State::fault || d.state() == State::fault_reaction_active));
}

void run_master(hdtorque::fuzz::FuzzInput& in) {
  c4::MasterStateMachine m;
  while (!in.empty()) {
    const std::uint8_t b = in.u8();
    m.set_target(target_of(b));
    if (b & 0x08u) m.request_fault_reset();
    const std::uint16_t sw = in.u16();
    const std::uint16_t cw = m.step_from_rt(sw);
    check_master_step(m, sw, cw);
  }
}

void run_device(hdtorque::fuzz::FuzzInput& in) {
  c4::DeviceStateMachine d;
  d.init_done();
  while (!in.empty()) {
    const State before = d.state();
    switch (in.u8() % 7u) {
      case 0: {
        const std::uint16_t cw = in.u16();
        const bool changed = d.on_controlword_from_rt(cw);
        FUZZ_CHECK(changed == (d.state() != before));
        FUZZ_CHECK(legal_edge(before, d.state()));
        FUZZ_CHECK(d.last_controlword() == cw);
        // Decoded command and state change agree for the plain commands.
        if (before == State::switch_on_disabled && d.state() == State::ready_to_switch_on) {
          FUZZ_CHECK(c4::decode_controlword(static_cast<std::uint16_t>(cw & ~c4::kCwFaultReset)) ==
                     c4::Command::shutdown);
        }
        break;
      }
      case 1: {
        const std::uint16_t code = in.u16();
        d.raise_fault(code);
        FUZZ_CHECK(d.fault() && d.error_code() == code);
        break;
      }
      case 2: d.fault_reaction_done(); break;
      case 3: d.quick_stop_done(); break;
      case 4: d.reset(); FUZZ_CHECK(d.state() == State::not_ready_to_switch_on); break;
      case 5: d.init_done(); break;
      default: d.set_quick_stop_option_code(static_cast<std::int16_t>(static_cast<std::int8_t>(in.u8()))); break;
    }
    check_device(d);
    d.set_warning((in.remaining() & 1u) != 0);
  }
}

void run_loop(hdtorque::fuzz::FuzzInput& in) {
  c4::MasterStateMachine m;
  c4::DeviceStateMachine d;
  d.init_done();
  c4::Target target = c4::Target::switch_on_disabled;
  int steps = 0;
  auto cycle = [&](bool corrupt, std::uint16_t bad_sw) {
    const std::uint16_t sw = corrupt ? bad_sw : d.statusword();
    const std::uint16_t cw = m.step_from_rt(sw);
    check_master_step(m, sw, cw);
    const State before = d.state();
    d.on_controlword_from_rt(cw);
    FUZZ_CHECK(legal_edge(before, d.state()));
    if (d.state() == State::fault_reaction_active) d.fault_reaction_done();
    if (d.quick_stop_active()) d.quick_stop_done();
    check_device(d);
  };
  while (!in.empty() && steps++ < 2000) {
    const std::uint8_t b = in.u8();
    target = target_of(b);
    m.set_target(target);
    if (b & 0x08u) m.request_fault_reset();
    if (b & 0x10u) d.raise_fault(0x2310);
    const bool corrupt = (b & 0x20u) != 0;
    cycle(corrupt, corrupt ? in.u16() : 0);
  }
  // Undisturbed from here on: the target must be reached (a fault needs the reset requested).
  // A request made while an earlier attempt is still running can be used up by that attempt giving
  // up (docs/reliability.md, F3); the daemon's fault policy requests again, so do we, once.
  // The master's last statusword may have been a corrupted one: judge only after honest cycles.
  for (int i = 0; i < 32 && (i < 2 || !m.at_target()); ++i) {
    if (d.fault() && (i == 0 || i == 16)) m.request_fault_reset();
    cycle(false, 0);
  }
  FUZZ_CHECK(m.at_target());
  if (target == c4::Target::operation_enabled) FUZZ_CHECK(m.torque_allowed() && d.torque_allowed());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  switch (in.u8() & 0x03u) {
    case 0: run_master(in); break;
    case 1: run_device(in); break;
    default: run_loop(in); break;
  }
  return 0;
}
