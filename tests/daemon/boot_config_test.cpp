// make_boot_config: the start-up of one axis as data — PDO mapping entries, COB-IDs, the order of
// the SDO writes (expanded by canopen::BootSequence exactly as the service sends them), timing
// objects and the rated-torque check.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <ostream>
#include <string>
#include <vector>

#include "daemon/hdtorqued/boot_config.h"
#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "drivers/canopen/boot.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

DaemonConfig config_with_axis(std::uint8_t node) {
  DaemonConfig cfg;
  AxisConfig ax;
  ax.name = "j1";
  ax.node_id = node;
  ax.scaling.rated_torque_nm = 35.0;
  cfg.axes.push_back(ax);
  return cfg;
}

std::vector<std::uint32_t> entries(const canopen::PdoMapping& m) {
  std::vector<std::uint32_t> v;
  for (const auto& e : m.view()) v.push_back(canopen::encode_map_entry(e));
  return v;
}

// One SDO download as (index, subindex, value) from the expanded sequence.
struct Write {
  std::uint16_t index;
  std::uint8_t sub;
  std::uint32_t value;
  friend bool operator==(const Write&, const Write&) = default;
};
std::ostream& operator<<(std::ostream& os, const Write& w) {
  char b[48];
  std::snprintf(b, sizeof b, "0x%04X:%02X = 0x%08X", w.index, w.sub, w.value);
  return os << b;
}

std::vector<Write> writes(const canopen::BootConfig& bc) {
  canopen::BootSequence seq(bc);
  seq.start(0);
  std::vector<Write> w;
  for (const auto& st : seq.steps()) {
    if (st.kind != canopen::BootStep::Kind::download) continue;
    std::uint32_t v = 0;
    for (std::size_t i = st.value.size(); i-- > 0;) v = (v << 8) | st.value[i];
    w.push_back({st.index, st.subindex, v});
  }
  return w;
}

// The writes to one PDO's communication (comm) and mapping (map) objects, in order.
std::vector<Write> pdo_writes(const std::vector<Write>& all, std::uint16_t comm) {
  std::vector<Write> w;
  for (const auto& x : all)
    if (x.index == comm || x.index == comm + 0x200) w.push_back(x);
  return w;
}

}  // namespace

TEST(BootConfig, default_axis_maps_statusword_sensor_torque_position_and_controlword_target_torque) {
  const DaemonConfig cfg = config_with_axis(5);
  const AxisBootConfig b = make_boot_config(cfg, cfg.axes[0]);
  const canopen::BootConfig& bc = b.sequence;
  EXPECT_EQ(bc.node_id, 5);
  ASSERT_EQ(bc.pdos.size(), 2u);  // no sample counter: no TPDO2
  const canopen::PdoConfig& r = bc.pdos[0];
  const canopen::PdoConfig& t = bc.pdos[1];
  EXPECT_EQ(r.direction, canopen::PdoDirection::rpdo);
  EXPECT_EQ(r.number, 1);
  EXPECT_EQ(r.cob_id, 0x205u);
  EXPECT_EQ(entries(r.mapping), (std::vector<std::uint32_t>{0x60400010u, 0x60710010u}));
  EXPECT_EQ(t.direction, canopen::PdoDirection::tpdo);
  EXPECT_EQ(t.number, 1);
  EXPECT_EQ(t.cob_id, 0x185u);
  // Sensor torque: the configured manufacturer object (default 0x2001:00), I16.
  EXPECT_EQ(entries(t.mapping), (std::vector<std::uint32_t>{0x60410010u, 0x20010010u, 0x60640020u}));
  EXPECT_EQ(r.transmission_type, canopen::kTransmissionSync1);
  EXPECT_EQ(t.transmission_type, canopen::kTransmissionSync1);
  EXPECT_EQ(bc.expected_device_type, cfg.axes[0].identity.device_type);
  EXPECT_EQ(bc.mode_of_operation, canopen::kModeCyclicSyncTorque);
}

