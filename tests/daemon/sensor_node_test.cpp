// The torque sensor on its own CiA 404 node (axes[].sensor_node): its configuration and the errors
// that name the key, the process data layout and the RT filter's list, the cycle's pairing of the
// drive's TPDO with the sensor node's (either order; a missing sensor TPDO is a missed sample), the
// supervisor's sensor fault, and the sensor node's boot, request for request against hd-vdrive's
// amplifier (vcan_sim/vdrive/sensor_node.h) and the listing in docs/drives.md.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <deque>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/hdtorqued/axis_supervisor.h"
#include "daemon/hdtorqued/boot_config.h"
#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "daemon/config/daemon_config.h"
#include "drivers/canopen/boot.h"
#include "vcan_sim/vdrive/sensor_node.h"
#include "tests/support/stepped_test_law.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

std::string slurp(const std::string& rel) {
  std::ifstream f(std::string(HDT_SOURCE_DIR) + "/" + rel);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void replace_once(std::string& s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  ASSERT_NE(p, std::string::npos) << "test bug: '" << from << "' not found";
  s.replace(p, from.size(), to);
}

const std::string kDriveSensor = "    pdo:\n      torque_sensor_index: 0x2110\n      torque_sensor_subindex: 0\n";
const std::string kSensors = "    sensors:\n      torque_nm_per_lsb: 0.01\n";

// config/hdtorqued.yaml with the sensor on node 5 (`node` is the sensor_node block's body).
std::string with_sensor_node(const std::string& node = "      node_id: 5\n      scale_nm_per_count: 0.0001\n") {
  std::string s = slurp("config/hdtorqued.yaml");
  replace_once(s, kDriveSensor, "    sensor_node:\n" + node + "    pdo:\n");
  replace_once(s, kSensors, "");
  return s;
}

int line_of(const std::string& text, const std::string& needle) {
  const auto p = text.find(needle);
  if (p == std::string::npos) return -1;
  int line = 1;
  for (std::size_t i = 0; i < p; ++i) line += text[i] == '\n';
  return line;
}

void expect_error(const std::string& text, const std::string& needle, const std::string& key, const std::string& why) {
  try {
    load_daemon_config_string(text, "bad.yaml");
    ADD_FAILURE() << "accepted; expected an error at " << key;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key_path(), key) << e.what();
    EXPECT_EQ(e.line(), line_of(text, needle)) << e.what();
    EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(SensorNodeConfig, defaults_map_the_32_bit_ai_process_value_on_tpdo1_of_the_node_and_keep_it_off_the_drive) {
  const DaemonConfig c = load_daemon_config_string(with_sensor_node(), "s.yaml");
  const AxisConfig& ax = c.axes[0];
  ASSERT_TRUE(ax.sensor_node);
  EXPECT_EQ(ax.sensor_node->index, 0x9130);
  EXPECT_EQ(ax.sensor_node->subindex, 1);
  EXPECT_EQ(ax.sensor_node->bits, 32);
  EXPECT_EQ(ax.sensor_node->tpdo_cob(), 0x185u);
  EXPECT_EQ(ax.sensor_node->heartbeat_consumer_ms, c.canopen.heartbeat_timeout_ms);
  EXPECT_DOUBLE_EQ(ax.scaling.sensor_nm_per_lsb, 1e-4);
  const CstPdoLayout l = make_cst_pdo_layout(ax);
  ASSERT_EQ(l.tpdo1.count, 2u) << "statusword + position: no sensor in the drive's TPDO1";
  EXPECT_EQ(l.tpdo1.entries[1].index, 0x6064);
  EXPECT_FALSE(l.has_tpdo2());
  ASSERT_TRUE(l.has_sensor_node());
  EXPECT_EQ(l.sensor_tpdo.entries[0].index, 0x9130);
  EXPECT_EQ(l.sensor_tpdo.entries[0].bits, 32);
  EXPECT_EQ(l.received_cob_ids(), (std::vector<std::uint32_t>{0x181, 0x185}));
  // 16 bits: the INTEGER16 value 0x7130:01; a mV pair gives the scale.
  const DaemonConfig c16 = load_daemon_config_string(
      with_sensor_node("      node_id: 9\n      bits: 16\n      mv_per_count: 1\n      mv_per_nm: 50\n"
                       "      offset_nm: -2\n      tpdo_cob_id: 0x1A9\n"),
      "s.yaml");
  EXPECT_EQ(c16.axes[0].sensor_node->index, 0x7130);
  EXPECT_DOUBLE_EQ(c16.axes[0].scaling.sensor_nm_per_lsb, 0.02);
  EXPECT_DOUBLE_EQ(c16.axes[0].scaling.sensor_offset_nm, -2.0);
  EXPECT_EQ(make_cst_pdo_layout(c16.axes[0]).received_cob_ids(), (std::vector<std::uint32_t>{0x181, 0x1A9}));
}

TEST(SensorNodeConfig, mistakes_are_refused_naming_file_line_and_key) {
  // Two sensor sources.
  {
    std::string s = slurp("config/hdtorqued.yaml");
    replace_once(s, kDriveSensor, "    sensor_node: {node_id: 5, scale_nm_per_count: 0.0001}\n" + kDriveSensor);
    replace_once(s, kSensors, "");
    expect_error(s, "torque_sensor_index:", "axes[0].pdo.torque_sensor_index", "the torque sensor is axes[].sensor_node");
  }
  {
    std::string s = slurp("config/hdtorqued.yaml");
    replace_once(s, kDriveSensor, "    sensor_node: {node_id: 5, scale_nm_per_count: 0.0001}\n    pdo:\n");
    expect_error(s, "torque_nm_per_lsb:", "axes[0].sensors.torque_nm_per_lsb", "sensor_node.scale_nm_per_count");
  }
  {
    const std::string s = with_sensor_node("      node_id: 1\n      scale_nm_per_count: 0.0001\n");
    expect_error(s, "node_id: 1\n      scale", "axes[0].sensor_node.node_id", "is the drive's");
  }
  {
    const std::string s = with_sensor_node("      node_id: 5\n      object: 0x6130:01\n      scale_nm_per_count: 0.0001\n");
    expect_error(s, "object: 0x6130", "axes[0].sensor_node.object", "REAL32");
  }
  {
    const std::string s = with_sensor_node("      node_id: 5\n      bits: 24\n      scale_nm_per_count: 0.0001\n");
    expect_error(s, "bits: 24", "axes[0].sensor_node.bits", "16 or 32");
  }
  {
    const std::string s = with_sensor_node("      node_id: 5\n");
    expect_error(s, "      node_id: 5\n", "axes[0].sensor_node", "scale is missing");
  }
  {
    const std::string s = with_sensor_node("      node_id: 5\n      scale_nm_per_count: 0.0001\n      mv_per_nm: 2\n");
    expect_error(s, "scale_nm_per_count: 0.0001\n      mv", "axes[0].sensor_node.scale_nm_per_count", "not both");
  }
  {
    const std::string s = with_sensor_node("      node_id: 5\n      scale_nm_per_count: 0.0001\n      heartbeat_consumer_ms: 50\n");
    expect_error(s, "heartbeat_consumer_ms: 50", "axes[0].sensor_node.heartbeat_consumer_ms", "must be longer");
  }
  {
    const std::string s = with_sensor_node("      node_id: 5\n      scale_nm_per_count: 0.0001\n      tpdo_cob_id: 0x201\n");
    expect_error(s, "    pdo:\n      sample_counter_index", "axes[0].pdo", "0x201 is already used");
  }
}

// ---- the cycle ---------------------------------------------------------------------------------

namespace {

// The drive (TPDO1 0x181: statusword, position) and the amplifier (0x185: I32 counts) answering
// every SYNC; the amplifier's TPDO before or after the drive's, or not at all.
class PairIo : public CycleIo {
 public:
  std::int64_t t = 1'000'000'000;
  std::deque<can::CanFrame> rx;
  std::uint16_t sw = 0x0240;
  std::int32_t sensor_counts = 12345;  // 1.2345 Nm at 0.1 mNm per count
  bool sensor_first = false, sensor_silent = false;
  std::int16_t last_torque = 0;
  std::uint16_t last_cw = 0;
  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override { if (d > t) t = d; }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    if (f.id == 0x080) {
      can::CanFrame d;
      d.id = 0x181;
      d.len = 6;
      d.data[0] = static_cast<std::uint8_t>(sw);
      d.data[1] = static_cast<std::uint8_t>(sw >> 8);
      can::CanFrame s;
      s.id = 0x185;
      s.len = 4;
      for (unsigned i = 0; i < 4; ++i) s.data[i] = static_cast<std::uint8_t>(static_cast<std::uint32_t>(sensor_counts) >> (8 * i));
      if (!sensor_silent && sensor_first) rx.push_back(s);
      rx.push_back(d);
      if (!sensor_silent && !sensor_first) rx.push_back(s);
    } else if (f.id == 0x201) {
      last_cw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
      last_torque = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8));
      // CiA 402 as far as the test needs it: shutdown, switch on, enable operation.
      if (last_cw == 0x0006) sw = 0x0221;
      else if (last_cw == 0x0007) sw = 0x0223;
      else if (last_cw == 0x000F) sw = 0x0227;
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
    t += 50'000;
    return true;
  }
};

class Law : public SteppedTestLaw {
 public:
  std::vector<double> y;
  LawOutput step_from_rt(const LawInput& in) noexcept override {
    y.push_back(in.y_nm);
    LawOutput o;
    o.u_nm = 5.0;
    return o;
  }
  void reset_from_rt() noexcept override {}
  void command_from_rt(const LawCommand&) noexcept override {}
  int harmonics(int*, double*, double*, int) const noexcept override { return 0; }
};

struct PairRig {
  explicit PairRig(bool sensor_first) {
    cfg = load_daemon_config_string(with_sensor_node(), "s.yaml");
    cfg.canopen.master_heartbeat_ms = 0;
    io.sensor_first = sensor_first;
    auto l = std::make_unique<Law>();
    law = l.get();
    std::vector<std::unique_ptr<AxisLaw>> laws;
    laws.push_back(std::move(l));
    cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(cfg), std::move(laws), io, ring, stats);
    cycle->axis(0).rated_output_nm.store(35.0);
    cycle->axis(0).request = AxisRequest::run;
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) {
      io.sleep_until_ns(next);
      cycle->cycle_from_rt(next, io.now_ns());
      next += 1'000'000;
    }
  }
  DaemonConfig cfg;
  PairIo io;
  Law* law = nullptr;
  TelemetryRing ring;
  CycleStats stats;
  std::unique_ptr<BusCycle> cycle;
  std::int64_t next = 2'000'000'000;
};

}  // namespace

