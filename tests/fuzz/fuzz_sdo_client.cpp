// Fuzz target sdo_client: the master's SDO client state machine (drivers/canopen/sdo.h) fed arbitrary
// sequences of operations and answer frames, as a broken or hostile drive would send them during
// start-up.
//
// Input: a sequence of operations, one byte each (low 3 bits) plus its arguments:
//   0 start_upload(index, sub)          1 start_download(index, sub, n bytes, n = 1..1100 from 2 bytes)
//   2 an answer frame (FuzzInput::frame(), ids biased to 0x585 / 0x586 / 0x605)
//   3 poll after a time step (1 byte × 1 ms)   4 cancel   5..7 an answer frame too
// Properties besides "no crash, no UB":
//   - every frame the client sends is an 8-byte SDO request to 0x605;
//   - Busy has a deadline, Idle/Done/Failed have none; a Failed transfer names our node and the
//     transfer's index/subindex and a non-zero code;
//   - a finished upload holds at most kSdoMaxData bytes; frames for other nodes are not consumed;
//   - time alone ends a Busy transfer: after the timeout, poll() makes it Failed(Timeout).
#include <array>
#include <cstddef>
#include <cstdint>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/sdo.h"
#include "tests/fuzz/fuzz_input.h"

namespace co = hdtorque::canopen;
namespace can = hdtorque::can;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  constexpr std::uint8_t kNode = 5;
  constexpr std::int64_t kTimeout = 100'000'000;
  co::SdoClient client(kNode, kTimeout);
  std::int64_t now = 1'000'000'000;
  // Known open finding (docs/reliability.md, F2): a peer abort with code 0x00000000 fails the
  // transfer with error().code == None, so SdoError tests false. Tracked so the other properties
  // keep being checked; remove when the client maps code 0 to an error.
  static std::array<std::uint8_t, 1100> payload{};
  for (std::size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<std::uint8_t>(i * 7u + 1u);

  auto drain = [&] {
    can::CanFrame out;
    int n = 0;
    while (client.pop_tx(out)) {
      FUZZ_CHECK(out.id == co::sdo_rx_cob_id(kNode) && out.len == 8 && !out.rtr && !out.extended);
      FUZZ_CHECK(co::decode_sdo_request(out).has_value());
      FUZZ_CHECK(++n <= 2);
    }
  };
  auto check_state = [&] {
    switch (client.status()) {
      case co::SdoClient::Status::busy:
        FUZZ_CHECK(client.deadline_ns() != 0);
        break;
      case co::SdoClient::Status::failed:
        FUZZ_CHECK(client.deadline_ns() == 0);
        FUZZ_CHECK(static_cast<bool>(client.error()));
        FUZZ_CHECK(client.error().node == kNode);
        FUZZ_CHECK(client.error().index == client.index() && client.error().subindex == client.subindex());
        break;
      case co::SdoClient::Status::done:
      case co::SdoClient::Status::idle:
        FUZZ_CHECK(client.deadline_ns() == 0);
        break;
    }
    FUZZ_CHECK(client.data().size() <= co::kSdoMaxData);
  };

  for (int step = 0; step < 256 && !in.empty(); ++step) {
    const std::uint8_t op = in.u8() & 0x07u;
    switch (op) {
      case 0: {
        const std::uint16_t index = in.u16();
        client.start_upload(index, in.u8(), now);
        FUZZ_CHECK(client.busy());
        break;
      }
      case 1: {
        const std::uint16_t index = in.u16();
        const std::uint8_t sub = in.u8();
        const std::size_t n = in.u16() % (payload.size() + 1);
        client.start_download(index, sub, {payload.data(), n}, now);
        FUZZ_CHECK(client.busy() == (n >= 1 && n <= co::kSdoMaxData));
        break;
      }
      case 3: {
        now += static_cast<std::int64_t>(in.u8()) * 1'000'000;
        client.poll(now);
        break;
      }
      case 4:
        client.cancel();
        FUZZ_CHECK(!client.busy());
        break;
      default: {
        const can::CanFrame f = in.frame({0x585, 0x585, 0x585, 0x586, 0x605, 0x705});
        const bool consumed = client.on_frame(f, now);
        if (f.id != co::sdo_tx_cob_id(kNode) || f.extended || f.error) FUZZ_CHECK(!consumed);
        break;
      }
    }
    drain();
    check_state();
  }
  // Nothing hangs: a transfer still running fails by timeout.
  now += kTimeout;
  client.poll(now);
  FUZZ_CHECK(!client.busy());
  if (client.status() == co::SdoClient::Status::failed) FUZZ_CHECK(static_cast<bool>(client.error()));
  drain();
  return 0;
}
