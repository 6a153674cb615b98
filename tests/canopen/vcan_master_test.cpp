// vcan: our master services (boot sequence, SDO client, heartbeat/EMCY consumers, CiA 402 master)
// against an independent python3-can drive (tests/peers/drive_peer.py), including its misbehaviours.
// No wall-clock assertions: deadlines are generous because under user-mode Linux time is not real.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "drivers/can/can_socket.h"
#include "drivers/canopen/boot.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/frame_log.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/socket_frame_io.h"
#include "drivers/canopen/sync.h"
#include "drivers/cia402/master.h"
#include "vcan_peer.h"

namespace hdtorque::canopen {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint8_t kNode = 5;

struct Bus {
  can::CanSocket sock;
  Bus() {
    auto r = can::CanSocket::open(test::vcan_iface());
    if (!r.ok()) {
      ADD_FAILURE() << r.error.message << " (vcan tests run under tools/vcan-run.sh)";
      return;
    }
    sock = std::move(r.socket);
    // Drop anything still queued from a previous test's peer.
    can::CanFrame f;
    while (sock.receive_for_from_rt(f, 0).ok()) {
    }
  }
  // Waits for the boot-up a freshly started peer sends (python start-up can take seconds under UML).
  bool wait_bootup(std::int64_t timeout_ns = 60'000 * kMs) {
    const std::int64_t end = monotonic_ns() + timeout_ns;
    can::CanFrame f;
    while (sock.receive_from_rt(f, end).ok()) {
      if (f.id == heartbeat_cob_id(kNode) && f.len == 1 && f.data[0] == 0) return true;
    }
    return false;
  }
};

BootConfig boot_cfg() {
  BootConfig c = BootConfig::default_cst(kNode);
  c.sdo.timeout_ns = 500 * kMs;
  c.sdo.retries = 1;
  c.bootup_timeout_ns = 10'000 * kMs;
  c.heartbeat_producer_ms = 50;
  c.identity.vendor_id = 0x0000ABCD;
  return c;
}

std::vector<std::string> run_peer_boot(Bus& bus, const BootConfig& cfg, BootResult& r) {
  SocketFrameIo io(bus.sock);
  std::vector<std::string> log;
  r = run_boot_non_rt(io, cfg, [&](const std::string& s) { log.push_back(s); });
  return log;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& l : v) s += "  " + l + "\n";
  return s;
}

}  // namespace

TEST(VcanMasterVsPythonDrive, boots_and_brings_the_drive_to_operation_enabled_in_cst) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--node", "5"});
  ASSERT_TRUE(peer.started());
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  const auto log = run_peer_boot(bus, boot_cfg(), r);
  ASSERT_TRUE(r.ok) << r.message(kNode) << "\n" << join(log);
  bool mode_line = false;
  for (const auto& l : log) mode_line = mode_line || l == "SDO download 0x6060:00 = 10 -> ok";
  EXPECT_TRUE(mode_line) << join(log);

  // Segmented upload of a string from an independent server.
  SocketFrameIo io(bus.sock);
  const SdoResult name = sdo_upload_non_rt(io, kNode, 0x1008, 0, boot_cfg().sdo);
  ASSERT_TRUE(name.ok()) << name.message();
  EXPECT_EQ(std::string(name.data.begin(), name.data.end()), "python peer drive");

  // Cyclic exchange: SYNC -> TPDO1 -> 402 master -> RPDO1 until operation enabled with torque.
  const BootConfig cfg = boot_cfg();
  const PdoMapping& tx = cfg.pdos[1].mapping;
  const PdoMapping& rx = cfg.pdos[0].mapping;
  cia402::MasterStateMachine m;
  m.set_target(cia402::Target::operation_enabled);
  SyncProducer sync;
  std::int64_t sensor = 0;
  int cycles = 0;
  for (; cycles < 200; ++cycles) {
    ASSERT_TRUE(bus.sock.send_from_any(sync.next_from_rt()).ok());
    can::CanFrame f;
    bool got = false;
    const std::int64_t end = monotonic_ns() + 5'000 * kMs;
    while (!got && bus.sock.receive_from_rt(f, end).ok()) got = f.id == tpdo_cob_id(1, kNode);
    ASSERT_TRUE(got) << "no TPDO1 after SYNC " << cycles;
    std::uint64_t v[3];
    ASSERT_TRUE(pdo_unpack(tx, f, v)) << describe_frame(f);
    sensor = sign_extend(v[1], 16);
    const std::uint16_t cw = m.step_from_rt(static_cast<std::uint16_t>(v[0]));
    const std::int16_t torque = m.torque_allowed() ? 100 : 0;
    const std::uint64_t out[2] = {cw, static_cast<std::uint16_t>(torque)};
    can::CanFrame rp;
    rp.id = rpdo_cob_id(1, kNode);
    ASSERT_TRUE(pdo_pack(rx, out, rp));
    ASSERT_TRUE(bus.sock.send_from_any(rp).ok());
    if (m.torque_allowed() && sensor == 350) break;
  }
  EXPECT_LT(cycles, 20);
  EXPECT_EQ(m.state(), cia402::State::operation_enabled);
  EXPECT_EQ(sensor, 350);  // the peer reports 3.5 x the commanded per-mille value
}

