// Torque in the right units and process data chosen by configuration: the gear and the rated
// torque source (torque_scaling) in the 0x6071 scaling, the position source (side, size), the
// sensor source (size, sign, offset; TPDO2 when TPDO1 is full) and the tare, from the
// configuration text through the layout and the RT cycle on a virtual clock.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "daemon/ctl/control_server.h"
#include "daemon/hdtorqued/boot_config.h"
#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "daemon/config/daemon_config.h"
#include "daemon/config/tare_store.h"
#include "tests/support/cia402_statusword.h"
#include "tests/support/stepped_test_law.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

std::string shipped() {
  std::ifstream f(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued.yaml");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The shipped config with `from` (which must exist) replaced by `to`, in order.
std::string edited(const std::vector<std::pair<std::string, std::string>>& edits) {
  std::string s = shipped();
  for (const auto& [from, to] : edits) {
    const auto p = s.find(from);
    EXPECT_NE(p, std::string::npos) << "test bug: '" << from << "' not in config/hdtorqued.yaml";
    if (p != std::string::npos) s.replace(p, from.size(), to);
  }
  return s;
}

const std::string kLimits = "    limits:\n      rated_torque_nm: 35\n      max_torque_permille: 2800\n";

// A ConfigError naming key_path with `reason` in it.
void expect_error(const std::string& text, const std::string& key_path, const std::string& reason) {
  try {
    load_daemon_config_string(text, "bad.yaml");
    ADD_FAILURE() << "accepted a config that should fail at " << key_path;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key_path(), key_path) << e.what();
    EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << e.what();
  }
}

AxisConfig axis(std::uint8_t node = 1) {
  AxisConfig ax;
  ax.node_id = node;
  ax.scaling.sensor_nm_per_lsb = 0.01;
  ax.scaling.rated_torque_nm = 35.0;
  return ax;
}

can::CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  can::CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return f;
}

