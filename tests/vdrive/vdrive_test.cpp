// Unit tests of the virtual drive without a bus: frames in, frames out, byte-exact where CiA 301/402
// fixes the bytes. The SDO requests and NMT/SYNC/RPDO frames are built by hand here (not with the
// project's client code), so a shared misunderstanding cannot hide.
#include "vcan_sim/vdrive/virtual_drive.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "drivers/canopen/eds.h"

namespace hdtorque::vdrive {
namespace {

constexpr std::int64_t kMs = 1'000'000;

can::CanFrame frame(std::uint32_t id, std::vector<std::uint8_t> d) {
  can::CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(d.size());
  std::copy(d.begin(), d.end(), f.data.begin());
  return f;
}

std::vector<std::uint8_t> bytes(const can::CanFrame& f) { return {f.data.begin(), f.data.begin() + f.len}; }

VdriveConfig quiet_config() {
  VdriveConfig c;
  c.plant.locked = true;
  c.plant.harmonics.clear();
  c.plant.noise_std_nm = 0.0;
  return c;
}

struct Bench {
  explicit Bench(VdriveConfig c = quiet_config()) : cfg(c), drive(cfg) {
    drive.power_on(now);
    drain();
  }
  std::vector<can::CanFrame> drain() {
    std::vector<can::CanFrame> out;
    can::CanFrame f;
    while (drive.pop_tx(f)) out.push_back(f);
    return out;
  }
  std::vector<can::CanFrame> send(const can::CanFrame& f) {
    drive.on_frame(f, now);
    return drain();
  }
  std::vector<can::CanFrame> tick(std::int64_t dt_ns) {
    now += dt_ns;
    drive.poll(now);
    return drain();
  }
  // Expedited SDO download of n bytes; returns the answer.
  can::CanFrame sdo_write(std::uint16_t idx, std::uint8_t sub, std::uint32_t v, int n) {
    const auto cs = static_cast<std::uint8_t>(0x23 | ((4 - n) << 2));
    auto r = send(frame(0x601, {cs, static_cast<std::uint8_t>(idx), static_cast<std::uint8_t>(idx >> 8), sub,
                                static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
                                static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 24)}));
    EXPECT_EQ(r.size(), 1U);
    return r.empty() ? can::CanFrame{} : r[0];
  }
  can::CanFrame sdo_read(std::uint16_t idx, std::uint8_t sub) {
    auto r = send(frame(0x601, {0x40, static_cast<std::uint8_t>(idx), static_cast<std::uint8_t>(idx >> 8), sub, 0, 0,
                                0, 0}));
    EXPECT_EQ(r.size(), 1U);
    return r.empty() ? can::CanFrame{} : r[0];
  }
  std::vector<can::CanFrame> sync() {
    now += kMs;
    return send(frame(0x080, {}));
  }
  void rpdo(std::uint16_t cw, std::int16_t torque_pm) {
    const auto t = static_cast<std::uint16_t>(torque_pm);
    send(frame(0x201, {static_cast<std::uint8_t>(cw), static_cast<std::uint8_t>(cw >> 8),
                       static_cast<std::uint8_t>(t), static_cast<std::uint8_t>(t >> 8)}));
  }
  // NMT start, mode 10, shutdown / switch on / enable through RPDOs and SYNCs.
  void enable() {
    send(frame(0x000, {0x01, 0x01}));
    EXPECT_EQ(bytes(sdo_write(0x6060, 0, 10, 1)), (std::vector<std::uint8_t>{0x60, 0x60, 0x60, 0, 0, 0, 0, 0}));
    for (std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
      rpdo(cw, 0);
      sync();
    }
    ASSERT_EQ(drive.state_machine().state(), cia402::State::operation_enabled);
  }
  static std::uint32_t abort_code(const can::CanFrame& f) {
    EXPECT_EQ(f.data[0], 0x80);
    return static_cast<std::uint32_t>(f.data[4]) | (static_cast<std::uint32_t>(f.data[5]) << 8) |
           (static_cast<std::uint32_t>(f.data[6]) << 16) | (static_cast<std::uint32_t>(f.data[7]) << 24);
  }
  static can::CanFrame get(const std::vector<can::CanFrame>& v, std::uint32_t id) {
    for (const auto& f : v)
      if (f.id == id) return f;
    ADD_FAILURE() << "no frame 0x" << std::hex << id;
    return can::CanFrame{};
  }
  static const can::CanFrame* find(const std::vector<can::CanFrame>& v, std::uint32_t id) {
    for (const auto& f : v)
      if (f.id == id) return &f;
    return nullptr;
  }
  VdriveConfig cfg;
  VirtualDrive drive;
  std::int64_t now = 1'000'000'000;
};

TEST(EdsFile, matches_object_dictionary_in_code) {
  VirtualDrive d(VdriveConfig{});
  const auto eds = canopen::parse_eds_file(std::string(HDT_SOURCE_DIR) + "/config/hd-vdrive.eds");
  const auto problems = canopen::check_against_eds(d.od(), eds, 1);
  std::string all;
  for (const auto& p : problems) all += p + "\n";
  EXPECT_TRUE(problems.empty()) << all;
  EXPECT_GT(eds.objects.size(), 80U);
}

TEST(EdsFile, checker_notices_a_changed_object) {
  VirtualDrive d(VdriveConfig{});
  d.od().find(0x6071, 0)->pdo_mappable = false;  // the code no longer matches the EDS
  const auto eds = canopen::parse_eds_file(std::string(HDT_SOURCE_DIR) + "/config/hd-vdrive.eds");
  EXPECT_FALSE(canopen::check_against_eds(d.od(), eds, 1).empty());
}

TEST(VirtualDrive, power_on_sends_bootup_and_reads_device_type_expedited) {
  VdriveConfig c = quiet_config();
  VirtualDrive d(c);
  d.power_on(0);
  can::CanFrame f;
  ASSERT_TRUE(d.pop_tx(f));
  EXPECT_EQ(f.id, 0x701U);
  EXPECT_EQ(bytes(f), (std::vector<std::uint8_t>{0x00}));
  Bench b;
  EXPECT_EQ(bytes(b.sdo_read(0x1000, 0)), (std::vector<std::uint8_t>{0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00}));
  EXPECT_EQ(b.sdo_read(0x1018, 0).data[4], 4);
  EXPECT_EQ(bytes(b.sdo_read(0x6502, 0)), (std::vector<std::uint8_t>{0x43, 0x02, 0x65, 0x00, 0x00, 0x02, 0x00, 0x00}));
}

TEST(VirtualDrive, device_name_is_read_segmented) {
  Bench b;
  const auto r = b.sdo_read(0x1008, 0);
  EXPECT_EQ(bytes(r), (std::vector<std::uint8_t>{0x41, 0x08, 0x10, 0x00, 9, 0, 0, 0}));  // segmented, size 9
  auto s1 = b.send(frame(0x601, {0x60, 0, 0, 0, 0, 0, 0, 0}));
  ASSERT_EQ(s1.size(), 1U);
  EXPECT_EQ(bytes(s1[0]), (std::vector<std::uint8_t>{0x00, 'h', 'd', '-', 'v', 'd', 'r', 'i'}));
  auto s2 = b.send(frame(0x601, {0x70, 0, 0, 0, 0, 0, 0, 0}));
  ASSERT_EQ(s2.size(), 1U);
  EXPECT_EQ(bytes(s2[0]), (std::vector<std::uint8_t>{0x1B, 'v', 'e', 0, 0, 0, 0, 0}));  // toggle, 5 unused, last
}

TEST(VirtualDrive, sdo_abort_codes) {
  Bench b;
  EXPECT_EQ(Bench::abort_code(b.sdo_read(0x2000, 0)), 0x06020000U);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1000, 0, 1, 4)), 0x06010002U);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x6041, 0, 1, 2)), 0x06010002U);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x6040, 0, 6, 4)), 0x06070010U);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x6060, 0, 3, 1)), 0x06090030U);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1003, 0, 2, 1)), 0x06090030U);
  // Mapping may not change while the PDO is enabled.
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1600, 0, 1, 1)), 0x08000022U);
  EXPECT_EQ(b.sdo_write(0x6060, 0, 10, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_read(0x6061, 0).data[4], 10);
}

