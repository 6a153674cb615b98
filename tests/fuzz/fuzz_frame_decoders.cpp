// Fuzz target frame_decoders: one arbitrary CAN frame through every frame decoder of the bus side
// (drivers/can error frames; drivers/canopen classify, NMT, heartbeat, SYNC, EMCY, SDO request and
// response) and the text functions the daemon logs them with.
//
// Input: a sequence of frames in FuzzInput::frame() format (identifiers biased towards 0x000, 0x080,
// EMCY, heartbeat and SDO COB-IDs of node 5). Properties checked besides "no crash, no UB":
//   - a decoder accepts only what classify() puts in its class (the daemon dispatches on classify);
//   - decoded values are within their documented ranges (node 1..127, SDO payload <= 7 bytes,
//     expedited payload 1..4 bytes);
//   - EMCY and heartbeat re-encode to the same bytes (the codecs are byte-exact);
//   - decode_error_frame accepts exactly the frames with the error flag, and its text is not empty.
#include <cstddef>
#include <cstdint>
#include <string>

#include "drivers/can/can_error_frame.h"
#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/sdo.h"
#include "drivers/canopen/sdo_abort.h"
#include "drivers/canopen/sync.h"
#include "tests/fuzz/fuzz_input.h"

namespace co = hdtorque::canopen;
namespace can = hdtorque::can;

namespace {

void check_one(const can::CanFrame& f) {
  const co::FrameClass cls = co::classify(f);
  FUZZ_CHECK(co::frame_kind_name(cls.kind) != nullptr);
  switch (cls.kind) {
    case co::FrameKind::emcy:
    case co::FrameKind::sdo_tx:
    case co::FrameKind::sdo_rx:
    case co::FrameKind::nmt_error_control:
    case co::FrameKind::tpdo:
    case co::FrameKind::rpdo:
      FUZZ_CHECK(co::valid_node_id(cls.node));
      FUZZ_CHECK(cls.node == (f.id & 0x7Fu));
      break;
    default:
      break;
  }
  if (cls.kind == co::FrameKind::tpdo || cls.kind == co::FrameKind::rpdo) {
    FUZZ_CHECK(cls.pdo_number >= 1 && cls.pdo_number <= 4);
  }

  if (auto m = co::decode_nmt(f)) {
    FUZZ_CHECK(cls.kind == co::FrameKind::nmt);
    const can::CanFrame again = co::encode_nmt(m->command, m->node);
    FUZZ_CHECK(again == f);
    FUZZ_CHECK(co::nmt_command_name(m->command) != nullptr);
  }
  if (auto h = co::decode_heartbeat(f)) {
    FUZZ_CHECK(cls.kind == co::FrameKind::nmt_error_control);
    FUZZ_CHECK(co::valid_node_id(h->node));
    const can::CanFrame again = co::encode_heartbeat(h->node, h->state);
    FUZZ_CHECK(again.id == f.id && again.len == 1 && again.data[0] == (f.data[0] & 0x7Fu));
    FUZZ_CHECK(co::nmt_state_name(h->state) != nullptr);
  }
  if (auto s = co::decode_sync(f)) {
    FUZZ_CHECK(cls.kind == co::FrameKind::sync);
    FUZZ_CHECK(s->counter.has_value() == (f.len == 1));
    if (s->counter) FUZZ_CHECK(*s->counter == f.data[0]);
  }
  if (auto e = co::decode_emcy(f)) {
    FUZZ_CHECK(cls.kind == co::FrameKind::emcy);
    FUZZ_CHECK(co::valid_node_id(e->node));
    const can::CanFrame again = co::encode_emcy(*e);
    FUZZ_CHECK(again == f);
    FUZZ_CHECK(co::emcy_code_text(e->code) != nullptr);
  }
  for (int dir = 0; dir < 2; ++dir) {
    const auto s = dir == 0 ? co::decode_sdo_request(f) : co::decode_sdo_response(f);
    if (!s) continue;
    FUZZ_CHECK(cls.kind == (dir == 0 ? co::FrameKind::sdo_rx : co::FrameKind::sdo_tx));
    FUZZ_CHECK(co::valid_node_id(s->node));
    FUZZ_CHECK(s->data_len <= s->data.size());
    if (s->expedited) FUZZ_CHECK(s->data_len >= 1 && s->data_len <= 4);
    if (s->type == co::SdoFrameType::abort) FUZZ_CHECK(co::sdo_abort_text(s->abort_code) != nullptr);
  }

  can::CanErrorFrame ef;
  const bool decoded = can::decode_error_frame(f, ef);
  FUZZ_CHECK(decoded == f.error);
  if (decoded) {
    FUZZ_CHECK(!can::describe_error_frame(ef).empty());
    FUZZ_CHECK(!can::to_string(ef.bus_state()).empty());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  for (int i = 0; i < 64 && !in.empty(); ++i) {
    check_one(in.frame({0x000, 0x080, 0x085, 0x185, 0x205, 0x585, 0x605, 0x705}));
  }
  return 0;
}