TEST(BootConfig, remapped_sensor_object_and_sample_counter_go_into_tpdo1_and_a_tpdo2_every_sync) {
  DaemonConfig cfg = config_with_axis(7);
  cfg.cycle.sync_counter_overflow = 16;
  AxisConfig& ax = cfg.axes[0];
  ax.pdo.torque_sensor_index = 0x2110;
  ax.pdo.torque_sensor_subindex = 3;
  ax.pdo.sample_counter_index = 0x2200;
  ax.pdo.sample_counter_subindex = 1;
  const canopen::BootConfig bc = make_boot_config(cfg, ax).sequence;
  ASSERT_EQ(bc.pdos.size(), 3u);
  EXPECT_EQ(entries(bc.pdos[1].mapping), (std::vector<std::uint32_t>{0x60410010u, 0x21100310u, 0x60640020u}));
  const canopen::PdoConfig& t2 = bc.pdos[2];
  EXPECT_EQ(t2.direction, canopen::PdoDirection::tpdo);
  EXPECT_EQ(t2.number, 2);
  EXPECT_EQ(t2.cob_id, 0x287u);
  EXPECT_EQ(t2.transmission_type, canopen::kTransmissionSync1);
  EXPECT_EQ(entries(t2.mapping), (std::vector<std::uint32_t>{0x22000108u}));
  EXPECT_EQ(bc.sync_counter_overflow, 16);
  // The mappings written are the ones the cycle decodes with.
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  EXPECT_EQ(bc.pdos[0].mapping, l.rpdo1);
  EXPECT_EQ(bc.pdos[1].mapping, l.tpdo1);
  EXPECT_EQ(bc.pdos[2].mapping, l.tpdo2);
}

TEST(BootConfig, custom_cob_ids_are_written_disabled_first_then_enabled) {
  DaemonConfig cfg = config_with_axis(5);
  cfg.cycle.sync_counter_overflow = 10;
  AxisConfig& ax = cfg.axes[0];
  ax.pdo.tpdo_cob_id = 0x1A5;
  ax.pdo.rpdo_cob_id = 0x225;
  ax.pdo.sample_counter_index = 0x2200;
  ax.pdo.sample_counter_cob_id = 0x2A5;
  const auto w = writes(make_boot_config(cfg, ax).sequence);
  const auto rpdo1 = pdo_writes(w, 0x1400), tpdo1 = pdo_writes(w, 0x1800), tpdo2 = pdo_writes(w, 0x1801);
  ASSERT_FALSE(rpdo1.empty());
  ASSERT_FALSE(tpdo1.empty());
  ASSERT_FALSE(tpdo2.empty());
  EXPECT_EQ(rpdo1.front(), (Write{0x1400, 1, 0x80000225u}));
  EXPECT_EQ(tpdo1.front(), (Write{0x1800, 1, 0x800001A5u}));
  EXPECT_EQ(tpdo2.front(), (Write{0x1801, 1, 0x800002A5u}));
  // enable = the same COB-ID without bit 31, just before the transmission type
  EXPECT_EQ(rpdo1[rpdo1.size() - 2], (Write{0x1400, 1, 0x225u}));
  EXPECT_EQ(tpdo1[tpdo1.size() - 2], (Write{0x1800, 1, 0x1A5u}));
  EXPECT_EQ(tpdo2[tpdo2.size() - 2], (Write{0x1801, 1, 0x2A5u}));
}

TEST(BootConfig, each_pdo_is_disabled_cleared_mapped_counted_enabled_then_given_its_transmission_type) {
  DaemonConfig cfg = config_with_axis(3);
  cfg.cycle.sync_counter_overflow = 16;
  cfg.axes[0].pdo.sample_counter_index = 0x2200;
  const auto w = writes(make_boot_config(cfg, cfg.axes[0]).sequence);
  EXPECT_EQ(pdo_writes(w, 0x1400), (std::vector<Write>{{0x1400, 1, 0x80000203u},
                                                       {0x1600, 0, 0},
                                                       {0x1600, 1, 0x60400010u},
                                                       {0x1600, 2, 0x60710010u},
                                                       {0x1600, 0, 2},
                                                       {0x1400, 1, 0x203u},
                                                       {0x1400, 2, 1}}));
  EXPECT_EQ(pdo_writes(w, 0x1800), (std::vector<Write>{{0x1800, 1, 0x80000183u},
                                                       {0x1800, 3, 0},
                                                       {0x1800, 5, 0},
                                                       {0x1A00, 0, 0},
                                                       {0x1A00, 1, 0x60410010u},
                                                       {0x1A00, 2, 0x20010010u},
                                                       {0x1A00, 3, 0x60640020u},
                                                       {0x1A00, 0, 3},
                                                       {0x1800, 1, 0x183u},
                                                       {0x1800, 2, 1}}));
  EXPECT_EQ(pdo_writes(w, 0x1801), (std::vector<Write>{{0x1801, 1, 0x80000283u},
                                                       {0x1801, 3, 0},
                                                       {0x1801, 5, 0},
                                                       {0x1A01, 0, 0},
                                                       {0x1A01, 1, 0x22000008u},
                                                       {0x1A01, 0, 1},
                                                       {0x1801, 1, 0x283u},
                                                       {0x1801, 2, 1}}));
  // The step down first (0x6071 = 0, 0x6040 = 0), then the PDOs one after the other (no
  // interleaving): RPDO1, TPDO1, TPDO2, then the timing objects.
  std::vector<int> block;  // -1 step down, 0 RPDO1, 1 TPDO1, 2 TPDO2, 3 anything after
  for (const auto& x : w) {
    const int b = x.index == 0x6071 || x.index == 0x6040   ? -1
                  : x.index == 0x1400 || x.index == 0x1600 ? 0
                  : x.index == 0x1800 || x.index == 0x1A00 ? 1
                  : x.index == 0x1801 || x.index == 0x1A01 ? 2
                                                           : 3;
    if (block.empty() || block.back() != b) block.push_back(b);
  }
  EXPECT_EQ(block, (std::vector<int>{-1, 0, 1, 2, 3}));
}