void put(can::CanFrame& f, std::size_t at, std::uint64_t v, std::size_t bytes) {
  for (std::size_t i = 0; i < bytes; ++i) f.data[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace

// ---- 1. gear and torque_scaling -------------------------------------------------------------------

TEST(TorqueScaling, target_torque_is_per_mille_of_motor_rated_times_gear_ratio_and_efficiency) {
  AxisConfig ax = axis();
  ax.scaling.rated_torque_nm = 0.5;  // motor side
  ax.scaling.gear_ratio = 100.0;
  ax.scaling.gear_efficiency = 0.8;  // 40 Nm at the output per 1000 per mille
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  EXPECT_DOUBLE_EQ(l.rated_output_nm, 40.0);
  EXPECT_EQ(target_torque_permille_from_rt(l, 10.0), 250);
  EXPECT_EQ(target_torque_permille_from_rt(l, -40.0), -1000);
  EXPECT_EQ(target_torque_permille_from_rt(l, 0.02), 1);     // one step = 0.04 Nm
  EXPECT_EQ(target_torque_permille_from_rt(l, 1e6), 32767);  // clamped to I16
  can::CanFrame r;
  pack_rpdo1_from_rt(l, 0x000F, 10.0, r);
  EXPECT_EQ(r.data[2] | (r.data[3] << 8), 250);
  // Gear 1/1: per mille of the configured rated torque, as before.
  ax.scaling.gear_ratio = 1.0;
  ax.scaling.gear_efficiency = 1.0;
  ax.scaling.rated_torque_nm = 35.0;
  EXPECT_EQ(target_torque_permille_from_rt(make_cst_pdo_layout(ax), 3.5), 100);
  // Unknown scale (rated torque still to be read from the drive): no torque at all.
  ax.scaling.rated_given = false;
  EXPECT_EQ(target_torque_permille_from_rt(make_cst_pdo_layout(ax), 3.5), 0);
}

TEST(TorqueScaling, gear_and_torque_scaling_keys_are_read_with_their_defaults) {
  const DaemonConfig d = load_daemon_config_string(shipped(), "ok.yaml");
  EXPECT_DOUBLE_EQ(d.axes[0].scaling.gear_ratio, 1.0);
  EXPECT_DOUBLE_EQ(d.axes[0].scaling.gear_efficiency, 1.0);
  EXPECT_EQ(d.axes[0].scaling.rated_from, AxisScaling::RatedFrom::object);
  EXPECT_EQ(d.axes[0].scaling.rated_object_index, 0x6076);
  EXPECT_DOUBLE_EQ(d.axes[0].scaling.rated_object_unit_nm, 1e-3);
  const DaemonConfig c = load_daemon_config_string(
      edited({{kLimits, "    limits:\n      max_torque_permille: 2800\n"
                        "    gear: {ratio: 100, efficiency: 0.7}\n"
                        "    torque_scaling:\n      rated_from: current\n      current_object: 0x203B:01\n"
                        "      torque_constant_nm_per_a: 0.12\n      max_step_nm: 0.1\n"}}),
      "ok.yaml");
  const AxisScaling& s = c.axes[0].scaling;
  EXPECT_DOUBLE_EQ(s.gear_ratio, 100.0);
  EXPECT_DOUBLE_EQ(s.gear_efficiency, 0.7);
  EXPECT_EQ(s.rated_from, AxisScaling::RatedFrom::current);
  EXPECT_EQ(s.rated_current_index, 0x203B);
  EXPECT_EQ(s.rated_current_subindex, 1);
  EXPECT_DOUBLE_EQ(s.rated_current_unit_a, 1e-3);
  EXPECT_DOUBLE_EQ(s.torque_constant_nm_per_a, 0.12);
  ASSERT_TRUE(s.max_step_nm.has_value());
  EXPECT_FALSE(s.rated_given);
  // Not known before the start-up: the layout sends no torque until the service sets it.
  EXPECT_DOUBLE_EQ(make_cst_pdo_layout(c.axes[0]).rated_output_nm, 0.0);
}

TEST(TorqueScaling, mistakes_in_gear_and_torque_scaling_are_refused_naming_the_key) {
  expect_error(edited({{kLimits, kLimits + "    gear: {ratio: 0}\n"}}), "axes[0].gear.ratio", "");
  expect_error(edited({{kLimits, kLimits + "    gear: {ratio: 50, efficiency: 1.2}\n"}}), "axes[0].gear.efficiency", "");
  expect_error(edited({{kLimits, "    limits:\n      max_torque_permille: 2800\n"
                                 "    torque_scaling: {rated_from: current, current_object: 0x203B:01}\n"}}),
               "axes[0].torque_scaling.torque_constant_nm_per_a", "");
  expect_error(edited({{kLimits, "    limits:\n      max_torque_permille: 2800\n"
                                 "    torque_scaling: {rated_from: config}\n"}}),
               "axes[0].limits.rated_torque_nm", "rated_from is config");
  expect_error(edited({{kLimits, kLimits + "    torque_scaling: {rated_from: current, current_object: 0x203B:01, "
                                           "torque_constant_nm_per_a: 0.1}\n"}}),
               "axes[0].limits.rated_torque_nm", "remove this key");
  expect_error(edited({{kLimits, kLimits + "    torque_scaling: {object: 6076}\n"}}), "axes[0].torque_scaling.object",
               "is not an object");
  expect_error(edited({{kLimits, kLimits + "    torque_scaling: {rated_from: config, unit: uNm}\n"}}),
               "axes[0].torque_scaling.unit", "only with rated_from: object");
  // One step 35 Nm x 50 x 0.9 / 1000 = 1.575 Nm at the output, coarser than 0.5 Nm: both named.
  expect_error(edited({{kLimits, kLimits + "    gear: {ratio: 50, efficiency: 0.9}\n"
                                           "    torque_scaling: {max_step_nm: 0.5}\n"}}),
               "axes[0].limits.rated_torque_nm", "one 0x6071 step is 1.575 Nm at the output");
  // The torque limit at the output: 0.02 Nm x 2800 / 1000 x gear 1 = 0.056 Nm < 98 Nm.
  expect_error(edited({{"rated_torque_nm: 35", "rated_torque_nm: 0.02"}}), "axes[0].controller.torque_limit_nm",
               "exceeds the drive's max torque at the output");
  // ... and 0.8 Nm through a 50:1 gear is enough for 100 Nm (0.8 x 50 x 2800 / 1000 = 112 Nm).
  EXPECT_NO_THROW(load_daemon_config_string(
      edited({{"rated_torque_nm: 35", "rated_torque_nm: 0.8"}, {"torque_limit_nm: 98", "torque_limit_nm: 100"},
              {kLimits.substr(0, 12), "    gear: {ratio: 50}\n" + kLimits.substr(0, 12)}}),
      "ok.yaml"));
}

TEST(TorqueScaling, rated_torque_comes_from_the_object_the_current_times_kt_or_the_configuration) {
  // object (default): 0x6076:00 in mNm, compared with limits.rated_torque_nm.
  AxisConfig ax = axis();
  ax.scaling.torque_limit_nm = 1.0;
  DaemonConfig cfg;
  AxisBootConfig b = make_boot_config(cfg, ax);
  EXPECT_TRUE(b.upload_rated);
  EXPECT_EQ(b.rated_torque_index, 0x6076);
  std::string why;
  EXPECT_DOUBLE_EQ(rated_torque_from_upload(b, ax, 35000, why), 35.0);
  EXPECT_EQ(why, "");
  rated_torque_from_upload(b, ax, 30000, why);
  EXPECT_NE(why.find("differs from limits.rated_torque_nm"), std::string::npos) << why;
  // A drive whose rated torque is 0 (EPOS4 by default) is refused, saying how to set it.
  rated_torque_from_upload(b, ax, 0, why);
  EXPECT_NE(why.find("0x6076:00 is 0"), std::string::npos) << why;
  EXPECT_NE(why.find("sdo:"), std::string::npos) << why;
  // Another object in uNm, nothing configured to compare with.
  ax.scaling.rated_given = false;
  ax.scaling.rated_object_index = 0x2110;
  ax.scaling.rated_object_subindex = 3;
  ax.scaling.rated_object_unit_nm = 1e-6;
  b = make_boot_config(cfg, ax);
  EXPECT_EQ(b.rated_torque_index, 0x2110);
  EXPECT_EQ(b.rated_torque_subindex, 3);
  EXPECT_DOUBLE_EQ(rated_torque_from_upload(b, ax, 1'500'000, why), 1.5);
  EXPECT_EQ(why, "") << why;
  // current: 0x203B:01 in mA x kt (Nanotec C5-E: 0x6071 is per mille of the rated current).
  ax.scaling.rated_from = AxisScaling::RatedFrom::current;
  ax.scaling.rated_current_index = 0x203B;
  ax.scaling.rated_current_subindex = 1;
  ax.scaling.torque_constant_nm_per_a = 0.1;
  ax.scaling.gear_ratio = 100.0;
  ax.scaling.torque_limit_nm = 30.0;
  b = make_boot_config(cfg, ax);
  EXPECT_EQ(b.rated_torque_index, 0x203B);
  EXPECT_EQ(b.rated_torque_subindex, 1);
  EXPECT_NEAR(rated_torque_from_upload(b, ax, 3000, why), 0.3, 1e-12);  // 3 A x 0.1 Nm/A
  EXPECT_EQ(why, "") << why;  // 0.3 Nm x 100 x max 1000 per mille = 30 Nm at the output
  // A rated current too small for the torque limit at the output is refused after the upload.
  rated_torque_from_upload(b, ax, 2000, why);
  EXPECT_NE(why.find("exceeds the drive's max torque at the output"), std::string::npos) << why;
  EXPECT_NE(why.find("rated current 0x203B:01"), std::string::npos) << why;
  // config: nothing uploaded.
  ax.scaling.rated_from = AxisScaling::RatedFrom::config;
  EXPECT_FALSE(make_boot_config(cfg, ax).upload_rated);
}

// ---- 2./3. position and sensor sources ------------------------------------------------------------

TEST(PdoSources, a_32_bit_sensor_with_a_32_bit_position_moves_to_tpdo2_beside_the_sample_counter) {
  AxisConfig ax = axis(3);
  ax.pdo.torque_sensor_bits = 32;
  ax.pdo.torque_sensor_signed = false;
  ax.scaling.sensor_nm_per_lsb = 0.001;
  ax.scaling.sensor_offset_nm = -2.0;
  CstPdoLayout l = make_cst_pdo_layout(ax);
  EXPECT_EQ(l.tpdo1.frame_length(), 6);  // statusword + position
  ASSERT_TRUE(l.has_tpdo2());
  EXPECT_FALSE(l.has_sample_counter());
  EXPECT_EQ(l.tpdo2_cob, 0x283u);
  EXPECT_EQ(l.tpdo2.frame_length(), 4);
  EXPECT_EQ(l.tpdo2.entries[0].index, 0x2001);
  EXPECT_EQ(l.tpdo2.entries[0].bits, 32);
  can::CanFrame t1 = frame(0x183, {0x27, 0x06, 0, 0, 0, 0});
  put(t1, 2, static_cast<std::uint32_t>(-5), 4);
  can::CanFrame t2 = frame(0x283, {0, 0, 0, 0});
  put(t2, 0, 3'000'000'000u, 4);  // unsigned: 3e9 x 0.001 - 2 = 2999998 Nm
  Tpdo1Sample s;
  EXPECT_FALSE(decode_sample_from_rt(l, t1, nullptr, s));  // the sensor is missing
  ASSERT_TRUE(decode_sample_from_rt(l, t1, &t2, s));
  EXPECT_EQ(s.statusword, 0x0627);
  EXPECT_EQ(s.position_counts, -5);
  EXPECT_NEAR(s.sensor_torque_nm, 2999998.0, 1e-6);
  // With a sample counter: counter first, then the sensor; the config counts the TPDO2 frame.
  ax.pdo.sample_counter_index = 0x2111;
  l = make_cst_pdo_layout(ax);
  EXPECT_TRUE(l.has_sample_counter());
  EXPECT_EQ(l.tpdo2.frame_length(), 5);
  EXPECT_EQ(l.tpdo2.entries[0].index, 0x2111);
  EXPECT_EQ(l.tpdo2.entries[1].index, 0x2001);
  can::CanFrame t2c = frame(0x283, {7, 0, 0, 0, 0});
  put(t2c, 1, 1000, 4);
  std::uint8_t counter = 0;
  ASSERT_TRUE(decode_tpdo2_from_rt(l, t2c, counter));
  EXPECT_EQ(counter, 7);
  ASSERT_TRUE(decode_sample_from_rt(l, t1, &t2c, s));
  EXPECT_NEAR(s.sensor_torque_nm, -1.0, 1e-12);
  // 16-bit sensor and position fit TPDO1 with 0x6077 (16 + 16 + 16 + 16 bits).
  AxisConfig small = axis(3);
  small.pdo.position_bits = 16;
  small.pdo.torque_actual = true;
  l = make_cst_pdo_layout(small);
  EXPECT_FALSE(l.has_tpdo2());
  EXPECT_EQ(l.tpdo1.frame_length(), 8);
  EXPECT_EQ(l.tpdo1.entries[3].index, 0x6077);
  // 32-bit position + 16-bit sensor + 0x6077: 0x6077 goes to TPDO2.
  small.pdo.position_bits = 32;
  l = make_cst_pdo_layout(small);
  ASSERT_TRUE(l.has_tpdo2());
  EXPECT_EQ(l.tpdo2.entries[0].index, 0x6077);
}

TEST(PdoSources, torque_actual_0x6077_is_decoded_in_output_nm_through_the_gear) {
  AxisConfig ax = axis();
  ax.pdo.position_bits = 16;
  ax.pdo.torque_actual = true;
  ax.scaling.rated_torque_nm = 2.0;  // motor
  ax.scaling.gear_ratio = 50.0;      // 100 Nm at the output per 1000 per mille
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  can::CanFrame t1 = frame(0x181, {0x27, 0x06, 0, 0, 0, 0, 0, 0});
  put(t1, 6, static_cast<std::uint16_t>(-250), 2);  // -250 per mille
  Tpdo1Sample s;
  ASSERT_TRUE(decode_tpdo1_from_rt(l, t1, s));
  EXPECT_NEAR(s.torque_actual_nm, -25.0, 1e-12);
}

TEST(PdoSources, unsigned_16_bit_sensor_in_mv_gets_its_scale_and_offset) {
  AxisConfig ax = axis();
  ax.pdo.torque_sensor_signed = false;
  ax.scaling.sensor_nm_per_lsb = 0.004;   // Nm per mV
  ax.scaling.sensor_offset_nm = -20.0;    // 5000 mV = 0 Nm
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  can::CanFrame t1 = frame(0x181, {0x27, 0x06, 0, 0, 0, 0, 0, 0});
  put(t1, 2, 40000, 2);  // 40000 mV unsigned (as signed it would be -25536)
  Tpdo1Sample s;
  ASSERT_TRUE(decode_tpdo1_from_rt(l, t1, s));
  EXPECT_NEAR(s.sensor_torque_nm, 40000 * 0.004 - 20.0, 1e-9);
}

TEST(PdoSources, position_and_sensor_keys_are_read_and_tpdo2_counts_in_cob_ids_and_bus_load) {
  const DaemonConfig base = load_daemon_config_string(shipped(), "ok.yaml");
  const DaemonConfig c = load_daemon_config_string(
      edited({{"      torque_sensor_subindex: 0\n",
               "      torque_sensor_subindex: 0\n      torque_sensor_bits: 32\n      torque_sensor_signed: false\n"
               "      position_index: 0x6063\n      position_bits: 32\n      position_side: output\n"},
              {"      torque_nm_per_lsb: 0.01\n", "      torque_nm_per_lsb: 0.01\n      offset_nm: -1.5\n"}}),
      "ok.yaml");
  const AxisConfig& a = c.axes[0];
  EXPECT_EQ(a.pdo.torque_sensor_bits, 32);
  EXPECT_FALSE(a.pdo.torque_sensor_signed);
  EXPECT_EQ(a.pdo.position_index, 0x6063);
  EXPECT_EQ(a.pdo.position_side, AxisPdoConfig::Side::output);
  EXPECT_DOUBLE_EQ(a.scaling.sensor_offset_nm, -1.5);
  EXPECT_TRUE(a.uses_tpdo2());
  // TPDO1 6 B + TPDO2 4 B instead of TPDO1 8 B: 115 + 95 - 135 = 75 more worst-case bits per 1 ms at 1 Mbit/s.
  EXPECT_NEAR(bus_load_percent(c) - bus_load_percent(base), 100.0 * (115 + 95 - 135) / 1000.0, 1e-9);
  expect_error(edited({{"      torque_sensor_subindex: 0\n", "      torque_sensor_subindex: 0\n      torque_sensor_bits: 24\n"}}),
               "axes[0].pdo.torque_sensor_bits", "16 or 32");
  expect_error(edited({{"      torque_sensor_subindex: 0\n", "      torque_sensor_subindex: 0\n      position_side: load\n"}}),
               "axes[0].pdo.position_side", "");
  // The TPDO2 that carries the sensor takes 0x280 + node: an axis whose RPDO sits there collides.
  expect_error(edited({{"      torque_sensor_subindex: 0\n",
                        "      torque_sensor_subindex: 0\n      torque_sensor_bits: 32\n      rpdo_cob_id: 0x281\n"}}),
               "axes[0].pdo", "0x281 is already used");
  // The estimator's modulo is for a 32-bit motor-side position only.
  expect_error(edited({{"      torque_sensor_subindex: 0\n", "      torque_sensor_subindex: 0\n      position_bits: 16\n"},
                       {"estimator: {counts_per_rev: 6000,", "estimator: {counts_per_rev: 6000, modulo_counts: 6000,"}}),
               "axes[0].controller.estimator", "modulo_counts");
}

namespace {

// A CiA 402 drive on a virtual clock answering each SYNC with TPDO1 = statusword, position (bits
// wide) and, in TPDO2 (0x280 + node), a 32-bit sensor; or TPDO1 = statusword, 16-bit sensor,
// position. It applies the last RPDO1.
struct Drive {
  std::uint8_t node = 1;
  std::uint16_t sw = 0x0240;
  bool sensor_in_tpdo2 = false;
  unsigned position_bits = 32;
  std::int64_t position = 0;   // counts of the side that the drive reports
  std::int32_t sensor = 0;     // raw
  bool drop_tpdo2 = false;
  std::int16_t target = 0;

  std::vector<can::CanFrame> on_sync() const {
    std::vector<can::CanFrame> out;
    can::CanFrame t1;
    t1.id = 0x180u + node;
    put(t1, 0, sw, 2);
    std::size_t at = 2;
    if (!sensor_in_tpdo2) {
      put(t1, at, static_cast<std::uint16_t>(sensor), 2);
      at += 2;
    }
    put(t1, at, static_cast<std::uint64_t>(position), position_bits / 8);
    t1.len = static_cast<std::uint8_t>(at + position_bits / 8);
    out.push_back(t1);
    if (sensor_in_tpdo2 && !drop_tpdo2) {
      can::CanFrame t2;
      t2.id = 0x280u + node;
      t2.len = 4;
      put(t2, 0, static_cast<std::uint32_t>(sensor), 4);
      out.push_back(t2);
    }
    return out;
  }
};

class Io : public CycleIo {
 public:
  std::int64_t t = 1'000'000'000;
  Drive* drive = nullptr;
  std::deque<can::CanFrame> rx;
  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override { if (d > t) t = d; }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    if (f.id == 0x080)
      for (const auto& x : drive->on_sync()) rx.push_back(x);
    if (f.id == 0x200u + drive->node) {
      bool fault = false;
      drive->sw = test::cia402_statusword_after(drive->sw, static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)), fault);
      drive->target = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8));
    }
    return true;
  }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    if (rx.empty()) {
      if (deadline > t) t = deadline;
      return false;
    }
    f = rx.front();
    rx.pop_front();
    t += 100'000;
    return true;
  }
};