TEST(SensorNodeCycle, the_sample_pairs_the_drives_tpdo_with_the_sensor_nodes_in_either_order) {
  for (const bool first : {false, true}) {
    PairRig r(first);
    r.run(10);
    EXPECT_TRUE(r.cycle->axis(0).controlling.load()) << "sensor first: " << first;
    EXPECT_EQ(r.cycle->axis(0).missed_tpdos.load(), 0u) << "sensor first: " << first;
    ASSERT_FALSE(r.law->y.empty());
    EXPECT_NEAR(r.law->y.back(), 1.2345, 1e-9) << "y from the sensor node's 0x9130:01 x 0.1 mNm";
    EXPECT_EQ(r.io.last_torque, 143) << "5 Nm of 35 Nm rated, per mille";
  }
}

TEST(SensorNodeCycle, a_missing_sensor_tpdo_is_a_missed_sample_and_zero_torque_after_max_missed) {
  PairRig r(false);
  r.run(10);
  ASSERT_TRUE(r.cycle->axis(0).controlling.load());
  const std::size_t steps = r.law->y.size();
  r.io.sensor_silent = true;  // the drive goes on answering
  r.run(1);
  EXPECT_EQ(r.cycle->axis(0).missed_tpdos.load(), 1u);
  EXPECT_TRUE(r.cycle->axis(0).sensor_missing.load());
  EXPECT_EQ(r.law->y.size(), steps) << "no law step on a sample without the sensor";
  r.run(static_cast<int>(r.cfg.cycle.max_missed_tpdos));
  EXPECT_TRUE(r.cycle->axis(0).stale.load());
  EXPECT_FALSE(r.cycle->axis(0).controlling.load());
  EXPECT_EQ(r.io.last_torque, 0) << "zero torque once the misses exceed cycle.max_missed_tpdos";
  r.io.sensor_silent = false;
  r.run(3);
  EXPECT_TRUE(r.cycle->axis(0).controlling.load()) << "control resumes with both TPDOs";
  EXPECT_FALSE(r.cycle->axis(0).sensor_missing.load());
}

