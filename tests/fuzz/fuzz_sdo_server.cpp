// Fuzz target sdo_server: the device-side SDO server (drivers/canopen/sdo_server.h) over an object
// dictionary with every kind of entry (numeric of each width, signed with limits, read-only,
// write-only, BOOLEAN, strings and a domain, an entry whose write hook refuses), fed arbitrary
// request sequences as a hostile or broken master would send them.
//
// Input: a sequence of operations, one byte each (low 2 bits) plus arguments:
//   0 poll after a time step (1 byte × 10 ms)   1 reset()   2 set_enabled(bit)   3 a request frame
//   (FuzzInput::frame(), ids biased to 0x605, plus 0x606 and 0x585)
// Properties besides "no crash, no UB":
//   - every answer is an 8-byte SDO response from 0x585 that decode_sdo_response() accepts;
//   - nothing is answered for frames not addressed to 0x605 or while disabled;
//   - read-only/const entries never change, limits and BOOLEAN range always hold, strings never
//     exceed kSdoMaxData bytes;
//   - an abandoned transfer is aborted by poll() after the timeout, and then the server is idle.
#include <cstddef>
#include <cstdint>
#include <string>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo.h"
#include "drivers/canopen/sdo_server.h"
#include "tests/fuzz/fuzz_input.h"

namespace co = hdtorque::canopen;
namespace can = hdtorque::can;

namespace {

void build(co::ObjectDictionary& od) {
  od.add_var(0x1000, 0, "device type", co::DataType::unsigned32, co::Access::constant, 0x00020192);
  od.add_var(0x1001, 0, "error register", co::DataType::unsigned8, co::Access::read_only, 0);
  od.add_string(0x1008, 0, "name", "fuzz device");
  od.add_string(0x100A, 0, "software version", "1.0", co::Access::read_write);
  od.add_var(0x1017, 0, "heartbeat", co::DataType::unsigned16, co::Access::read_write, 100);
  od.add_var(0x2000, 0, "flag", co::DataType::boolean, co::Access::read_write, 0);
  od.add_var(0x2001, 0, "u64", co::DataType::unsigned64, co::Access::read_write, 1);
  od.add_var(0x2002, 0, "secret", co::DataType::unsigned32, co::Access::write_only, 0);
  od.add_var(0x2003, 1, "i8", co::DataType::integer8, co::Access::read_write, 0);
  od.add_var(0x2003, 2, "i64", co::DataType::integer64, co::Access::read_write, 0);
  od.add_var(0x6071, 0, "target torque", co::DataType::integer16, co::Access::read_write_write, 0, true);
  od.set_limits_signed(0x6071, 0, -1000, 1000);
  od.add_var(0x6072, 0, "max torque", co::DataType::unsigned16, co::Access::read_write, 1000);
  od.set_limits_unsigned(0x6072, 0, 1, 3000);
  auto& refusing = od.add_var(0x6060, 0, "mode", co::DataType::integer8, co::Access::read_write, 10);
  refusing.on_write = [](const co::OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
    return raw == 10 ? co::SdoAbort::none : co::SdoAbort::value_range;
  };
  co::OdEntry dom;
  dom.index = 0x2FFF;
  dom.subindex = 0;
  dom.name = "domain";
  dom.type = co::DataType::domain;
  dom.access = co::Access::read_write;
  od.add(std::move(dom));
}

void check_od(co::ObjectDictionary& od) {
  FUZZ_CHECK(od.find(0x1000, 0)->raw == 0x00020192);
  FUZZ_CHECK(od.find(0x1001, 0)->raw == 0);
  const auto& name = od.find(0x1008, 0)->bytes;
  FUZZ_CHECK(std::string(name.begin(), name.end()) == "fuzz device");
  FUZZ_CHECK(od.find(0x2000, 0)->raw <= 1);
  const std::int64_t torque = od.find(0x6071, 0)->get_signed();
  FUZZ_CHECK(torque >= -1000 && torque <= 1000);
  const std::uint64_t max_torque = od.find(0x6072, 0)->raw;
  FUZZ_CHECK(max_torque >= 1 && max_torque <= 3000);
  FUZZ_CHECK(od.find(0x6060, 0)->raw == 10);
  FUZZ_CHECK(od.find(0x2003, 1)->raw <= 0xFF);
  FUZZ_CHECK(od.find(0x1017, 0)->raw <= 0xFFFF);
  FUZZ_CHECK(od.find(0x100A, 0)->bytes.size() <= co::kSdoMaxData);
  FUZZ_CHECK(od.find(0x2FFF, 0)->bytes.size() <= co::kSdoMaxData);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  constexpr std::uint8_t kNode = 5;
  constexpr std::int64_t kTimeout = 1'000'000'000;
  co::ObjectDictionary od;
  build(od);
  co::SdoServer server(od, kNode, kTimeout);
  std::int64_t now = 1'000'000'000;
  bool enabled = true;

  auto check_answer = [&](const can::CanFrame& r) {
    FUZZ_CHECK(r.id == co::sdo_tx_cob_id(kNode) && r.len == 8 && !r.rtr && !r.extended && !r.error);
    FUZZ_CHECK(co::decode_sdo_response(r).has_value());
  };

  for (int step = 0; step < 512 && !in.empty(); ++step) {
    switch (in.u8() & 0x03u) {
      case 0: {
        now += static_cast<std::int64_t>(in.u8()) * 10'000'000;
        if (auto r = server.poll(now)) check_answer(*r);
        break;
      }
      case 1:
        server.reset();
        FUZZ_CHECK(!server.in_transfer());
        break;
      case 2:
        enabled = in.flag();
        server.set_enabled(enabled);
        break;
      default: {
        const can::CanFrame f = in.frame({0x605, 0x605, 0x605, 0x605, 0x606, 0x585});
        const auto r = server.on_frame(f, now);
        if (r) {
          FUZZ_CHECK(enabled && f.id == co::sdo_rx_cob_id(kNode) && !f.extended && !f.error);
          check_answer(*r);
        }
        break;
      }
    }
    check_od(od);
  }
  if (server.in_transfer()) {
    const auto r = server.poll(now + kTimeout);
    FUZZ_CHECK(r.has_value());
    check_answer(*r);
    const auto s = co::decode_sdo_response(*r);
    FUZZ_CHECK(s->type == co::SdoFrameType::abort &&
               s->abort_code == static_cast<std::uint32_t>(co::SdoAbort::timeout));
  }
  FUZZ_CHECK(!server.in_transfer());
  return 0;
}