class RecordingLaw : public SteppedTestLaw {
 public:
  double u = 5.0;
  std::vector<LawInput> inputs;
  LawOutput step_from_rt(const LawInput& in) noexcept override {
    inputs.push_back(in);
    LawOutput o;
    o.u_nm = u;
    return o;
  }
  void reset_from_rt() noexcept override {}
  void command_from_rt(const LawCommand&) noexcept override {}
  int harmonics(int*, double*, double*, int) const noexcept override { return 0; }
};

struct Rig {
  explicit Rig(const AxisConfig& ax) {
    cfg.cycle.period_us = 1000;
    cfg.cycle.tpdo_deadline_us = 700;
    cfg.cycle.max_missed_tpdos = 3;
    cfg.canopen.master_heartbeat_ms = 0;
    cfg.axes.push_back(ax);
    drive.node = ax.node_id;
    drive.sensor_in_tpdo2 = ax.sensor_in_tpdo2();
    drive.position_bits = ax.pdo.position_bits;
    io.drive = &drive;
    auto l = std::make_unique<RecordingLaw>();
    law = l.get();
    std::vector<std::unique_ptr<AxisLaw>> laws;
    laws.push_back(std::move(l));
    cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(cfg), std::move(laws), io, ring, stats);
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) {
      io.sleep_until_ns(next);
      cycle->cycle_from_rt(next, io.now_ns());
      next += 1'000'000;
    }
  }
  std::vector<TelemetrySample> telemetry() {
    std::vector<TelemetrySample> v;
    TelemetrySample s;
    while (ring.try_pop(s)) v.push_back(s);
    return v;
  }
  DaemonConfig cfg;
  Drive drive;
  Io io;
  RecordingLaw* law = nullptr;
  TelemetryRing ring;
  CycleStats stats;
  std::unique_ptr<BusCycle> cycle;
  std::int64_t next = 2'000'000'000;
};

}  // namespace