TEST(VirtualDrive, nmt_commands_change_state_and_reset_boots_again) {
  Bench b;
  EXPECT_EQ(b.drive.nmt_state(), canopen::NmtState::pre_operational);
  b.send(frame(0x000, {0x01, 0x01}));
  EXPECT_EQ(b.drive.nmt_state(), canopen::NmtState::operational);
  b.send(frame(0x000, {0x02, 0x00}));  // broadcast stop
  EXPECT_EQ(b.drive.nmt_state(), canopen::NmtState::stopped);
  EXPECT_TRUE(b.send(frame(0x601, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0})).empty());  // no SDO when stopped
  b.send(frame(0x000, {0x80, 0x01}));
  EXPECT_EQ(b.drive.nmt_state(), canopen::NmtState::pre_operational);
  b.send(frame(0x000, {0x01, 0x02}));  // other node
  EXPECT_EQ(b.drive.nmt_state(), canopen::NmtState::pre_operational);
  b.sdo_write(0x1017, 0, 250, 2);
  auto r = b.send(frame(0x000, {0x82, 0x01}));  // reset communication: 0x1017 back to default
  ASSERT_NE(Bench::find(r, 0x701), nullptr);
  EXPECT_EQ(Bench::get(r, 0x701).data[0], 0x00);
  EXPECT_EQ(b.sdo_read(0x1017, 0).data[4], 100);
  b.sdo_write(0x6072, 0, 1000, 2);
  r = b.send(frame(0x000, {0x81, 0x01}));  // reset node: application objects too
  ASSERT_NE(Bench::find(r, 0x701), nullptr);
  EXPECT_EQ(b.sdo_read(0x6072, 0).data[4] | (b.sdo_read(0x6072, 0).data[5] << 8), 2800);
}

TEST(VirtualDrive, heartbeat_every_0x1017_ms) {
  Bench b;
  int beats = 0;
  for (int i = 0; i < 1000; ++i) {
    for (const auto& f : b.tick(kMs)) {
      if (f.id == 0x701) {
        EXPECT_EQ(f.data[0], 0x7F);
        ++beats;
      }
    }
  }
  EXPECT_EQ(beats, 10);  // 100 ms default over 1 s
  b.sdo_write(0x1017, 0, 20, 2);
  beats = 0;
  for (int i = 0; i < 1000; ++i)
    for (const auto& f : b.tick(kMs)) beats += f.id == 0x701 ? 1 : 0;
  EXPECT_NEAR(beats, 50, 1);
  EXPECT_EQ(b.drive.command("heartbeat off", b.now), "");
  beats = 0;
  for (int i = 0; i < 200; ++i)
    for (const auto& f : b.tick(kMs)) beats += f.id == 0x701 ? 1 : 0;
  EXPECT_EQ(beats, 0);
}

TEST(VirtualDrive, state_machine_statusword_through_pdos) {
  Bench b;
  b.send(frame(0x000, {0x01, 0x01}));
  b.sdo_write(0x6060, 0, 10, 1);
  auto sw_of = [](const std::vector<can::CanFrame>& v) {
    const auto* t = Bench::find(v, 0x181);
    EXPECT_NE(t, nullptr);
    return t == nullptr ? 0 : t->data[0] | (t->data[1] << 8);
  };
  EXPECT_EQ(sw_of(b.sync()) & 0x6F, 0x40 | 0x00);  // switch on disabled (mask 0x4F → 0x40)
  b.rpdo(0x06, 0);
  EXPECT_EQ(sw_of(b.sync()) & 0x6F, 0x21);
  b.rpdo(0x07, 0);
  EXPECT_EQ(sw_of(b.sync()) & 0x6F, 0x23);
  b.rpdo(0x0F, 0);
  EXPECT_EQ(sw_of(b.sync()) & 0x6F, 0x27);
  b.rpdo(0x02, 0);  // quick stop: ends in switch on disabled with option code 2
  EXPECT_EQ(sw_of(b.sync()) & 0x4F, 0x40);
}