TEST(VcanMasterVsPythonDrive, refuses_a_device_that_is_not_cia402) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--device-type", "0x00000191"});
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  run_peer_boot(bus, boot_cfg(), r);
  ASSERT_FALSE(r.ok);
  EXPECT_NE(r.message(kNode).find("0x00000191 is not a CiA 402 drive"), std::string::npos) << r.message(kNode);
}

TEST(VcanMasterVsPythonDrive, reports_object_and_abort_code_of_a_refusing_drive) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--abort", "6060:00=08000022"});
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  run_peer_boot(bus, boot_cfg(), r);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.sdo.code, SdoAbort::data_transfer_state);
  EXPECT_EQ(r.error.sdo.index, 0x6060);
  EXPECT_FALSE(r.error.sdo.local);
  EXPECT_NE(r.message(kNode).find("SDO node 5 0x6060:00: abort 0x08000022"), std::string::npos) << r.message(kNode);
}

TEST(VcanMasterVsPythonDrive, retries_a_silent_drive_then_reports_the_timeout) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--silent", "1017"});
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  auto cfg = boot_cfg();
  cfg.sdo.timeout_ns = 300 * kMs;
  cfg.sdo.retries = 2;
  run_peer_boot(bus, cfg, r);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.sdo.code, SdoAbort::timeout);
  EXPECT_EQ(r.error.sdo.index, 0x1017);
  EXPECT_NE(r.message(kNode).find("no answer after 3 attempt(s)"), std::string::npos) << r.message(kNode);
}

TEST(VcanMasterVsPythonDrive, toggle_error_in_a_segmented_upload_is_detected_and_aborted) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--toggle-error", "1008"});
  ASSERT_TRUE(bus.wait_bootup());
  SocketFrameIo io(bus.sock);
  const SdoResult r = sdo_upload_non_rt(io, kNode, 0x1008, 0, boot_cfg().sdo);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.code, SdoAbort::toggle_bit);
  EXPECT_TRUE(r.error.local);
  EXPECT_EQ(r.attempts, 1);  // not retried: the server answered
}

TEST(VcanMasterVsPythonDrive, answer_for_another_index_and_short_answer_fail_cleanly) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py",
                         {"--iface", test::vcan_iface(), "--wrong-index", "1018", "--short-answer", "1000"});
  ASSERT_TRUE(bus.wait_bootup());
  SocketFrameIo io(bus.sock);
  const SdoResult a = sdo_upload_non_rt(io, kNode, 0x1018, 1, boot_cfg().sdo);
  EXPECT_EQ(a.error.code, SdoAbort::general) << a.message();
  const SdoResult b = sdo_upload_non_rt(io, kNode, 0x1000, 0, boot_cfg().sdo);
  EXPECT_EQ(b.error.code, SdoAbort::bad_command) << b.message();
  const SdoResult c = sdo_upload_non_rt(io, kNode, 0x1018, 2, boot_cfg().sdo);  // every 0x1018 answer is wrong
  EXPECT_EQ(c.error.code, SdoAbort::general) << c.message();
  const SdoResult d = sdo_upload_non_rt(io, kNode, 0x6041, 0, boot_cfg().sdo);
  EXPECT_TRUE(d.ok()) << d.message();  // the server is still usable afterwards
}