TEST(PdoSources, an_output_side_16_bit_position_reaches_the_law_as_unwrapped_motor_counts) {
  AxisConfig ax = axis();
  ax.pdo.position_bits = 16;
  ax.pdo.position_side = AxisPdoConfig::Side::output;
  ax.scaling.gear_ratio = 50.0;
  ax.scaling.counts_per_rev = 4096.0;  // per output revolution
  ax.scaling.torque_limit_nm = 50.0;
  Rig r(ax);
  r.cycle->axis(0).request = AxisRequest::run;
  // The output turns 300 counts per cycle through the 16-bit wrap (32767 -> -32768).
  std::vector<std::int64_t> out_counts;
  std::int64_t p = 32000;
  for (int k = 0; k < 12; ++k) {
    r.drive.position = static_cast<std::int16_t>(static_cast<std::uint16_t>(p));
    out_counts.push_back(p);
    r.run(1);
    p += 300;
  }
  ASSERT_GE(r.law->inputs.size(), 6u);
  // Every step: 300 output counts = 15000 motor counts, also across the wrap.
  for (std::size_t i = 1; i < r.law->inputs.size(); ++i)
    EXPECT_EQ(r.law->inputs[i].counts - r.law->inputs[i - 1].counts, 15000) << "step " << i;
  const auto tel = r.telemetry();
  ASSERT_FALSE(tel.empty());
  // The motor angle: output counts x ratio x 2 pi / counts_per_rev.
  EXPECT_NEAR(tel.back().theta_m_rad, static_cast<double>(out_counts.back()) * 50.0 * 2.0 * M_PI / 4096.0, 1e-6);
  EXPECT_EQ(r.stats.missed_tpdos.load(), 0u);
}