TEST(VirtualDrive, lockstep_cycle_matches_simulator_order) {
  // Commands u_k sent after SYNC k must appear exactly as plant.advance(u_k) between SYNC k+1 and k+2.
  VdriveConfig c;  // moving load, ripple, noise, ADC: the full plant
  c.seed = 5;
  Bench b(c);
  b.enable();
  // Reference: the same plant driven in the simulator's order, started at the drive's first SYNC
  // (3 SYNCs so far: the plant has advanced twice with zero torque).
  plant::Plant ref(c.plant, c.seed);
  for (int k = 0; k < 3; ++k) {
    ref.sample();
    if (k < 2) ref.advance(0.0, 1e-3);
  }
  // Simulator order: out_k = sample(); u_k = f(out_k); advance(u_{k-1}). So between sample k-1 and
  // sample k the plant runs with u_{k-2}.
  double u_km1 = 0.0, u_km2 = 0.0;
  for (int k = 0; k < 300; ++k) {
    const auto s = b.sync();
    ref.advance(u_km2, 1e-3);
    const auto o = ref.sample();
    const auto* t = Bench::find(s, 0x181);
    ASSERT_NE(t, nullptr);
    const auto sensor = static_cast<std::int16_t>(t->data[2] | (t->data[3] << 8));
    const auto pos = static_cast<std::int32_t>(static_cast<std::uint32_t>(t->data[4]) | (static_cast<std::uint32_t>(t->data[5]) << 8) |
                                               (static_cast<std::uint32_t>(t->data[6]) << 16) |
                                               (static_cast<std::uint32_t>(t->data[7]) << 24));
    ASSERT_EQ(sensor, static_cast<std::int16_t>(std::lround(o.sensor_torque_nm * 100.0))) << k;
    ASSERT_EQ(pos, o.encoder_counts) << k;
    // New command after this SYNC: a ‰ value that the drive turns into Nm with 0x6076 = 35 Nm.
    const auto pm = static_cast<std::int16_t>(std::lround(-1000.0 * std::sin(o.theta_m_rad / 50.0)));
    b.rpdo(0x0F, pm);
    u_km2 = u_km1;
    u_km1 = pm * 35.0 / 1000.0;
  }
  EXPECT_GT(b.drive.plant().peek().theta_m_rad, 10.0);
}

TEST(VirtualDrive, command_reaches_sample_two_syncs_later) {
  VdriveConfig c = quiet_config();
  c.plant.adc_bits = 0;  // one period of P(s) after a 35 Nm step is below one 10-bit LSB
  Bench b(c);
  b.enable();
  b.sync();
  b.rpdo(0x0F, 1000);  // after SYNC k
  auto s1 = b.sync();  // SYNC k+1: latched, not yet applied
  EXPECT_EQ(Bench::get(s1, 0x181).data[2], 0);
  EXPECT_EQ(b.drive.applied_command_nm(), 35.0);
  b.rpdo(0x0F, 1000);
  auto s2 = b.sync();  // SYNC k+2: one period of P(s) with 35 Nm
  const auto sensor = static_cast<std::int16_t>(Bench::get(s2, 0x181).data[2] | (Bench::get(s2, 0x181).data[3] << 8));
  EXPECT_GT(sensor, 0);
}

TEST(VirtualDrive, target_torque_is_per_mille_of_rated_and_clamped_by_max_torque) {
  Bench b;
  b.enable();
  b.rpdo(0x0F, 500);
  b.sync();
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), 17.5);
  b.sdo_write(0x6076, 0, 10000, 4);  // 10 Nm rated
  b.rpdo(0x0F, -500);
  b.sync();
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), -5.0);
  b.sdo_write(0x6072, 0, 300, 2);
  b.rpdo(0x0F, 1000);
  auto s = b.sync();
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), 3.0);
  EXPECT_NE(Bench::get(s, 0x181).data[1] & 0x08, 0);  // statusword bit 11: internal limit active
}

TEST(VirtualDrive, leaving_operation_enabled_removes_torque) {
  Bench b;
  b.enable();
  b.rpdo(0x0F, 800);
  b.sync();
  EXPECT_GT(b.drive.applied_command_nm(), 0.0);
  b.rpdo(0x07, 800);  // disable operation, torque still requested
  b.sync();
  EXPECT_EQ(b.drive.applied_command_nm(), 0.0);
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::switched_on);
  // SDO controlword works as well and acts at once.
  b.rpdo(0x0F, 800);
  b.sync();
  EXPECT_GT(b.drive.applied_command_nm(), 0.0);
  b.sdo_write(0x6040, 0, 0x06, 2);
  EXPECT_EQ(b.drive.applied_command_nm(), 0.0);
}