TEST(VcanMasterVsPythonDrive, heartbeat_that_stops_is_detected) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--heartbeat-stop", "5"});
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  run_peer_boot(bus, boot_cfg(), r);
  ASSERT_TRUE(r.ok) << r.message(kNode);
  HeartbeatConsumer hb(kNode, 500 * kMs);
  hb.arm(monotonic_ns());
  bool seen = false, lost = false;
  const std::int64_t end = monotonic_ns() + 30'000 * kMs;
  while (!lost && monotonic_ns() < end) {
    can::CanFrame f;
    const auto rr = bus.sock.receive_from_rt(f, monotonic_ns() + 50 * kMs);
    const std::int64_t now = monotonic_ns();
    if (rr.ok()) seen = seen || hb.on_frame(f, now) == HeartbeatConsumer::Event::state_changed;
    lost = hb.poll(now) == HeartbeatConsumer::Event::timed_out;
  }
  EXPECT_TRUE(seen);
  EXPECT_TRUE(lost);
  EXPECT_EQ(hb.timeouts(), 1u);
}

TEST(VcanMasterVsPythonDrive, emcy_storm_is_reported_once_and_the_rest_counted) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py", {"--iface", test::vcan_iface(), "--emcy-storm", "100"});
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  run_peer_boot(bus, boot_cfg(), r);  // ends with NMT start, which triggers the storm
  ASSERT_TRUE(r.ok) << r.message(kNode);
  EmcyConsumer ec(kNode, 10, 60'000 * kMs);
  int storms = 0;
  const std::int64_t end = monotonic_ns() + 20'000 * kMs;
  while (ec.received() < 100 && monotonic_ns() < end) {
    can::CanFrame f;
    if (bus.sock.receive_from_rt(f, end).ok() && ec.on_frame(f, monotonic_ns()) == EmcyConsumer::Event::storm) {
      ++storms;
    }
  }
  EXPECT_EQ(ec.received(), 100u);
  EXPECT_EQ(storms, 1);
  EXPECT_EQ(ec.suppressed(), 89u);
  EXPECT_EQ(ec.last().code, 0x4210);
}

TEST(VcanMasterVsPythonDrive, unexpected_bootup_is_a_reboot_and_fault_reset_recovers) {
  Bus bus;
  test::PeerProcess peer("drive_peer.py",
                         {"--iface", test::vcan_iface(), "--fault-after-syncs", "3", "--reboot-after-syncs", "40"});
  ASSERT_TRUE(bus.wait_bootup());
  BootResult r;
  run_peer_boot(bus, boot_cfg(), r);
  ASSERT_TRUE(r.ok) << r.message(kNode);
  HeartbeatConsumer hb(kNode, 5'000 * kMs);
  EmcyConsumer ec(kNode);
  cia402::MasterStateMachine m;
  m.set_target(cia402::Target::operation_enabled);
  const BootConfig cfg = boot_cfg();
  const PdoMapping& tx = cfg.pdos[1].mapping;
  const PdoMapping& rx = cfg.pdos[0].mapping;
  bool faulted = false, recovered = false, rebooted = false;
  for (int k = 0; k < 60 && !rebooted; ++k) {
    ASSERT_TRUE(bus.sock.send_from_any(encode_sync()).ok());
    const std::int64_t end = monotonic_ns() + 3'000 * kMs;
    can::CanFrame f;
    bool got = false;
    while (!got && bus.sock.receive_from_rt(f, end).ok()) {
      const std::int64_t now = monotonic_ns();
      if (hb.on_frame(f, now) == HeartbeatConsumer::Event::rebooted) rebooted = true;
      if (ec.on_frame(f, now) == EmcyConsumer::Event::emcy) faulted = true;
      got = f.id == tpdo_cob_id(1, kNode) || rebooted;
    }
    if (rebooted) break;
    ASSERT_TRUE(got) << "no TPDO1 at SYNC " << k;
    std::uint64_t v[3];
    ASSERT_TRUE(pdo_unpack(tx, f, v));
    const std::uint16_t cw = m.step_from_rt(static_cast<std::uint16_t>(v[0]));
    if (m.fault()) m.request_fault_reset();
    if (faulted && m.torque_allowed()) recovered = true;
    const std::uint64_t out[2] = {cw, 0};
    can::CanFrame rp;
    rp.id = rpdo_cob_id(1, kNode);
    ASSERT_TRUE(pdo_pack(rx, out, rp));
    ASSERT_TRUE(bus.sock.send_from_any(rp).ok());
  }
  EXPECT_TRUE(faulted);
  EXPECT_EQ(ec.last().code, 0x2310);
  EXPECT_GE(m.faults_seen(), 1u);
  EXPECT_TRUE(recovered);
  EXPECT_TRUE(rebooted);
  EXPECT_EQ(hb.reboots(), 1u);
}

}  // namespace hdtorque::canopen