TEST(PdoSources, a_sample_needs_every_tpdo_of_the_axis_a_missing_tpdo2_is_a_missed_sample) {
  AxisConfig ax = axis();
  ax.pdo.torque_sensor_bits = 32;
  ax.scaling.sensor_nm_per_lsb = 0.001;
  ax.scaling.torque_limit_nm = 50.0;
  Rig r(ax);
  r.cycle->axis(0).request = AxisRequest::run;
  r.drive.sensor = 1234;  // 1.234 Nm, only in TPDO2
  r.run(8);
  ASSERT_FALSE(r.law->inputs.empty());
  EXPECT_NEAR(r.law->inputs.back().y_nm, 1.234, 1e-12);
  EXPECT_EQ(r.stats.missed_tpdos.load(), 0u);
  const std::size_t steps = r.law->inputs.size();
  r.drive.drop_tpdo2 = true;  // TPDO1 alone: no sample
  r.run(2);
  EXPECT_EQ(r.stats.missed_tpdos.load(), 2u);
  EXPECT_EQ(r.law->inputs.size(), steps);
  r.drive.drop_tpdo2 = false;
  r.drive.sensor = -500;
  r.run(2);
  EXPECT_EQ(r.stats.missed_tpdos.load(), 2u);
  EXPECT_NEAR(r.law->inputs.back().y_nm, -0.5, 1e-12);
  ASSERT_EQ(r.law->inputs.size(), steps + 2);
  EXPECT_EQ(r.law->inputs[steps].elapsed_cycles, 3u);  // two cycles without a sample before it
}