TEST(BootConfig, cycle_period_sync_counter_heartbeat_and_timeouts_come_from_the_configuration) {
  DaemonConfig cfg = config_with_axis(2);
  cfg.cycle.period_us = 2000;
  cfg.cycle.sync_counter_overflow = 20;
  cfg.canopen.heartbeat_period_ms = 50;
  cfg.canopen.boot_timeout_ms = 1234;
  cfg.canopen.sdo_timeout_ms = 77;
  const canopen::BootConfig bc = make_boot_config(cfg, cfg.axes[0]).sequence;
  EXPECT_EQ(bc.bootup_timeout_ns, 1234'000'000);
  EXPECT_EQ(bc.sdo.timeout_ns, 77'000'000);
  const auto w = writes(bc);
  std::vector<Write> timing;
  for (const auto& x : w)
    if (x.index == 0x1006 || x.index == 0x1019 || x.index == 0x1017 || x.index == 0x6060) timing.push_back(x);
  EXPECT_EQ(timing, (std::vector<Write>{{0x1006, 0, 0}, {0x1019, 0, 20}, {0x1006, 0, 2000}, {0x1017, 0, 50},
                                        {0x6060, 0, 10}}));
}

TEST(BootConfig, master_supervision_0x6007_and_0x1016_come_from_the_configuration) {
  DaemonConfig cfg = config_with_axis(2);
  cfg.canopen.master_node_id = 0x70;
  cfg.canopen.drive_consumer_ms = 450;
  cfg.canopen.abort_connection_option = 1;
  const auto w = writes(make_boot_config(cfg, cfg.axes[0]).sequence);
  std::vector<Write> sup;
  for (const auto& x : w)
    if (x.index == 0x6007 || x.index == 0x1016) sup.push_back(x);
  EXPECT_EQ(sup, (std::vector<Write>{{0x6007, 0, 1}, {0x1016, 1, 0x007001C2u}}));
  // No master heartbeat: nothing for the drive to supervise, nothing written.
  cfg.canopen.master_heartbeat_ms = 0;
  cfg.canopen.require_heartbeat_consumer = false;
  for (const auto& x : writes(make_boot_config(cfg, cfg.axes[0]).sequence)) {
    EXPECT_NE(x.index, 0x6007) << x;
    EXPECT_NE(x.index, 0x1016) << x;
  }
}

TEST(BootConfig, rated_torque_0x6076_is_checked_after_the_sequence_and_not_written) {
  const DaemonConfig cfg = config_with_axis(5);
  const AxisBootConfig b = make_boot_config(cfg, cfg.axes[0]);
  EXPECT_EQ(b.rated_torque_index, 0x6076);
  EXPECT_EQ(b.rated_torque_subindex, 0);
  EXPECT_DOUBLE_EQ(b.rated_torque_nm, 35.0);
  EXPECT_DOUBLE_EQ(rated_torque_nm_from_mnm(35000), 35.0);
  EXPECT_TRUE(rated_torque_matches(b, rated_torque_nm_from_mnm(35000)));
  EXPECT_TRUE(rated_torque_matches(b, rated_torque_nm_from_mnm(35030)));   // within 0.1 %
  EXPECT_FALSE(rated_torque_matches(b, rated_torque_nm_from_mnm(35040)));  // beyond
  EXPECT_FALSE(rated_torque_matches(b, rated_torque_nm_from_mnm(34960)));
  EXPECT_FALSE(rated_torque_matches(b, rated_torque_nm_from_mnm(0)));
  // 0x6076 is the drive's: start-up does not write it (0x6072: BootConfig.max_torque_*).
  for (const auto& x : writes(b.sequence)) EXPECT_NE(x.index, 0x6076) << x;
}

TEST(BootConfig, device_type_is_compared_whole_only_when_identity_device_type_is_given) {
  DaemonConfig cfg = config_with_axis(5);
  EXPECT_FALSE(make_boot_config(cfg, cfg.axes[0]).sequence.expected_device_type.has_value());
  cfg.axes[0].identity.device_type = 0x00060192u;
  EXPECT_EQ(make_boot_config(cfg, cfg.axes[0]).sequence.expected_device_type, 0x00060192u);
}