TEST(VirtualDrive, missing_rpdo_faults_after_configured_cycles_when_the_option_is_on) {
  VdriveConfig c = quiet_config();
  c.rpdo_timeout_cycles = 5;  // off by default
  Bench b(c);
  b.enable();
  std::vector<can::CanFrame> all;
  int cycles = 0;
  while (b.drive.state_machine().state() == cia402::State::operation_enabled && cycles < 20) {
    const auto s = b.sync();
    all.insert(all.end(), s.begin(), s.end());
    ++cycles;
  }
  EXPECT_EQ(cycles, static_cast<int>(b.cfg.rpdo_timeout_cycles));
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::fault);
  const auto* e = Bench::find(all, 0x081);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(bytes(*e), (std::vector<std::uint8_t>{0x50, 0x82, 0x11, 0, 0, 0, 0, 0}));  // 0x8250, generic+comm
  EXPECT_EQ(b.drive.applied_command_nm(), 0.0);
  EXPECT_EQ(b.sdo_read(0x603F, 0).data[4] | (b.sdo_read(0x603F, 0).data[5] << 8), 0x8250);
  EXPECT_EQ(b.sdo_read(0x1003, 0).data[4], 1);
  EXPECT_EQ(b.sdo_read(0x1003, 1).data[4] | (b.sdo_read(0x1003, 1).data[5] << 8), 0x8250);
  // Fault reset: EMCY error reset, error register cleared.
  b.rpdo(0x80, 0);
  const auto r = b.sync();
  const auto* reset = Bench::find(r, 0x081);
  ASSERT_NE(reset, nullptr);
  EXPECT_EQ(bytes(*reset), (std::vector<std::uint8_t>{0, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::switch_on_disabled);
}

TEST(VirtualDrive, sync_loss_faults_after_bound_from_0x1006) {
  VdriveConfig c = quiet_config();
  c.sync_timeout_cycles = 10;
  c.sync_timeout_min_s = 0.0;
  Bench b(c);
  b.sdo_write(0x1006, 0, 2000, 4);  // 2 ms cycle → 20 ms bound
  EXPECT_EQ(b.drive.sync_timeout_ns(), 20 * kMs);
  b.enable();
  b.rpdo(0x0F, 500);
  b.sync();
  const std::int64_t t_last_sync = b.now;
  std::int64_t t_fault = 0;
  std::vector<can::CanFrame> emcy;
  for (int i = 0; i < 100 && t_fault == 0; ++i) {
    for (const auto& f : b.tick(kMs / 2))
      if (f.id == 0x081) emcy.push_back(f);
    if (b.drive.state_machine().state() == cia402::State::fault) t_fault = b.now;
  }
  ASSERT_NE(t_fault, 0);
  EXPECT_GT(t_fault - t_last_sync, 20 * kMs);
  EXPECT_LE(t_fault - t_last_sync, 21 * kMs);
  ASSERT_EQ(emcy.size(), 1U);
  EXPECT_EQ(emcy[0].data[0] | (emcy[0].data[1] << 8), 0x8700);
  EXPECT_EQ(b.drive.applied_command_nm(), 0.0);
}

TEST(VirtualDrive, by_default_a_drive_whose_master_fell_silent_keeps_its_last_torque) {
  Bench b;  // default configuration: no SYNC or RPDO timeout of its own, 0x6007 = 0
  b.enable();
  b.rpdo(0x0F, 500);
  b.sync();
  ASSERT_DOUBLE_EQ(b.drive.applied_command_nm(), 17.5);
  for (int i = 0; i < 50; ++i) b.sync();  // SYNCs without RPDO
  for (int i = 0; i < 100; ++i) EXPECT_EQ(Bench::find(b.tick(50 * kMs), 0x081), nullptr);  // 5 s: no SYNC
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::operation_enabled);
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), 17.5);
  // Pre-operational: no PDOs any more, the last command stays applied.
  EXPECT_EQ(Bench::find(b.send(frame(0x000, {0x80, 0x01})), 0x081), nullptr);
  b.sync();
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), 17.5);
  // Reset communication with 0x6007 = 0: the application goes on (why the master's boot steps a
  // drive down before it reconfigures it).
  b.send(frame(0x000, {0x82, 0x01}));
  b.sync();
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::operation_enabled);
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), 17.5);
}

TEST(VirtualDrive, nmt_stop_reacts_as_0x6007_says) {
  for (const int option : {0, 1, 2, 3}) {
    SCOPED_TRACE(option);
    Bench b;
    b.sdo_write(0x6007, 0, static_cast<std::uint32_t>(option), 2);
    b.enable();
    b.rpdo(0x0F, 500);
    b.sync();
    const auto r = b.send(frame(0x000, {0x02, 0x01}));  // NMT stop
    b.sync();
    const cia402::State want[] = {cia402::State::operation_enabled, cia402::State::fault,
                                  cia402::State::switch_on_disabled, cia402::State::switch_on_disabled};
    EXPECT_EQ(b.drive.state_machine().state(), want[option]);
    EXPECT_EQ(b.drive.applied_command_nm(), option == 0 ? 17.5 : 0.0);
    EXPECT_EQ(Bench::find(r, 0x081) != nullptr, option == 1);  // a fault reaction reports its code
  }
}

namespace {
// 0x1016:01 = master node 0x7F, 300 ms; a heartbeat of the master (0x77F, operational).
void consume_master(Bench& b) { EXPECT_EQ(b.sdo_write(0x1016, 1, 0x007F012C, 4).data[0], 0x60); }
std::vector<can::CanFrame> master_heartbeat(Bench& b) { return b.send(frame(0x77F, {0x05})); }
}  // namespace

TEST(VirtualDrive, heartbeat_consumer_starts_on_the_first_heartbeat_and_times_out_after_the_consumer_time) {
  Bench b;
  b.sdo_write(0x6007, 0, 3, 2);  // quick stop
  consume_master(b);
  b.enable();
  b.rpdo(0x0F, 500);
  b.sync();
  // No heartbeat of the master yet: not supervised, however long.
  for (int i = 0; i < 20; ++i) b.tick(100 * kMs);
  EXPECT_FALSE(b.drive.heartbeat_consumer_armed());
  EXPECT_DOUBLE_EQ(b.drive.applied_command_nm(), 17.5);
  // Heartbeats every 100 ms keep it alive; another node's heartbeat and a boot-up do not count.
  for (int i = 0; i < 10; ++i) {
    master_heartbeat(b);
    EXPECT_EQ(Bench::find(b.tick(100 * kMs), 0x081), nullptr);
  }
  EXPECT_TRUE(b.drive.heartbeat_consumer_armed());
  EXPECT_EQ(b.drive.heartbeat_consumer_timeouts(), 0u);
  master_heartbeat(b);
  const std::int64_t last = b.now;
  std::int64_t emcy_at = 0;
  std::vector<can::CanFrame> emcy;
  for (int i = 0; i < 100 && emcy_at == 0; ++i) {
    if (i % 10 == 0) b.send(frame(0x77E, {0x05}));
    if (i == 5) b.send(frame(0x77F, {0x00}));
    for (const auto& f : b.tick(5 * kMs))
      if (f.id == 0x081) {
        emcy.push_back(f);
        emcy_at = b.now;
      }
  }
  ASSERT_EQ(emcy.size(), 1u);
  EXPECT_EQ(emcy[0].data[0] | (emcy[0].data[1] << 8), 0x8130);
  EXPECT_GT(emcy_at - last, 300 * kMs);
  EXPECT_LE(emcy_at - last, 305 * kMs);
  EXPECT_EQ(b.drive.applied_command_nm(), 0.0);  // quick stop: torque removed at once
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::switch_on_disabled);  // 0x605A = 2
  // Not armed again until the next heartbeat, then supervised anew.
  for (int i = 0; i < 10; ++i) EXPECT_EQ(Bench::find(b.tick(100 * kMs), 0x081), nullptr);
  master_heartbeat(b);
  EXPECT_TRUE(b.drive.heartbeat_consumer_armed());
}