// ---- the supervisor ----------------------------------------------------------------------------

namespace {
struct RecActions : AxisSupervisor::Actions {
  std::vector<AxisRequest> requests;
  std::vector<std::string> faults, logs;
  AxisSupervisor::BootResult boot_non_rt() override { return {true, 0}; }
  AxisSupervisor::ErrorCodeResult read_error_code_non_rt() override { return {}; }
  void enter_pre_operational_non_rt() override {}
  void set_request(AxisRequest r) override { requests.push_back(r); }
  void record_fault(const std::string& s, std::uint16_t, const std::string& t) override { faults.push_back(s + ": " + t); }
  void log(AxisSupervisor::LogLevel, const std::string& l) override { logs.push_back(l); }
};
}  // namespace

TEST(SensorNodeSupervisor, a_sensor_fault_turns_the_axis_off_until_a_manual_reset_boots_both_nodes) {
  const DaemonConfig c = load_daemon_config_string(with_sensor_node(), "s.yaml");
  RecActions act;
  AxisSupervisor sup(AxisSupervisor::config_for(c, 0), act);
  AxisSupervisor::Inputs in;
  sup.step_non_rt(0, in);  // boot -> enabling
  in.tpdo_seen = true;
  in.stale = false;
  in.controlling = true;
  sup.step_non_rt(1, in);
  ASSERT_EQ(sup.state().phase, AxisSupervisor::Phase::running);
  // TPDOs of the sensor node missing: the fault record names it.
  in.controlling = false;
  in.stale = true;
  in.sensor_missing = true;
  sup.step_non_rt(200'000'000, in);
  ASSERT_FALSE(act.faults.empty());
  EXPECT_EQ(act.faults.back(), "tpdo-timeout: sensor node 5: TPDOs missing");
  sup.on_sensor_fault_non_rt(300'000'000, "sensor-heartbeat", 0x8130, "sensor node 5: heartbeat lost");
  EXPECT_EQ(sup.state().phase, AxisSupervisor::Phase::sensor_fault);
  EXPECT_EQ(act.requests.back(), AxisRequest::off);
  EXPECT_EQ(act.faults.back(), "sensor-heartbeat: sensor node 5: heartbeat lost");
  sup.step_non_rt(400'000'000, in);
  EXPECT_EQ(sup.state().phase, AxisSupervisor::Phase::sensor_fault) << "held until a manual reset";
  sup.request_manual_reset();
  sup.step_non_rt(500'000'000, in);
  EXPECT_EQ(sup.state().phase, AxisSupervisor::Phase::boot);
  sup.step_non_rt(600'000'000, in);
  EXPECT_EQ(sup.state().phase, AxisSupervisor::Phase::enabling) << "boot (both nodes) and enabling";
}

