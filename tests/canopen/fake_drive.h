// An in-process CiA 402-like device assembled from the device-side building blocks (OD, SDO server,
// NMT slave, PDOs), with switches for misbehaviour. Used to test the master's boot sequence.
#pragma once

#include <deque>
#include <optional>
#include <vector>

#include "drivers/canopen/device_pdo.h"
#include "drivers/canopen/frame_io.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo_server.h"

namespace hdtorque::canopen::test {

struct FakeDrive {
  std::uint8_t node = 5;
  ObjectDictionary od;
  DevicePdos pdos{od, node};
  SdoServer sdo{od, node};
  NmtSlave nmt{node};
  // misbehaviour
  bool send_bootup = true;
  std::optional<std::uint16_t> silent_index;  // never answer SDO requests for this index
  int reboot_after_requests = -1;             // send a boot-up instead of answering request n
  bool mode_display_follows = true;
  int requests = 0;

  explicit FakeDrive(std::uint32_t device_type = 0x00020192) {
    od.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, device_type);
    od.add_var(0x1006, 0, "Communication cycle period", DataType::unsigned32, Access::read_write, 0);
    auto& hb = od.add_var(0x1017, 0, "Producer heartbeat time", DataType::unsigned16, Access::read_write, 0);
    hb.after_write = [this](OdEntry& e) { nmt.set_heartbeat_period_ms(static_cast<std::uint16_t>(e.raw), 0); };
    od.add_var(0x1018, 0, "Identity object", DataType::unsigned8, Access::constant, 4);
    od.add_var(0x1018, 1, "Vendor-ID", DataType::unsigned32, Access::read_only, 0x12345678);
    od.add_var(0x1018, 2, "Product code", DataType::unsigned32, Access::read_only, 0x402);
    od.add_var(0x1018, 3, "Revision number", DataType::unsigned32, Access::read_only, 0x00010000);
    od.add_var(0x1018, 4, "Serial number", DataType::unsigned32, Access::read_only, 1);
    od.add_var(0x6040, 0, "Controlword", DataType::unsigned16, Access::read_write_write, 0, true);
    od.add_var(0x6041, 0, "Statusword", DataType::unsigned16, Access::read_only, 0x0250, true);
    auto& mode = od.add_var(0x6060, 0, "Modes of operation", DataType::integer8, Access::read_write, 0);
    mode.on_write = [](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      return raw == 10 ? SdoAbort::none : SdoAbort::value_range;
    };
    mode.after_write = [this](OdEntry& e) {
      if (mode_display_follows) od.find(0x6061, 0)->raw = e.raw;
    };
    od.add_var(0x6061, 0, "Modes of operation display", DataType::integer8, Access::read_only, 0);
    od.add_var(0x6064, 0, "Position actual value", DataType::integer32, Access::read_only, 0, true);
    od.add_var(0x6071, 0, "Target torque", DataType::integer16, Access::read_write_write, 0, true);
    od.add_var(0x2110, 0, "Sensor torque", DataType::integer16, Access::read_only, 0, true);
    PdoConfig r;
    r.direction = PdoDirection::rpdo;
    r.number = 1;
    pdos.add(r);
    PdoConfig t;
    t.direction = PdoDirection::tpdo;
    t.number = 1;
    pdos.add(t);
    nmt.boot(0);
    can::CanFrame f;
    while (nmt.pop_tx(f)) {
    }
  }

  std::vector<can::CanFrame> handle(const can::CanFrame& f, std::int64_t now) {
    std::vector<can::CanFrame> out;
    const auto a = nmt.on_frame(f, now);
    if (a == NmtSlave::Action::reset_communication || a == NmtSlave::Action::reset_node) {
      sdo.reset();
      od.reset_to_defaults(0x1000, 0x1FFF);
      pdos.refresh();
      if (send_bootup) {
        nmt.boot(now);
      }
    }
    if (f.id == 0x600u + node) {
      ++requests;
      if (requests == reboot_after_requests) {
        nmt.boot(now);
      } else if (!(silent_index && f.len == 8 && (f.data[0] & 0xE0) != 0 &&
                   (f.data[1] | (f.data[2] << 8)) == *silent_index)) {
        if (auto r = sdo.on_frame(f, now)) out.push_back(*r);
      }
    }
    can::CanFrame t;
    while (nmt.pop_tx(t)) out.push_back(t);
    return out;
  }
};

// FrameIo that connects a master to a FakeDrive in the same thread; simulated time.
struct FakeBusIo : FrameIo {
  FakeDrive& drive;
  std::deque<can::CanFrame> rx;
  std::vector<can::CanFrame> sent;
  std::int64_t t = 0;
  explicit FakeBusIo(FakeDrive& d) : drive(d) {}
  bool send(const can::CanFrame& f) override {
    sent.push_back(f);
    for (auto& r : drive.handle(f, t)) rx.push_back(r);
    return true;
  }
  bool receive(can::CanFrame& out, std::int64_t deadline) override {
    if (rx.empty()) {
      if (deadline > t) t = deadline;
      return false;
    }
    t += 100'000;  // 0.1 ms per frame
    out = rx.front();
    rx.pop_front();
    return true;
  }
  std::int64_t now_ns() override { return t; }
};

}  // namespace hdtorque::canopen::test