TEST(VirtualDrive, heartbeat_consumer_timeout_reaction_follows_0x6007) {
  for (const int option : {0, 1, 2, 3}) {
    SCOPED_TRACE(option);
    Bench b;
    b.sdo_write(0x6007, 0, static_cast<std::uint32_t>(option), 2);
    consume_master(b);
    b.enable();
    b.rpdo(0x0F, 500);
    b.sync();
    master_heartbeat(b);
    std::vector<can::CanFrame> emcy;
    for (int i = 0; i < 10; ++i)
      for (const auto& f : b.tick(50 * kMs))
        if (f.id == 0x081) emcy.push_back(f);
    ASSERT_EQ(emcy.size(), 1u);
    EXPECT_EQ(emcy[0].data[0] | (emcy[0].data[1] << 8), 0x8130);
    b.sync();
    const cia402::State want[] = {cia402::State::operation_enabled, cia402::State::fault,
                                  cia402::State::switch_on_disabled, cia402::State::switch_on_disabled};
    EXPECT_EQ(b.drive.state_machine().state(), want[option]);
    EXPECT_EQ(b.drive.applied_command_nm(), option == 0 ? 17.5 : 0.0);
    if (option == 1) {
      EXPECT_EQ(b.sdo_read(0x603F, 0).data[4] | (b.sdo_read(0x603F, 0).data[5] << 8), 0x8130);
    }
  }
  // 0x6007 takes 0..3 only.
  Bench b;
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x6007, 0, 4, 2)), 0x06090031u);
}

TEST(VirtualDrive, pdo_remapping_over_sdo) {
  Bench b;
  // TPDO1 → statusword + velocity (16 + 32 bits), transmission every 2nd SYNC.
  EXPECT_EQ(b.sdo_write(0x1800, 1, 0x80000181u, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A00, 0, 0, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A00, 1, 0x60410010u, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A00, 2, 0x606C0020u, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A00, 3, 0x20000010u, 4).data[0], 0x60);  // checked when the count is set:
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1A00, 0, 3, 1)), 0x06020000U);  // 0x2000 does not exist
  EXPECT_EQ(b.sdo_write(0x1A00, 0, 2, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1800, 2, 2, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1800, 1, 0x181u, 4).data[0], 0x60);
  b.send(frame(0x000, {0x01, 0x01}));
  int seen = 0;
  for (int k = 0; k < 10; ++k) {
    const auto s = b.sync();
    if (const auto* t = Bench::find(s, 0x181)) {
      EXPECT_EQ(t->len, 6);
      ++seen;
    }
  }
  EXPECT_EQ(seen, 5);
}

TEST(VirtualDrive, fault_injection_commands) {
  Bench b;
  b.enable();
  EXPECT_EQ(b.drive.command("tpdo drop 3", b.now), "");
  int tpdos = 0;
  for (int k = 0; k < 5; ++k) {
    b.rpdo(0x0F, 0);
    tpdos += Bench::find(b.sync(), 0x181) != nullptr ? 1 : 0;
  }
  EXPECT_EQ(tpdos, 2);
  EXPECT_EQ(b.drive.command("tpdo delay 2", b.now), "");
  b.rpdo(0x0F, 0);
  EXPECT_EQ(Bench::find(b.sync(), 0x181), nullptr);
  b.rpdo(0x0F, 0);
  EXPECT_EQ(Bench::find(b.sync(), 0x181), nullptr);
  b.rpdo(0x0F, 0);
  EXPECT_NE(Bench::find(b.sync(), 0x181), nullptr);
  EXPECT_EQ(b.drive.command("tpdo resume", b.now), "");
  EXPECT_EQ(b.drive.command("sdo abort 0x1018 * 0x08000020", b.now), "");
  EXPECT_EQ(Bench::abort_code(b.sdo_read(0x1018, 2)), 0x08000020U);
  EXPECT_EQ(b.drive.command("sdo abort clear", b.now), "");
  EXPECT_EQ(b.sdo_read(0x1018, 2).data[0], 0x43);
  EXPECT_EQ(b.drive.command("plant ripple_scale 0.5", b.now), "");
  EXPECT_NE(b.drive.command("plant no_such 1", b.now), "");
  EXPECT_NE(b.drive.command("jump", b.now), "");
  // Fault with a given code.
  b.drive.command("fault 0x2310", b.now);
  auto f = b.drain();
  ASSERT_NE(Bench::find(f, 0x081), nullptr);
  EXPECT_EQ(Bench::get(f, 0x081).data[0] | (Bench::get(f, 0x081).data[1] << 8), 0x2310);
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::fault);
  // Reboot: boot-up again, Pre-operational, switch on disabled.
  b.drive.command("reboot", b.now);
  f = b.drain();
  ASSERT_NE(Bench::find(f, 0x701), nullptr);
  EXPECT_EQ(b.drive.nmt_state(), canopen::NmtState::pre_operational);
  EXPECT_EQ(b.drive.state_machine().state(), cia402::State::switch_on_disabled);
  EXPECT_EQ(b.drive.boot_count(), 2U);
  // Silent: nothing at all.
  b.drive.command("silent on", b.now);
  EXPECT_TRUE(b.send(frame(0x601, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0})).empty());
  for (int i = 0; i < 300; ++i) EXPECT_TRUE(b.tick(kMs).empty());
  b.drive.command("silent off", b.now);
  EXPECT_EQ(b.sdo_read(0x1000, 0).data[0], 0x43);
}

