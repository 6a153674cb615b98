// Fuzz target error_control: the master's heartbeat and EMCY consumers and the device's NMT slave
// with heartbeat producer (drivers/canopen/error_control.h, nmt.h), fed arbitrary frame sequences
// and time steps; the slave's own heartbeats are looped back into the consumer.
//
// Input: a sequence of operations, one byte each (low 3 bits) plus arguments:
//   0..2 a frame (FuzzInput::frame(), ids biased to 0x000, 0x085, 0x705) to all three
//   3 time step (2 bytes × 0.1 ms) then poll()   4 arm()   5 expect_bootup()
//   6 slave boot()   7 set_heartbeat_period_ms(2 bytes % 1000) / mute toggle
// Properties besides "no crash, no UB":
//   - heartbeat consumer: alive() implies not timed out; TimedOut is reported once per loss and only
//     when no heartbeat came for longer than the timeout; the slave's own heartbeats are never
//     Malformed and never time the consumer out while they flow;
//   - EMCY consumer: history holds at most 8, history(0) is last(), no storm before storm_max messages,
//     error_active() follows the last code;
//   - NMT slave: PDOs only in Operational; everything it sends decodes as boot-up/heartbeat of node 5.
#include <cstddef>
#include <cstdint>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/nmt.h"
#include "tests/fuzz/fuzz_input.h"

namespace co = hdtorque::canopen;
namespace can = hdtorque::can;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  constexpr std::uint8_t kNode = 5;
  constexpr std::int64_t kHbTimeout = 350'000'000;
  co::HeartbeatConsumer hb(kNode, kHbTimeout);
  co::EmcyConsumer emcy(kNode, 10, 1'000'000'000);
  co::NmtSlave slave(kNode);
  std::int64_t now = 1'000'000'000;
  std::int64_t last_hb_frame = -1;
  bool muted = false;

  auto feed_hb = [&](const can::CanFrame& f) {
    const auto ev = hb.on_frame(f, now);
    if (f.id == co::heartbeat_cob_id(kNode) && !f.extended && !f.error) {
      if (co::decode_heartbeat(f)) {
        last_hb_frame = now;
        FUZZ_CHECK(ev != co::HeartbeatConsumer::Event::malformed && ev != co::HeartbeatConsumer::Event::timed_out);
        FUZZ_CHECK(hb.alive());
      } else {
        FUZZ_CHECK(ev == co::HeartbeatConsumer::Event::malformed);
      }
    } else {
      FUZZ_CHECK(ev == co::HeartbeatConsumer::Event::none);
    }
  };
  auto drain_slave = [&] {
    can::CanFrame f;
    while (slave.pop_tx(f)) {
      const auto m = co::decode_heartbeat(f);
      FUZZ_CHECK(m.has_value() && m->node == kNode);
      feed_hb(f);  // loop back
    }
  };

  for (int step = 0; step < 512 && !in.empty(); ++step) {
    switch (in.u8() & 0x07u) {
      case 3: {
        now += static_cast<std::int64_t>(in.u16()) * 100'000;
        const bool was_timed_out = hb.timed_out();
        const auto ev = hb.poll(now);
        if (ev == co::HeartbeatConsumer::Event::timed_out) {
          FUZZ_CHECK(!was_timed_out);
          FUZZ_CHECK(now - hb.last_seen_ns() > kHbTimeout);
        }
        slave.poll(now);
        break;
      }
      case 4: hb.arm(now); break;
      case 5: hb.expect_bootup(); break;
      case 6: slave.boot(now); break;
      case 7: {
        const std::uint16_t v = in.u16();
        if (v & 0x8000u) {
          muted = !muted;
          slave.set_heartbeat_muted(muted);
        } else {
          slave.set_heartbeat_period_ms(static_cast<std::uint16_t>(v % 1000u), now);
        }
        break;
      }
      default: {
        const can::CanFrame f = in.frame({0x000, 0x085, 0x085, 0x705, 0x705, 0x706});
        feed_hb(f);
        const std::uint32_t before = emcy.received();
        const auto ev = emcy.on_frame(f, now);
        if (ev == co::EmcyConsumer::Event::storm || ev == co::EmcyConsumer::Event::suppressed) {
          FUZZ_CHECK(emcy.received() > 10);  // a storm needs more than storm_max messages
        }
        if (emcy.received() != before) {
          FUZZ_CHECK(emcy.received() == before + 1);
          FUZZ_CHECK(emcy.history(0).code == emcy.last().code && emcy.history(0).node == kNode);
          FUZZ_CHECK(emcy.error_active() == (emcy.last().code != co::kEmcyNoError));
        }
        (void)slave.on_frame(f, now);
        break;
      }
    }
    drain_slave();
    FUZZ_CHECK(emcy.history_size() <= 8);
    if (hb.alive()) FUZZ_CHECK(!hb.timed_out());
    if (slave.pdo_allowed()) FUZZ_CHECK(slave.state() == co::NmtState::operational);
    if (!slave.booted()) FUZZ_CHECK(!slave.pdo_allowed() && !slave.sdo_allowed());
  }
  return 0;
}