TEST(BootConfig, sdo_entries_are_written_in_order_after_the_mapping_before_the_cycle_period_naming_their_line) {
  DaemonConfig cfg = config_with_axis(4);
  cfg.file = "drive.yaml";
  cfg.axes.push_back(cfg.axes[0]);
  cfg.axes[1].node_id = 6;
  AxisConfig& ax = cfg.axes[1];
  ax.sdo.push_back({0x6076, 0, "u32", 4, 35000, 41});
  ax.sdo.push_back({0x2000, 3, "i16", 2, -2, 42});
  const canopen::BootConfig bc = make_boot_config(cfg, ax).sequence;
  ASSERT_EQ(bc.sdo_writes.size(), 2u);
  EXPECT_EQ(bc.sdo_writes[0].label, "axes[1].sdo[0] (drive.yaml:41)");
  EXPECT_EQ(bc.sdo_writes[1].label, "axes[1].sdo[1] (drive.yaml:42)");
  EXPECT_EQ(bc.sdo_writes[1].value, (std::vector<std::uint8_t>{0xFE, 0xFF}));
  const auto w = writes(bc);
  const auto at = [&](std::uint16_t i, std::uint8_t s) {
    for (std::size_t k = 0; k < w.size(); ++k)
      if (w[k].index == i && w[k].sub == s) return k;
    return w.size();
  };
  const std::size_t last_pdo = at(0x1800, 2), first = at(0x6076, 0), second = at(0x2000, 3),
                    period = at(0x1006, 0), mode = at(0x6060, 0);
  ASSERT_LT(second, w.size());
  EXPECT_EQ(w[first].value, 35000u);
  EXPECT_EQ(w[second].value, 0xFFFEu);
  EXPECT_LT(last_pdo, first);
  EXPECT_EQ(first + 1, second);
  EXPECT_LT(second, period);
  EXPECT_LT(period, mode);
}

TEST(BootConfig, max_torque_0x6072_interpolation_period_0x60c2_come_from_the_configuration) {
  DaemonConfig cfg = config_with_axis(5);
  cfg.axes[0].scaling.max_torque_permille = 2800;
  cfg.cycle.period_us = 2000;
  const auto w = writes(make_boot_config(cfg, cfg.axes[0]).sequence);
  std::vector<Write> got;
  for (const auto& x : w)
    if (x.index == 0x6072 || x.index == 0x60C2) got.push_back(x);
  EXPECT_EQ(got, (std::vector<Write>{{0x60C2, 1, 2}, {0x60C2, 2, 0xFD}, {0x6072, 0, 2800}}));
  cfg.cycle.period_us = 250;
  got.clear();
  for (const auto& x : writes(make_boot_config(cfg, cfg.axes[0]).sequence))
    if (x.index == 0x60C2) got.push_back(x);
  EXPECT_EQ(got, (std::vector<Write>{{0x60C2, 1, 250}, {0x60C2, 2, 0xFA}}));  // 250 x 10^-6 s
}

TEST(BootConfig, with_the_drives_eds_the_objects_it_lacks_are_left_out) {
  DaemonConfig cfg = config_with_axis(1);
  const auto has = [](const std::vector<Write>& w, std::uint16_t i, std::uint8_t s) {
    for (const auto& x : w)
      if (x.index == i && x.sub == s) return true;
    return false;
  };
  const auto plain = writes(make_boot_config(cfg, cfg.axes[0]).sequence);
  EXPECT_TRUE(has(plain, 0x1006, 0));
  EXPECT_TRUE(has(plain, 0x6072, 0));
  EXPECT_TRUE(has(plain, 0x1800, 5));
  const canopen::EdsFile eds = canopen::parse_eds_file(std::string(HDT_SOURCE_DIR) + "/tests/data/eds/epos4_cst.eds");
  const canopen::BootConfig bc = make_boot_config(cfg, cfg.axes[0], &eds).sequence;
  EXPECT_TRUE(bc.eds_known);
  const auto w = writes(bc);
  EXPECT_FALSE(has(w, 0x1006, 0));  // the EPOS4 has no 0x1006, no 0x6072, no TPDO event timer
  EXPECT_FALSE(has(w, 0x6072, 0));
  EXPECT_FALSE(has(w, 0x1800, 5));
  EXPECT_TRUE(has(w, 0x1800, 3));
  EXPECT_TRUE(has(w, 0x60C2, 1));
  canopen::BootSequence seq(bc);
  seq.start(0);
  bool logged = false;
  for (const auto& l : seq.log()) logged = logged || l == "0x1006:00 absent in " + cfg.axes[0].eds_file + ": not written";
  EXPECT_TRUE(logged);
}