TEST(VirtualDrive, scripted_faults_run_at_sync_count_and_time) {
  VdriveConfig c = quiet_config();
  c.faults.push_back({std::nullopt, 4, "fault 0x4210", 0});
  c.faults.push_back({0.0095, std::nullopt, "reboot", 0});
  Bench b(c);
  b.send(frame(0x000, {0x01, 0x01}));
  std::vector<can::CanFrame> all;
  for (int k = 0; k < 12; ++k) {
    const auto s = b.sync();
    if (k == 3) {
      ASSERT_NE(Bench::find(s, 0x081), nullptr);
      EXPECT_EQ(Bench::get(s, 0x081).data[0] | (Bench::get(s, 0x081).data[1] << 8), 0x4210);
    }
    if (k == 10) {
      EXPECT_NE(Bench::find(s, 0x701), nullptr);  // plant time 0.010 s at the 11th SYNC
    } else {
      EXPECT_EQ(Bench::find(s, 0x701), nullptr) << k;
    }
  }
}

TEST(VirtualDrive, realtime_mode_integrates_plant_against_the_clock) {
  VdriveConfig c = quiet_config();
  c.time_mode = TimeMode::realtime;
  c.plant.locked = false;
  c.plant.gravity_torque_nm = 0.0;
  Bench b(c);
  for (int i = 0; i < 250; ++i) b.tick(kMs);  // no SYNC at all: the load still turns
  EXPECT_NEAR(b.drive.plant().state().time_s, 0.25, 1e-9);
  EXPECT_NEAR(b.drive.plant().peek().theta_m_rad, 2 * 3.141592653589793 * 11.4 * 0.25, 1e-6);
  b.sync();  // 1 ms later
  EXPECT_NEAR(b.drive.plant().state().time_s, 0.251, 1e-9);
}

TEST(VdriveConfig, loads_shipped_file_and_scenario_overrides_plant) {
  const auto c = load_vdrive_config(std::string(HDT_SOURCE_DIR) + "/config/vdrive.yaml");
  EXPECT_EQ(c.iface, "vcan0");
  EXPECT_EQ(c.node_id, 1);
  auto root = ConfigNode::load_string("vdrive: {node_id: 3, time_mode: realtime}\n", "v.yaml");
  auto scen = ConfigNode::load_string(
      "period_s: 0.002\nseed: 9\nplant:\n  load: {inertia_kg_m2: 10.0}\ncontroller: {anything: 1}\n", "s.yaml");
  const auto s = load_vdrive_config(root, &scen);
  EXPECT_EQ(s.node_id, 3);
  EXPECT_EQ(s.time_mode, TimeMode::realtime);
  EXPECT_EQ(s.period_s, 0.002);
  EXPECT_EQ(s.seed, 9U);
  EXPECT_EQ(s.plant.inertia_kg_m2, 10.0);
  EXPECT_DOUBLE_EQ(s.sync_timeout_min_s, 0.02);
}

TEST(VdriveConfig, bad_keys_name_file_line_and_key) {
  auto bad = [](const std::string& y) {
    try {
      auto root = ConfigNode::load_string(y, "v.yaml");
      load_vdrive_config(root, nullptr);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(bad("vdrive:\n  node_idd: 2\n"), "v.yaml:2: vdrive.node_idd: unknown key; did you mean 'node_id'?");
  EXPECT_NE(bad("vdrive:\n  node_id: 200\n").find("v.yaml:2: vdrive.node_id: value 200 is out of range"),
            std::string::npos);
  EXPECT_NE(bad("vdrive:\n  faults:\n    - {at_s: 1, at_sync: 2, command: reboot}\n")
                .find("vdrive.faults[0]: give exactly one of at_s and at_sync"),
            std::string::npos);
  EXPECT_EQ(bad("vdrive:\n  faults:\n    - {at_sync: 2, command: reboot}\n    - {at_s: 1, command: \"tpdo drop many\"}\n"),
            "v.yaml:4: vdrive.faults[1].command: usage: tpdo drop N|all, tpdo delay CYCLES, tpdo resume");
  EXPECT_NE(bad("vdrive:\n  faults:\n    - {at_s: 1, command: \"plant resonance_scale.4 1.2\"}\n")
                .find("vdrive.faults[0].command: resonance_scale.4: no complex pole pair 4"),
            std::string::npos);
  EXPECT_NE(bad("vdrive:\n  time_mode: fast\n").find("'fast' is not one of: lockstep, realtime"), std::string::npos);
  EXPECT_NE(bad("plant:\n  sensor: {bits: 10}\n").find("plant.sensor.bits: unknown key"), std::string::npos);
}

// ---- SYNC counter (0x1019) and the sample's counter object 0x2111 ------------------------------

TEST(VirtualDrive, sync_counter_overflow_0x1019_writable_only_while_cycle_period_is_zero) {
  Bench b;
  ASSERT_NE(b.drive.od().find(0x1006, 0)->raw, 0U);  // default period 1000 us
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1019, 0, 10, 1)), 0x08000022U);
  EXPECT_EQ(b.drive.od().find(0x1019, 0)->raw, 0U);
  EXPECT_EQ(b.sdo_write(0x1006, 0, 0, 4).data[0], 0x60);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1019, 0, 1, 1)), 0x06090030U);    // 1 is reserved
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1019, 0, 241, 1)), 0x06090030U);  // 241..255 reserved
  EXPECT_EQ(bytes(b.sdo_write(0x1019, 0, 240, 1)), (std::vector<std::uint8_t>{0x60, 0x19, 0x10, 0, 0, 0, 0, 0}));
  EXPECT_EQ(b.sdo_write(0x1019, 0, 2, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1006, 0, 1000, 4).data[0], 0x60);
  EXPECT_EQ(Bench::abort_code(b.sdo_write(0x1019, 0, 0, 1)), 0x08000022U);
  EXPECT_EQ(b.sdo_read(0x1019, 0).data[4], 2);
  // NMT reset communication restores the default (0: SYNC without counter).
  b.send(frame(0x000, {0x82, 0x01}));
  EXPECT_EQ(b.sdo_read(0x1019, 0).data[4], 0);
}

