// Garbage in: random frames (random ids near every CANopen function code, random lengths and bytes,
// RTR/extended/error flags) into every decoder and state machine. Nothing may crash, hang or read
// out of bounds (run under -fsanitize=address,undefined), and the machines must stay usable.
#include <gtest/gtest.h>

#include <random>

#include "drivers/canopen/boot.h"
#include "drivers/canopen/device_pdo.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/error_control.h"
#include "drivers/canopen/frame_log.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/sdo_server.h"
#include "drivers/canopen/sync.h"
#include "drivers/cia402/master.h"
#include "fake_drive.h"

namespace hdtorque::canopen {

namespace {
can::CanFrame random_frame(std::mt19937& rng) {
  static const std::uint32_t bases[] = {0x000, 0x080, 0x180, 0x200, 0x280, 0x580, 0x600, 0x700, 0x7E0};
  can::CanFrame f;
  f.id = (bases[rng() % 9] + (rng() % 4 == 0 ? rng() % 128 : 5)) & 0x7FFu;
  f.len = static_cast<std::uint8_t>(rng() % 10);  // 9 is invalid on purpose
  for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
  if (rng() % 8 == 0) {  // SDO-looking command bytes
    const std::uint8_t cmds[] = {0x00, 0x10, 0x20, 0x21, 0x23, 0x2F, 0x40, 0x41, 0x43, 0x4F, 0x60, 0x70, 0x80, 0xA0, 0xC0};
    f.data[0] = cmds[rng() % 15];
  }
  f.rtr = rng() % 20 == 0;
  f.extended = rng() % 20 == 0;
  f.error = rng() % 50 == 0;
  return f;
}
}  // namespace

TEST(Garbage, random_frames_never_crash_decoders_clients_servers_or_consumers) {
  std::mt19937 rng(12345);
  test::FakeDrive dev;
  SdoClient cli(5, 1'000'000);
  BootSequence boot(BootConfig::default_cst(5));
  HeartbeatConsumer hb(5, 1'000'000);
  EmcyConsumer ec(5);
  cia402::MasterStateMachine m;
  m.set_target(cia402::Target::operation_enabled);
  PdoMapping map = BootConfig::default_cst(5).pdos[1].mapping;
  std::int64_t now = 0;
  std::size_t text = 0;
  boot.start(now);
  for (int i = 0; i < 200'000; ++i) {
    const can::CanFrame f = random_frame(rng);
    now += 10'000;
    if (i % 5000 == 0) cli.start_upload(0x1008, 0, now);
    (void)classify(f);
    (void)decode_nmt(f);
    (void)decode_heartbeat(f);
    (void)decode_sync(f);
    (void)decode_emcy(f);
    (void)decode_sdo_request(f);
    (void)decode_sdo_response(f);
    cli.on_frame(f, now);
    cli.poll(now);
    boot.on_frame(f, now);
    boot.poll(now);
    if (boot.status() != BootSequence::Status::running) boot.start(now);
    (void)dev.handle(f, now);
    (void)dev.pdos.apply_rpdo_from_rt(f);
    (void)hb.on_frame(f, now);
    (void)hb.poll(now);
    (void)ec.on_frame(f, now);
    std::uint64_t v[8];
    if (pdo_unpack(map, f, v)) (void)m.step_from_rt(static_cast<std::uint16_t>(v[0]));
    (void)m.step_from_rt(static_cast<std::uint16_t>(rng()));
    if (i % 16 == 0) text += describe_frame(f).size();
    can::CanFrame t;
    while (cli.pop_tx(t)) {
    }
    while (boot.pop_tx(t)) {
    }
  }
  EXPECT_GT(text, 0u);
  // Still usable after all that: a clean boot against a fresh device works.
  test::FakeDrive fresh;
  test::FakeBusIo io(fresh);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  EXPECT_TRUE(r.ok) << r.message(5);
}

}  // namespace hdtorque::canopen