TEST(Tare, the_loop_holds_zero_torque_averages_the_sensor_after_settling_and_applies_the_tare) {
  AxisConfig ax = axis();
  ax.scaling.torque_limit_nm = 50.0;
  ax.scaling.rated_torque_nm = 100.0;
  ax.scaling.sensor_offset_nm = 0.5;
  Rig r(ax);
  AxisShared& sh = r.cycle->axis(0);
  sh.request = AxisRequest::run;
  r.drive.sensor = 100;  // 1 Nm raw + 0.5 Nm offset
  r.run(6);
  ASSERT_TRUE(sh.controlling.load());
  EXPECT_EQ(r.drive.target, 50);  // 5 Nm of 100 Nm
  const std::size_t steps = r.law->inputs.size();
  sh.tare_cycles.store(10);
  r.run(1);
  EXPECT_FALSE(sh.controlling.load());
  EXPECT_EQ(r.drive.target, 0);  // torque 0 during the tare
  r.run(BusCycle::kTareSettleCycles + 9);
  EXPECT_EQ(sh.tare_cycles.load(), 0u);
  EXPECT_FALSE(sh.tare_disturbed.load());
  EXPECT_EQ(sh.tare_samples.load(), 10u);
  EXPECT_NEAR(sh.tare_sum_nm.load() / 10.0, 1.5, 1e-12);
  EXPECT_EQ(r.law->inputs.size(), steps);  // the law was not stepped meanwhile
  sh.tare_nm.store(1.5);
  r.run(2);
  EXPECT_TRUE(sh.controlling.load());
  EXPECT_NEAR(r.law->inputs.back().y_nm, 0.0, 1e-12);  // raw 1 Nm + 0.5 offset - 1.5 tare
  // The axis moving during the tare disturbs it (and ends it).
  sh.tare_max_travel_rad.store(0.01);
  sh.tare_cycles.store(50);
  r.run(3);
  r.drive.position += 100;  // 0.1 rad at 6000 counts per revolution
  r.run(2);
  EXPECT_EQ(sh.tare_cycles.load(), 0u);
  EXPECT_TRUE(sh.tare_disturbed.load());
}

