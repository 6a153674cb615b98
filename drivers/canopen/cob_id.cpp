#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

FrameClass classify(const can::CanFrame& f) {
  FrameClass c;
  if (f.extended || f.error || f.id > kCobIdMask11) return c;
  const std::uint32_t fn = f.id & 0x780u;
  const auto node = static_cast<std::uint8_t>(f.id & 0x7Fu);
  if (f.id == kCobNmt) {
    c.kind = FrameKind::Nmt;
    return c;
  }
  if (f.id == kCobSync) {
    c.kind = FrameKind::Sync;
    return c;
  }
  if (f.id == 0x100) {
    c.kind = FrameKind::Time;
    return c;
  }
  if (node == 0) return c;
  c.node = node;
  switch (fn) {
    case 0x080: c.kind = FrameKind::Emcy; break;
    case 0x180: c.kind = FrameKind::Tpdo; c.pdo_number = 1; break;
    case 0x280: c.kind = FrameKind::Tpdo; c.pdo_number = 2; break;
    case 0x380: c.kind = FrameKind::Tpdo; c.pdo_number = 3; break;
    case 0x480: c.kind = FrameKind::Tpdo; c.pdo_number = 4; break;
    case 0x200: c.kind = FrameKind::Rpdo; c.pdo_number = 1; break;
    case 0x300: c.kind = FrameKind::Rpdo; c.pdo_number = 2; break;
    case 0x400: c.kind = FrameKind::Rpdo; c.pdo_number = 3; break;
    case 0x500: c.kind = FrameKind::Rpdo; c.pdo_number = 4; break;
    case 0x580: c.kind = FrameKind::SdoTx; break;
    case 0x600: c.kind = FrameKind::SdoRx; break;
    case 0x700: c.kind = FrameKind::NmtErrorControl; break;
    default: c.node = 0; break;
  }
  return c;
}

const char* frame_kind_name(FrameKind k) {
  switch (k) {
    case FrameKind::Nmt: return "NMT";
    case FrameKind::Sync: return "SYNC";
    case FrameKind::Emcy: return "EMCY";
    case FrameKind::Time: return "TIME";
    case FrameKind::Tpdo: return "TPDO";
    case FrameKind::Rpdo: return "RPDO";
    case FrameKind::SdoTx: return "SDO answer";
    case FrameKind::SdoRx: return "SDO request";
    case FrameKind::NmtErrorControl: return "heartbeat";
    case FrameKind::Unknown: break;
  }
  return "unknown";
}

}  // namespace hdtorque::canopen