// TPDO2 = 0x2111:00 (8 bits), the way hdtorqued maps it.
void map_sample_counter_tpdo2(Bench& b) {
  EXPECT_EQ(b.sdo_write(0x1801, 1, 0x80000281u, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A01, 0, 0, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A01, 1, 0x21110008u, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1A01, 0, 1, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1801, 1, 0x281u, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1801, 2, 1, 1).data[0], 0x60);
}

TEST(VirtualDrive, tpdo_carries_the_counter_of_the_sync_it_was_sampled_on_also_when_delayed) {
  Bench b;
  map_sample_counter_tpdo2(b);
  EXPECT_EQ(b.sdo_write(0x1006, 0, 0, 4).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1019, 0, 5, 1).data[0], 0x60);
  EXPECT_EQ(b.sdo_write(0x1006, 0, 1000, 4).data[0], 0x60);
  b.send(frame(0x000, {0x01, 0x01}));
  std::vector<std::uint8_t> seen;
  for (int c : {1, 2, 3, 4, 5, 1, 2}) {
    b.now += kMs;
    const auto out = b.send(frame(0x080, {static_cast<std::uint8_t>(c)}));
    ASSERT_NE(Bench::find(out, 0x181), nullptr);
    const auto t2 = Bench::get(out, 0x281);
    ASSERT_EQ(t2.len, 1);
    seen.push_back(t2.data[0]);
    EXPECT_EQ(Bench::find(out, 0x081), nullptr) << "EMCY on a SYNC of the right length";
  }
  EXPECT_EQ(seen, (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 1, 2}));
  // Delayed by 2: the frames that go out after SYNC 5 were sampled on SYNC 3 and say so.
  EXPECT_EQ(b.drive.command("tpdo delay 2", b.now), "");
  seen.clear();
  for (int c : {3, 4, 5, 1, 2}) {
    b.now += kMs;
    const auto out = b.send(frame(0x080, {static_cast<std::uint8_t>(c)}));
    if (const auto* t2 = Bench::find(out, 0x281)) {
      seen.push_back(t2->data[0]);
      EXPECT_NE(Bench::find(out, 0x181), nullptr);
    }
  }
  EXPECT_EQ(seen, (std::vector<std::uint8_t>{3, 4, 5}));
}

TEST(VirtualDrive, sync_of_the_wrong_length_for_0x1019_is_processed_and_reported_once_by_emcy_0x8240) {
  Bench b;
  map_sample_counter_tpdo2(b);
  b.send(frame(0x000, {0x01, 0x01}));
  // 0x1019 = 0 but the SYNC carries a byte.
  auto out = b.send(frame(0x080, {7}));
  ASSERT_NE(Bench::find(out, 0x081), nullptr);
  const auto e = Bench::get(out, 0x081);
  EXPECT_EQ(e.data[0] | (e.data[1] << 8), 0x8240);
  EXPECT_EQ(Bench::get(out, 0x281).data[0], 0) << "no counter configured: the sample counter is 0";
  EXPECT_NE(Bench::find(out, 0x181), nullptr);
  out = b.send(frame(0x080, {8}));
  EXPECT_EQ(Bench::find(out, 0x081), nullptr) << "reported once";
  out = b.send(frame(0x080, {}));
  EXPECT_EQ(Bench::find(out, 0x081), nullptr);
  EXPECT_EQ(b.drive.sync_count(), 3U);
}

// ---- "no answer to one SDO" ---------------------------------------------------------------------

TEST(VirtualDrive, sdo_ignore_leaves_n_requests_to_one_object_unanswered_then_answers_again) {
  Bench b;
  const can::CanFrame up1018_1 = frame(0x601, {0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0});
  const can::CanFrame up1018_2 = frame(0x601, {0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0});
  EXPECT_EQ(b.drive.command("sdo ignore 0x1018 1 2", b.now), "");
  EXPECT_TRUE(b.send(up1018_1).empty());
  EXPECT_EQ(b.send(up1018_2).size(), 1U) << "another subindex is answered";
  // The client's timeout abort for the unanswered request is accepted silently.
  EXPECT_TRUE(b.send(frame(0x601, {0x80, 0x18, 0x10, 0x01, 0x00, 0x00, 0x04, 0x05})).empty());
  EXPECT_TRUE(b.send(up1018_1).empty());
  EXPECT_EQ(b.send(up1018_1).size(), 1U) << "answered after 2 ignored requests";
  EXPECT_EQ(b.drive.sdo_requests_ignored(), 2U);
  // Downloads too, all subindices, until `sdo answer`.
  EXPECT_EQ(b.drive.command("sdo ignore 0x1017 * all", b.now), "");
  for (int i = 0; i < 5; ++i)
    EXPECT_TRUE(b.send(frame(0x601, {0x2B, 0x17, 0x10, 0x00, 0x64, 0, 0, 0})).empty());
  EXPECT_EQ(b.drive.command("sdo answer", b.now), "");
  EXPECT_EQ(b.sdo_write(0x1017, 0, 100, 2).data[0], 0x60);
  EXPECT_EQ(b.drive.command("sdo ignore 0x1017", b.now).rfind("usage", 0), 0U);
  EXPECT_EQ(b.drive.command("sdo ignore 0x1017 0 0", b.now).rfind("usage", 0), 0U);
  EXPECT_EQ(b.drive.command("sdo ignore 0x1017 0 many", b.now).rfind("usage", 0), 0U);
}