// ---- the boot ----------------------------------------------------------------------------------

namespace {

// hd-vdrive's amplifier as the bus.
struct AmplifierIo : canopen::FrameIo {
  vdrive::SensorNode& node;
  std::deque<can::CanFrame> rx;
  std::vector<can::CanFrame> sent;
  std::int64_t t = 0;
  explicit AmplifierIo(vdrive::SensorNode& n) : node(n) {}
  bool send(const can::CanFrame& f) override {
    sent.push_back(f);
    node.on_frame(f, t);
    can::CanFrame r;
    while (node.pop_tx(r)) rx.push_back(r);
    return true;
  }
  bool receive(can::CanFrame& out, std::int64_t deadline) override {
    if (rx.empty()) {
      if (deadline > t) t = deadline;
      return false;
    }
    t += 100'000;
    out = rx.front();
    rx.pop_front();
    return true;
  }
  std::int64_t now_ns() override { return t; }
};

std::vector<std::string> sdo_requests(const std::vector<can::CanFrame>& sent, std::uint8_t node) {
  std::vector<std::string> out;
  for (const auto& f : sent) {
    if (f.id != 0x600u + node || f.len != 8) continue;
    const unsigned idx = f.data[1] | (unsigned{f.data[2]} << 8);
    char b[64];
    const unsigned ccs = f.data[0] >> 5;
    if (ccs == 2) {
      std::snprintf(b, sizeof b, "upload   0x%04X:%02X", idx, unsigned{f.data[3]});
    } else if (ccs == 1 && (f.data[0] & 0x03) == 0x03) {
      const unsigned n = 4u - ((f.data[0] >> 2) & 3u);
      std::uint32_t v = 0;
      for (unsigned i = 0; i < n; ++i) v |= std::uint32_t{f.data[4 + i]} << (8 * i);
      std::snprintf(b, sizeof b, "download 0x%04X:%02X = 0x%0*X", idx, unsigned{f.data[3]}, static_cast<int>(2 * n),
                    static_cast<unsigned>(v));
    } else {
      std::snprintf(b, sizeof b, "other    0x%02X", unsigned{f.data[0]});
    }
    out.emplace_back(b);
  }
  return out;
}

// The requests of docs/drives.md's "<!-- boot-listing NAME -->" block.
std::vector<std::string> documented(const std::string& name) {
  const std::string text = slurp("docs/drives.md");
  const std::string open = "<!-- boot-listing " + name + " -->", close = "<!-- /boot-listing " + name + " -->";
  const auto a = text.find(open), b = text.find(close);
  std::vector<std::string> out;
  if (a == std::string::npos || b == std::string::npos || b < a) return out;
  std::istringstream lines(text.substr(a + open.size(), b - a - open.size()));
  for (std::string line; std::getline(lines, line);) {
    std::istringstream t(line);
    std::string kind, obj, eq, value;
    t >> kind >> obj;
    if (kind == "download") {
      t >> eq >> value;
      out.push_back("download " + obj + " = " + value);
    } else if (kind == "upload") {
      out.push_back("upload   " + obj);
    }
  }
  return out;
}

}  // namespace