// ---- 4. the tare's file and command ---------------------------------------------------------------

TEST(Tare, the_offset_file_is_written_whole_read_back_and_a_bad_one_is_an_error_naming_the_file) {
  const std::string dir = std::filesystem::temp_directory_path() / ("hdt-tare-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = tare_file_path(dir, "can1", "joint2");
  EXPECT_EQ(path, dir + "/can1.joint2.tare");
  EXPECT_FALSE(read_tare_non_rt(path).found);  // no file: no tare
  ASSERT_EQ(write_tare_non_rt(path, -0.123456789), "");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  TareFile t = read_tare_non_rt(path);
  EXPECT_TRUE(t.found);
  EXPECT_EQ(t.error, "");
  EXPECT_NEAR(t.tare_nm, -0.123456789, 1e-12);
  ASSERT_EQ(write_tare_non_rt(path, 2.5), "");  // replaced
  EXPECT_NEAR(read_tare_non_rt(path).tare_nm, 2.5, 1e-12);
  {
    std::ofstream f(path);
    f << "# hand-edited\ntare_nm: lots\n";
  }
  t = read_tare_non_rt(path);
  EXPECT_TRUE(t.found);
  EXPECT_NE(t.error.find(path + ":2"), std::string::npos) << t.error;
  EXPECT_NE(t.error.find("tare_nm"), std::string::npos) << t.error;
  {
    std::ofstream f(path);
    f << "tare_nm: 1\noffset: 2\n";
  }
  EXPECT_NE(read_tare_non_rt(path).error.find("offset"), std::string::npos);
  // A folder that cannot be written: the reason names the file, nothing is left behind.
  const std::string err = write_tare_non_rt(dir + "/missing/x.tare", 1.0);
  EXPECT_NE(err.find(dir + "/missing/x.tare"), std::string::npos) << err;
  EXPECT_NE(write_tare_non_rt(path, std::nan("")), "");
  std::filesystem::remove_all(dir);
  // state_directory: absolute, or the default.
  EXPECT_EQ(load_daemon_config_string("state_directory: /srv/hdt\n" + shipped(), "ok.yaml").state_directory, "/srv/hdt");
  expect_error("state_directory: rel/dir\n" + shipped(), "state_directory", "not an absolute directory path");
}

TEST(Tare, the_tare_request_takes_an_axis_and_a_sample_count_in_range) {
  auto r = ctl::parse_request("tare axis=1 cycles=200");
  ASSERT_TRUE(std::holds_alternative<ctl::Request>(r));
  const auto* c = std::get_if<ctl::TareCommand>(&std::get<ctl::Request>(r));
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->axis, 1);
  EXPECT_EQ(c->cycles, 200);
  r = ctl::parse_request("tare");
  ASSERT_TRUE(std::holds_alternative<ctl::Request>(r));
  EXPECT_FALSE(std::get<ctl::TareCommand>(std::get<ctl::Request>(r)).axis.has_value());
  EXPECT_EQ(std::get<ctl::TareCommand>(std::get<ctl::Request>(r)).cycles, 500);
  r = ctl::parse_request("tare cycles=5");
  ASSERT_TRUE(std::holds_alternative<ctl::ParseError>(r));
  EXPECT_EQ(std::get<ctl::ParseError>(r).kind, ctl::ErrorKind::range);
  r = ctl::parse_request("tare now");
  ASSERT_TRUE(std::holds_alternative<ctl::ParseError>(r));
  EXPECT_EQ(std::get<ctl::ParseError>(r).kind, ctl::ErrorKind::malformed);
}
