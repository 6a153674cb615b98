// vcan: our device-side building blocks (object dictionary, SDO server, NMT slave with heartbeat,
// device PDOs, CiA 402 device state machine) assembled into a device and driven by an independent
// python3-can master (tests/peers/master_peer.py) that checks every answer.
#include <gtest/gtest.h>

#include <atomic>
#include <string>
#include <thread>

#include "drivers/can/can_socket.h"
#include "drivers/canopen/device_pdo.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo_server.h"
#include "drivers/canopen/sync.h"
#include "drivers/cia402/device.h"
#include "vcan_peer.h"

namespace hdtorque::canopen {
namespace {

constexpr std::uint8_t kNode = 7;

class TestDevice {
 public:
  TestDevice() {
    od_.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, 0x00020192);
    od_.add_var(0x1001, 0, "Error register", DataType::unsigned8, Access::read_only, 0);
    od_.add_string(0x1008, 0, "Manufacturer device name", "hdtorque device-side test");
    auto& hb = od_.add_var(0x1017, 0, "Producer heartbeat time", DataType::unsigned16, Access::read_write, 100);
    hb.after_write = [this](OdEntry& e) { nmt_.set_heartbeat_period_ms(static_cast<std::uint16_t>(e.raw), now_); };
    od_.add_var(0x1018, 0, "Identity object", DataType::unsigned8, Access::constant, 1);
    od_.add_var(0x1018, 1, "Vendor-ID", DataType::unsigned32, Access::read_only, 0x0000ABCD);
    OdEntry dom;
    dom.index = 0x2100;
    dom.name = "Test domain";
    dom.type = DataType::domain;
    dom.access = Access::read_write;
    od_.add(dom);
    od_.add_var(0x6040, 0, "Controlword", DataType::unsigned16, Access::read_write_write, 0, true);
    od_.add_var(0x6041, 0, "Statusword", DataType::unsigned16, Access::read_only, 0, true);
    auto& mode = od_.add_var(0x6060, 0, "Modes of operation", DataType::integer8, Access::read_write, 0);
    mode.on_write = [](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      return raw == 10 ? SdoAbort::none : SdoAbort::value_range;
    };
    mode.after_write = [this](OdEntry& e) { od_.find(0x6061, 0)->raw = e.raw; };
    od_.add_var(0x6061, 0, "Modes of operation display", DataType::integer8, Access::read_only, 0);
    od_.add_var(0x6064, 0, "Position actual value", DataType::integer32, Access::read_only, 0, true);
    od_.add_var(0x6071, 0, "Target torque", DataType::integer16, Access::read_write_write, 0, true);
    PdoConfig r;
    r.direction = PdoDirection::rpdo;
    r.number = 1;
    r.mapping.add(0x6040, 0, 16);
    r.mapping.add(0x6071, 0, 16);
    pdos_.add(r);
    PdoConfig t;
    t.direction = PdoDirection::tpdo;
    t.number = 1;
    t.mapping.add(0x6041, 0, 16);
    pdos_.add(t);
  }

  // Device main loop on its own socket until `stop` (non-RT test thread).
  void run(can::CanSocket& sock, const std::atomic<bool>& stop) {
    now_ = monotonic_ns();
    power_on();
    can::CanFrame rpdo;
    bool have_rpdo = false;
    while (!stop.load()) {
      can::CanFrame f;
      const bool got = sock.receive_from_rt(f, monotonic_ns() + 5'000'000).ok();
      now_ = monotonic_ns();
      if (got && !f.error) {
        switch (nmt_.on_frame(f, now_)) {
          case NmtSlave::Action::reset_node:
          case NmtSlave::Action::reset_communication:
            power_on();
            have_rpdo = false;
            break;
          default:
            break;
        }
        sdo_.set_enabled(nmt_.sdo_allowed());
        if (auto a = sdo_.on_frame(f, now_)) (void)sock.send_from_any(*a);
        if (nmt_.pdo_allowed() && pdos_.is_rpdo(f)) {
          rpdo = f;
          have_rpdo = true;
        }
        if (nmt_.pdo_allowed() && decode_sync(f)) {
          if (have_rpdo && pdos_.apply_rpdo_from_rt(rpdo) == PdoRxResult::applied) {
            drive_.on_controlword_from_rt(static_cast<std::uint16_t>(od_.find(0x6040, 0)->raw));
          }
          have_rpdo = false;
          od_.find(0x6041, 0)->set_raw(drive_.statusword());
          od_.find(0x6064, 0)->set_raw(od_.find(0x6064, 0)->raw + 1);
          can::CanFrame out[4];
          const std::size_t n = pdos_.on_sync_from_rt(out);
          for (std::size_t i = 0; i < n; ++i) (void)sock.send_from_any(out[i]);
        }
      }
      if (auto a = sdo_.poll(now_)) (void)sock.send_from_any(*a);
      nmt_.poll(now_);
      can::CanFrame t;
      while (nmt_.pop_tx(t)) (void)sock.send_from_any(t);
    }
  }

 private:
  void power_on() {
    od_.reset_to_defaults(0x1000, 0x1FFF);
    pdos_.refresh();
    sdo_.reset();
    drive_.reset();
    drive_.init_done();
    nmt_.set_heartbeat_period_ms(static_cast<std::uint16_t>(od_.find(0x1017, 0)->raw), now_);
    nmt_.boot(now_);
  }

  std::int64_t now_ = 0;
  ObjectDictionary od_;
  DevicePdos pdos_{od_, kNode};
  SdoServer sdo_{od_, kNode};
  NmtSlave nmt_{kNode};
  cia402::DeviceStateMachine drive_;
};

}  // namespace

TEST(VcanPythonMasterVsOurDevice, independent_master_drives_nmt_sdo_pdo_and_cia402_of_our_device) {
  auto r = can::CanSocket::open(test::vcan_iface());
  ASSERT_TRUE(r.ok()) << r.error.message << " (vcan tests run under tools/vcan-run.sh)";
  TestDevice dev;
  std::atomic<bool> stop{false};
  std::thread t([&] { dev.run(r.socket, stop); });
  test::PeerProcess master("master_peer.py", {"--iface", test::vcan_iface(), "--node", std::to_string(kNode)});
  const int status = master.started() ? master.wait() : -2;
  stop = true;
  t.join();
  ASSERT_NE(status, -2) << "could not start /usr/bin/python3 tests/peers/master_peer.py";
  EXPECT_EQ(status, 0) << "master_peer.py reported failed checks (see its output above)";
}

}  // namespace hdtorque::canopen