TEST(SensorNodeBoot, boots_hd_vdrives_amplifier_request_for_request_as_docs_drives_md_lists_it) {
  const DaemonConfig c = load_daemon_config_string(with_sensor_node(), "s.yaml");
  vdrive::SensorNodeConfig sc;
  sc.node_id = 5;
  vdrive::SensorNode amp(sc);
  amp.power_on(0);
  can::CanFrame drop;
  while (amp.pop_tx(drop)) {
  }
  AmplifierIo io(amp);
  const canopen::BootResult r = canopen::run_boot_non_rt(io, make_sensor_boot_config(c, c.axes[0]));
  ASSERT_TRUE(r.ok) << r.message(5);
  EXPECT_EQ(r.device_type & 0xFFFFu, 404u);
  const std::vector<std::string> want = documented("sensor404");
  ASSERT_FALSE(want.empty()) << "docs/drives.md has no sensor404 listing";
  EXPECT_EQ(sdo_requests(io.sent, 5), want);
  ASSERT_FALSE(io.sent.empty());
  EXPECT_EQ(io.sent.front().id, 0x000u) << "NMT reset communication first";
  EXPECT_EQ(io.sent.back().id, 0x000u) << "NMT start last";
  EXPECT_EQ(io.sent.back().data[0], 0x01);
  EXPECT_EQ(amp.nmt_state(), canopen::NmtState::operational);
  // The amplifier now sends 0x9130:01 on every SYNC.
  amp.set_measured_nm(2.5);
  can::CanFrame sync;
  sync.id = 0x080;
  amp.on_frame(sync, 1'000'000'000);
  can::CanFrame t;
  ASSERT_TRUE(amp.pop_tx(t));
  EXPECT_EQ(t.id, 0x185u);
  EXPECT_EQ(t.len, 4u);
  EXPECT_EQ(static_cast<std::int32_t>(t.data[0] | (t.data[1] << 8) | (t.data[2] << 16) | (t.data[3] << 24)), 25000);
}

TEST(SensorNodeBoot, a_node_that_is_not_a_cia_404_device_fails_the_boot_naming_its_profile) {
  const DaemonConfig c = load_daemon_config_string(with_sensor_node(), "s.yaml");
  vdrive::SensorNodeConfig sc;
  sc.node_id = 5;
  sc.device_type = 0x00020192;  // a drive answering on the sensor's node id
  vdrive::SensorNode amp(sc);
  amp.power_on(0);
  can::CanFrame drop;
  while (amp.pop_tx(drop)) {
  }
  AmplifierIo io(amp);
  const canopen::BootResult r = canopen::run_boot_non_rt(io, make_sensor_boot_config(c, c.axes[0]));
  ASSERT_FALSE(r.ok);
  EXPECT_NE(r.message(5).find("device type 0x00020192 is not a CiA 404 measuring device (profile 402, expected 404)"),
            std::string::npos)
      << r.message(5);
}

// ---- 0x6077 in the telemetry CSV ---------------------------------------------------------------

#include <filesystem>

#include "daemon/hdtorqued/telemetry_writer.h"

TEST(TelemetryTorqueActual, the_torque_actual_column_is_appended_only_when_0x6077_is_mapped) {
  const std::string dir = (std::filesystem::temp_directory_path() / ("hdt-ta-" + std::to_string(::getpid()))).string();
  for (const bool mapped : {false, true}) {
    TelemetryRing ring;
    TelemetrySample s;
    s.cycle = 7;
    s.y_nm = 2.0;
    s.torque_actual_nm = 1.5;
    ASSERT_TRUE(ring.try_push(s));
    const std::string file = dir + (mapped ? "/mapped.csv" : "/plain.csv");
    {
      TelemetryWriter w(ring, mapped);
      ASSERT_EQ(w.start_recording(file), "");
      w.stop_thread();
    }
    std::ifstream in(file);
    std::string head, row;
    std::getline(in, head);
    std::getline(in, row);
    const std::string plain = TelemetryWriter::header();
    if (!mapped) {
      EXPECT_EQ(head + "\n", plain) << "the existing columns, unchanged";
      EXPECT_EQ(std::count(row.begin(), row.end(), ','), std::count(plain.begin(), plain.end(), ',')) << row;
    } else {
      EXPECT_EQ(head + "\n", plain.substr(0, plain.size() - 1) + ",torque_actual_nm\n");
      EXPECT_EQ(row.substr(row.rfind(',') + 1), "1.50000") << row;
    }
  }
  std::filesystem::remove_all(dir);
}

// ---- --check-config against the amplifier's EDS and the sensor key of TPDO2 ---------------------

#include "daemon/hdtorqued/eds_check.h"

namespace {
std::vector<std::string> eds_problems(const std::string& text, const std::string& name) {
  const std::string dir = (std::filesystem::temp_directory_path() / ("hdt-se-" + std::to_string(::getpid()))).string();
  std::filesystem::create_directories(dir);
  const std::string file = dir + "/" + name;
  {
    std::ofstream o(file);
    o << text;
  }
  const DaemonConfig c = load_daemon_config(file);
  auto out = check_axes_against_eds_non_rt(c);
  std::filesystem::remove_all(dir);
  return out;
}
}  // namespace

TEST(SensorNodeEds, check_config_names_sensor_node_object_when_the_amplifiers_eds_lacks_it) {
  const std::string eds = std::string(HDT_SOURCE_DIR) + "/tests/data/eds/amp404.eds";
  // Default 0x9130:01 (32 bits): the 16-bit amplifier has no such object.
  const auto bad = eds_problems(
      with_sensor_node("      node_id: 5\n      scale_nm_per_count: 0.0001\n      eds: " + eds + "\n"), "s.yaml");
  ASSERT_EQ(bad.size(), 1u) << (bad.empty() ? "" : bad[0]);
  EXPECT_NE(bad[0].find(": axes[0].sensor_node.object: 0x9130:01 \"sensor process value\" in " + eds +
                        ": absent from the EDS;"),
            std::string::npos)
      << bad[0];
  EXPECT_NE(bad[0].find("; set axes[0].sensor_node.object (and bits) to the amplifier's process value"),
            std::string::npos)
      << bad[0];
  EXPECT_EQ(bad[0].rfind("/s.yaml:", std::string::npos) != std::string::npos, true) << bad[0];
  // Its 16-bit process value: nothing to report.
  const auto good = eds_problems(
      with_sensor_node("      node_id: 5\n      bits: 16\n      scale_nm_per_count: 0.0001\n      eds: " + eds + "\n"),
      "s.yaml");
  EXPECT_TRUE(good.empty()) << good[0];
}

TEST(SensorNodeEds, a_32_bit_drive_sensor_moved_to_tpdo2_is_reported_at_torque_sensor_index) {
  // The shipped configuration pointed at the C5-E fixture with a 32-bit sensor: beside the 32-bit
  // position it goes to TPDO2, and 0x2110 is absent from that drive.
  std::string s = slurp("config/hdtorqued.yaml");
  replace_once(s, "    node_id: 1\n",
               "    node_id: 1\n    eds: " + std::string(HDT_SOURCE_DIR) + "/tests/data/eds/c5e_cst.eds\n");
  replace_once(s, "      torque_sensor_subindex: 0\n", "      torque_sensor_subindex: 0\n      torque_sensor_bits: 32\n");
  const auto out = eds_problems(s, "c.yaml");
  bool found = false;
  for (const auto& l : out) {
    if (l.find("0x2110:00") == std::string::npos) continue;
    found = true;
    EXPECT_NE(l.find(": axes[0].pdo.torque_sensor_index: 0x2110:00 \"sensor torque\""), std::string::npos) << l;
    EXPECT_NE(l.find("32-bit object"), std::string::npos) << l;
  }
  EXPECT_TRUE(found) << "no line for 0x2110";
}
