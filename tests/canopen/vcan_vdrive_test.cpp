// vcan: our master services against the project's virtual drive (hd-vdrive), and the independent
// python3-can master (tests/peers/master_peer.py) against hd-vdrive.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "drivers/can/can_socket.h"
#include "drivers/canopen/boot.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/frame_log.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/socket_frame_io.h"
#include "drivers/canopen/sync.h"
#include "drivers/cia402/master.h"
#include "vcan_peer.h"

namespace hdtorque::canopen {
namespace {

constexpr std::int64_t kMs = 1'000'000;

std::vector<std::string> vdrive_argv() {
  return {std::string(HDT_BIN_DIR) + "/hd-vdrive", "--config", std::string(HDT_SOURCE_DIR) + "/config/vdrive.yaml"};
}

bool wait_bootup(can::CanSocket& s, std::uint8_t node) {
  const std::int64_t end = monotonic_ns() + 60'000 * kMs;
  can::CanFrame f;
  while (s.receive_from_rt(f, end).ok()) {
    if (f.id == heartbeat_cob_id(node) && f.len == 1 && f.data[0] == 0) return true;
  }
  return false;
}

}  // namespace

TEST(VcanMasterVsHdVdrive, boots_enables_cst_and_commands_torque) {
  constexpr std::uint8_t kNode = 5;
  auto r = can::CanSocket::open(test::vcan_iface());
  ASSERT_TRUE(r.ok()) << r.error.message << " (vcan tests run under tools/vcan-run.sh)";
  can::CanSocket& sock = r.socket;
  test::PeerProcess drive(vdrive_argv(), {"--iface", test::vcan_iface(), "--node-id", "5"});
  ASSERT_TRUE(drive.started());
  ASSERT_TRUE(wait_bootup(sock, kNode)) << "hd-vdrive sent no boot-up";

  BootConfig cfg = BootConfig::default_cst(kNode);
  cfg.expected_device_type = 0x00020192;
  cfg.identity.product_code = 0x48440402;
  cfg.sdo.timeout_ns = 500 * kMs;
  cfg.bootup_timeout_ns = 10'000 * kMs;
  SocketFrameIo io(sock);
  std::vector<std::string> log;
  const BootResult b = run_boot_non_rt(io, cfg, [&](const std::string& s) { log.push_back(s); });
  std::string all;
  for (const auto& l : log) all += "  " + l + "\n";
  ASSERT_TRUE(b.ok) << b.message(kNode) << "\n" << all;

  const PdoMapping& tx = cfg.pdos[1].mapping;
  const PdoMapping& rx = cfg.pdos[0].mapping;
  cia402::MasterStateMachine m;
  m.set_target(cia402::Target::operation_enabled);
  HeartbeatConsumer hb(kNode, 5'000 * kMs);
  EmcyConsumer ec(kNode);
  int enabled_cycles = 0;
  std::int64_t max_sensor = 0;
  for (int k = 0; k < 400; ++k) {
    if (k == 300) m.set_target(cia402::Target::switch_on_disabled);
    ASSERT_TRUE(sock.send_from_any(encode_sync()).ok());
    can::CanFrame f;
    bool got = false;
    const std::int64_t end = monotonic_ns() + 5'000 * kMs;
    while (!got && sock.receive_from_rt(f, end).ok()) {
      const std::int64_t now = monotonic_ns();
      (void)hb.on_frame(f, now);
      ASSERT_NE(ec.on_frame(f, now), EmcyConsumer::Event::emcy) << describe_frame(f);
      got = f.id == tpdo_cob_id(1, kNode);
    }
    ASSERT_TRUE(got) << "no TPDO1 after SYNC " << k;
    std::uint64_t v[3];
    ASSERT_TRUE(pdo_unpack(tx, f, v)) << describe_frame(f);
    const std::uint16_t cw = m.step_from_rt(static_cast<std::uint16_t>(v[0]));
    ASSERT_FALSE(m.fault()) << "drive fault, statusword " << std::hex << v[0];
    if (m.torque_allowed()) ++enabled_cycles;
    max_sensor = std::max<std::int64_t>(max_sensor, sign_extend(v[1], 16));
    const std::int16_t torque = m.torque_allowed() ? 100 : 0;  // 100 per mille of 35 Nm
    const std::uint64_t out[2] = {cw, static_cast<std::uint16_t>(torque)};
    can::CanFrame rp;
    rp.id = rpdo_cob_id(1, kNode);
    ASSERT_TRUE(pdo_pack(rx, out, rp));
    ASSERT_TRUE(sock.send_from_any(rp).ok());
  }
  EXPECT_GT(enabled_cycles, 280);
  EXPECT_GT(max_sensor, 100);  // the sensor (0.01 Nm) responds to 3.5 Nm
  EXPECT_EQ(m.state(), cia402::State::switch_on_disabled);
  EXPECT_EQ(hb.reboots(), 0u);
}

TEST(VcanPythonMasterVsHdVdrive, independent_master_drives_hd_vdrive) {
  auto r = can::CanSocket::open(test::vcan_iface());
  ASSERT_TRUE(r.ok()) << r.error.message;
  test::PeerProcess drive(vdrive_argv(), {"--iface", test::vcan_iface(), "--node-id", "7"});
  ASSERT_TRUE(drive.started());
  ASSERT_TRUE(wait_bootup(r.socket, 7)) << "hd-vdrive sent no boot-up";
  test::PeerProcess master("master_peer.py", {"--iface", test::vcan_iface(), "--node", "7", "--device-name",
                                              "hd-vdrive", "--domain-index", "none"});
  ASSERT_TRUE(master.started());
  EXPECT_EQ(master.wait(), 0) << "master_peer.py reported failed checks against hd-vdrive (output above)";
}

}  // namespace hdtorque::canopen