TEST(VirtualDrive, sdo_ignore_scripted_at_sync_0_is_in_force_before_the_first_sync) {
  VdriveConfig c = quiet_config();
  ScriptedFault f;
  f.at_sync = 0;
  f.command = "sdo ignore 0x6060 0 1";
  c.faults.push_back(f);
  Bench b(c);
  EXPECT_TRUE(b.send(frame(0x601, {0x2F, 0x60, 0x60, 0x00, 10, 0, 0, 0})).empty());
  EXPECT_EQ(b.sdo_write(0x6060, 0, 10, 1).data[0], 0x60);
}

// hd-vdrive reads a scenario's gear effects (the same plant section hdtorque-sim reads), with located
// errors for bad gear keys.
TEST(VdriveConfig, scenario_gear_effects_are_read_and_bad_gear_keys_are_located) {
  const auto c = load_vdrive_config(std::string(HDT_SOURCE_DIR) + "/config/vdrive.yaml",
                                    std::string(HDT_SOURCE_DIR) + "/config/scenarios/real_gear.yaml");
  EXPECT_TRUE(c.plant.gear.compliance.enabled);
  EXPECT_EQ(c.plant.gear.compliance.stiffness_nm_per_rad, (std::vector<double>{6.7e4, 1.1e5, 1.2e5}));
  EXPECT_TRUE(c.plant.gear.friction.enabled);
  EXPECT_EQ(c.plant.gear.transmission_error.harmonics.size(), 2U);
  EXPECT_EQ(c.plant.gear.current_loop.bandwidth_hz, 1000.0);
  EXPECT_EQ(c.plant.gear.sensor.lowpass_hz, 1000.0);
  auto root = ConfigNode::load_string("vdrive: {node_id: 1}\n", "v.yaml");
  auto scen = ConfigNode::load_string("plant:\n  gear:\n    friction: {coulomb_nm: 1, static_nm: 0.5}\n", "s.yaml");
  try {
    (void)load_vdrive_config(root, &scen);
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("s.yaml:3: plant.gear.friction.static_nm: must be >= coulomb_nm"),
              std::string::npos)
        << e.what();
  }
}

// ---- TPDO timing jitter -----------------------------------------------------------------------

// Uniform jitter 300 ± 200 µs: every TPDO leaves within [100, 500] µs after its SYNC, the delays spread
// over that band with the configured mean, and each carries exactly the bytes a drive without jitter
// sends for that SYNC (the sample is the SYNC's; only its arrival moves). Config errors are located.
TEST(VirtualDrive, tpdo_jitter_moves_the_arrival_within_the_configured_band_not_the_sample) {
  VdriveConfig jc = quiet_config();
  jc.plant.locked = false;  // a moving plant: each cycle's sample differs
  jc.plant.harmonics = {{2, 1.0, 0.0, 0.0}};
  jc.tpdo_jitter = {JitterDistribution::uniform, 300e-6, 200e-6, 500e-6};
  VdriveConfig nc = jc;
  nc.tpdo_jitter = {};
  Bench j(jc), n(nc);
  for (Bench* b : {&j, &n}) b->send(frame(0x000, {0x01, 0x01}));
  constexpr std::int64_t kStep = 10'000;  // 10 µs
  std::vector<double> delays_us;
  for (int cycle = 0; cycle < 300; ++cycle) {
    const auto ref = n.send(frame(0x080, {}));
    const can::CanFrame want = Bench::get(ref, 0x181);
    auto out = j.send(frame(0x080, {}));
    std::int64_t waited = 0;
    const can::CanFrame* got = Bench::find(out, 0x181);
    can::CanFrame seen{};
    bool have = got != nullptr;
    if (have) seen = *got;
    while (waited < kMs) {
      waited += kStep;
      const auto t = j.tick(kStep);
      if (!have)
        if (const auto* g = Bench::find(t, 0x181)) {
          seen = *g;
          have = true;
          delays_us.push_back(static_cast<double>(waited) / 1e3);
        }
    }
    n.now += kMs;
    ASSERT_TRUE(have) << "cycle " << cycle << ": no TPDO within the cycle";
    ASSERT_EQ(bytes(seen), bytes(want)) << "cycle " << cycle;
  }
  ASSERT_EQ(delays_us.size(), 300u);
  double lo = 1e9, hi = 0, mean = 0;
  for (double d : delays_us) {
    lo = std::min(lo, d);
    hi = std::max(hi, d);
    mean += d / static_cast<double>(delays_us.size());
  }
  std::printf("[measured] TPDO delay after SYNC: min %.0f us, mean %.1f us, max %.0f us (300 cycles)\n", lo, mean, hi);
  EXPECT_GE(lo, 100.0);
  EXPECT_LE(hi, 510.0);  // + one 10 µs poll step
  EXPECT_NEAR(mean, 305.0, 20.0);
  EXPECT_GT(hi - lo, 300.0) << "the delays spread over the band";

  auto bad = [](const std::string& y) {
    try {
      auto root = ConfigNode::load_string(y, "v.yaml");
      load_vdrive_config(root, nullptr);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(bad("vdrive:\n  tpdo_jitter: {distribution: gaussian, mean_s: 2.0e-4, spread_s: 5.0e-5}\n"), "");
  EXPECT_NE(bad("vdrive:\n  period_s: 0.001\n  tpdo_jitter: {mean_s: 5.0e-4, spread_s: 1.0e-4, max_s: 0.002}\n")
                .find("v.yaml:3: vdrive.tpdo_jitter.max_s: must be below the cycle period_s"),
            std::string::npos);
  EXPECT_NE(bad("vdrive:\n  tpdo_jitter: {distribution: poisson}\n").find("'poisson' is not one of"), std::string::npos);
  EXPECT_NE(bad("vdrive:\n  tpdo_jitter: {mean_s: 1.0e-4, spread_s: 2.0e-4}\n").find("tpdo_jitter.spread_s"),
            std::string::npos);
}

}  // namespace
}  // namespace hdtorque::vdrive
