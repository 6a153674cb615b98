#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

FrameClass classify(const can::CanFrame& f) {
  FrameClass c;
  if (f.extended || f.error || f.id > kCobIdMask11) return c;
  const std::uint32_t fn = f.id & 0x780u;
  const auto node = static_cast<std::uint8_t>(f.id & 0x7Fu);
  if (f.id == kCobNmt) {
    c.kind = FrameKind::nmt;
    return c;
  }
  if (f.id == kCobSync) {
    c.kind = FrameKind::sync;
    return c;
  }
  if (f.id == 0x100) {
    c.kind = FrameKind::time;
    return c;
  }
  if (node == 0) return c;
  c.node = node;
  switch (fn) {
    case 0x080: c.kind = FrameKind::emcy; break;
    case 0x180: c.kind = FrameKind::tpdo; c.pdo_number = 1; break;
    case 0x280: c.kind = FrameKind::tpdo; c.pdo_number = 2; break;
    case 0x380: c.kind = FrameKind::tpdo; c.pdo_number = 3; break;
    case 0x480: c.kind = FrameKind::tpdo; c.pdo_number = 4; break;
    case 0x200: c.kind = FrameKind::rpdo; c.pdo_number = 1; break;
    case 0x300: c.kind = FrameKind::rpdo; c.pdo_number = 2; break;
    case 0x400: c.kind = FrameKind::rpdo; c.pdo_number = 3; break;
    case 0x500: c.kind = FrameKind::rpdo; c.pdo_number = 4; break;
    case 0x580: c.kind = FrameKind::sdo_tx; break;
    case 0x600: c.kind = FrameKind::sdo_rx; break;
    case 0x700: c.kind = FrameKind::nmt_error_control; break;
    default: c.node = 0; break;
  }
  return c;
}

const char* frame_kind_name(FrameKind k) {
  switch (k) {
    case FrameKind::nmt: return "NMT";
    case FrameKind::sync: return "SYNC";
    case FrameKind::emcy: return "EMCY";
    case FrameKind::time: return "TIME";
    case FrameKind::tpdo: return "TPDO";
    case FrameKind::rpdo: return "RPDO";
    case FrameKind::sdo_tx: return "SDO answer";
    case FrameKind::sdo_rx: return "SDO request";
    case FrameKind::nmt_error_control: return "heartbeat";
    case FrameKind::unknown: break;
  }
  return "unknown";
}

}  // namespace hdtorque::canopen
