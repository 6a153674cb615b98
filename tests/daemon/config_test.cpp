// hdtorqued's configuration: the shipped files are valid, and each class of mistake is refused
// with "FILE:LINE: key.path: reason".
#include <gtest/gtest.h>

#include <fstream>
#include <ostream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "daemon/config/daemon_config.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

std::string read_config(const std::string& file) {
  std::ifstream f(std::string(HDT_SOURCE_DIR) + "/config/" + file);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string shipped() { return read_config("hdtorqued.yaml"); }

// One change to a config text: the first occurrence of `first` (which must exist) becomes `second`.
using Edit = std::pair<std::string, std::string>;

// config/<file> with the edits applied in order.
std::string edited(const std::string& file, const std::vector<Edit>& edits) {
  std::string s = read_config(file);
  for (const auto& [from, to] : edits) {
    const auto p = s.find(from);
    EXPECT_NE(p, std::string::npos) << "test bug: '" << from << "' not in config/" << file;
    if (p != std::string::npos) s.replace(p, from.size(), to);
  }
  return s;
}

// The shipped config with one edit.
std::string edit(const std::string& from, const std::string& to) { return edited("hdtorqued.yaml", {{from, to}}); }

int line_of(const std::string& text, const std::string& needle) {
  const auto p = text.find(needle);
  if (p == std::string::npos) return -1;
  int line = 1;
  for (std::size_t i = 0; i < p; ++i) line += text[i] == '\n';
  return line;
}

// Expects a ConfigError at `needle`'s line, naming `key_path`, with `reason` in the message.
void expect_error(const std::string& text, const std::string& needle, const std::string& key_path,
                  const std::string& reason) {
  try {
    load_daemon_config_string(text, "bad.yaml");
    ADD_FAILURE() << "accepted a config that should fail at " << key_path;
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("bad.yaml:", 0), 0u) << what;
    if (!needle.empty()) {
      EXPECT_EQ(e.line(), line_of(text, needle)) << what;
    }
    EXPECT_EQ(e.key_path(), key_path) << what;
    EXPECT_NE(what.find(reason), std::string::npos) << what;
  }
}

}  // namespace

TEST(DaemonConfig, shipped_config_is_valid_and_runs_against_the_virtual_drive_on_vcan0) {
  const DaemonConfig c = load_daemon_config(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued.yaml");
  EXPECT_EQ(c.bus.interface, "vcan0");
  EXPECT_EQ(c.cycle.period_us, 1000u);
  ASSERT_EQ(c.axes.size(), 1u);
  EXPECT_EQ(c.axes[0].node_id, 1);
  EXPECT_EQ(c.axes[0].tpdo_cob(), 0x181u);
  EXPECT_EQ(c.axes[0].rpdo_cob(), 0x201u);
  EXPECT_DOUBLE_EQ(c.axes[0].controller.dob.cutoff_hz, 180.0);
}

// The file cmake/Install.cmake installs as /etc/hdtorque/hdtorqued.yaml: the first start on a real
// actuator applies no torque (constant 0 Nm, AFC off) until the user chooses a reference.
TEST(DaemonConfig, installed_config_starts_at_zero_torque_with_the_afc_off_on_can0) {
  const DaemonConfig c = load_daemon_config(HDT_ETC_CONFIG_SRC);
  EXPECT_EQ(c.bus.interface, "can0");
  ASSERT_FALSE(c.axes.empty());
  for (const AxisConfig& a : c.axes) {
    EXPECT_EQ(a.reference.type, control::ReferenceType::constant) << "axis " << a.name;
    EXPECT_EQ(a.reference.value_nm, 0.0) << "axis " << a.name;
    EXPECT_FALSE(a.external.has_value()) << "axis " << a.name;
    EXPECT_EQ(a.controller.afc.mode, control::AfcMode::off) << "axis " << a.name;
  }
}

TEST(DaemonConfig, master_heartbeat_keys_are_read_with_their_defaults) {
  // A file without the keys: the defaults.
  const DaemonConfig d = load_daemon_config_string(read_config("hdtorqued-2axes.yaml"), "hdtorqued-2axes.yaml");
  EXPECT_EQ(d.canopen.master_node_id, 127);
  EXPECT_EQ(d.canopen.master_heartbeat_ms, 100u);
  EXPECT_EQ(d.canopen.drive_consumer_ms, 300u);
  EXPECT_EQ(d.canopen.abort_connection_option, 3);
  EXPECT_TRUE(d.canopen.require_heartbeat_consumer);
  const DaemonConfig c = load_daemon_config_string(edited("hdtorqued.yaml",
      {{"master_heartbeat_ms: 100", "master_heartbeat_ms: 50"}, {"drive_consumer_ms: 300 ", "# "},
       {"abort_connection_option: quick_stop", "abort_connection_option: disable_voltage"},
       {"require_heartbeat_consumer: true", "require_heartbeat_consumer: false"}}), "hdtorqued.yaml");
  EXPECT_EQ(c.canopen.master_heartbeat_ms, 50u);
  EXPECT_EQ(c.canopen.drive_consumer_ms, 150u);  // 3 x the period when not given
  EXPECT_EQ(c.canopen.abort_connection_option, 2);
  EXPECT_FALSE(c.canopen.require_heartbeat_consumer);
}

TEST(DaemonConfig, two_axis_config_is_valid) {
  const DaemonConfig c =
      load_daemon_config(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued-2axes.yaml");
  ASSERT_EQ(c.axes.size(), 2u);
  EXPECT_NE(c.axes[0].node_id, c.axes[1].node_id);
}

TEST(DaemonConfig, bus_load_matches_the_design_bit_counts) {
  DaemonConfig c;
  c.axes.resize(1);
  // SYNC 55 + TPDO(8 B) 135 + RPDO(4 B) 95 = 285 bits per ms at 1 Mbit/s = 28.5 %.
  EXPECT_NEAR(bus_load_percent(c), 28.5, 1e-9);
  c.axes.resize(3);
  EXPECT_NEAR(bus_load_percent(c), (55.0 + 3 * 230.0) / 10.0, 1e-9);
}

TEST(DaemonConfig, bus_load_counts_the_one_byte_sync_and_the_sample_counter_tpdo) {
  DaemonConfig c;
  c.axes.resize(2);
  c.cycle.sync_counter_overflow = 240;
  // SYNC with counter 65 + 2 x (TPDO1 135 + RPDO1 95) = 525 bits per ms.
  EXPECT_NEAR(bus_load_percent(c), 52.5, 1e-9);
  c.axes[1].pdo.sample_counter_index = 0x2111;  // + TPDO2 (1 B) 65
  EXPECT_NEAR(bus_load_percent(c), 59.0, 1e-9);
}

TEST(DaemonConfig, sample_counter_keys_are_read_and_the_demo_config_enables_them) {
  const auto u = edited("hdtorqued.yaml", {{"  sync_counter_overflow: 0", "  sync_counter_overflow: 16"},
                                           {"sample_counter_index: 0 ",
                                            "sample_counter_index: 0x2111\n      sample_counter_subindex: 3\n"
                                            "      sample_counter_cob_id: 0x291\n      "}});
  const DaemonConfig c = load_daemon_config_string(u, "good.yaml");
  EXPECT_EQ(c.cycle.sync_counter_overflow, 16);
  EXPECT_TRUE(c.axes[0].sample_counter_mapped());
  EXPECT_EQ(c.axes[0].pdo.sample_counter_index, 0x2111);
  EXPECT_EQ(c.axes[0].pdo.sample_counter_subindex, 3);
  EXPECT_EQ(c.axes[0].sample_counter_cob(), 0x291u);
  const DaemonConfig shipped_cfg = load_daemon_config_string(shipped(), "hdtorqued.yaml");
  EXPECT_EQ(shipped_cfg.cycle.sync_counter_overflow, 0) << "off by default";
  EXPECT_FALSE(shipped_cfg.axes[0].sample_counter_mapped());
  const DaemonConfig demo = load_daemon_config(std::string(HDT_SOURCE_DIR) + "/config/hdtorqued-demo.yaml");
  EXPECT_EQ(demo.cycle.sync_counter_overflow, 240);
  EXPECT_EQ(demo.axes[0].pdo.sample_counter_index, 0x2111);
  EXPECT_EQ(demo.axes[0].sample_counter_cob(), 0x281u);
}

// Each class of mistake in an otherwise valid shipped config, refused with "FILE:LINE: key.path: reason".
struct Refusal {
  const char* name;          // the test's name: which mistake is refused
  const char* file;          // the shipped config it is made in (config/...)
  std::vector<Edit> edits;   // the mistake
  const char* line_of;       // text on the line the error must name; "": the line is not checked
  const char* key_path;      // the key the error must name
  const char* reason;        // in the message
};
void PrintTo(const Refusal& r, std::ostream* os) { *os << r.name; }

const Refusal kRefusals[] = {
    // ---- sample counter -------------------------------------------------------------------------
    {"sample_counter_mapped_while_sync_has_no_counter_is_refused", "hdtorqued.yaml",
     {{"sample_counter_index: 0 ", "sample_counter_index: 0x2111 "}},
     "sample_counter_index: 0x2111", "axes[0].pdo.sample_counter_index",
     "cycle.sync_counter_overflow is 0 (SYNC without counter)"},
    {"sync_counter_overflow_1_is_refused_as_reserved", "hdtorqued.yaml",
     {{"  sync_counter_overflow: 0", "  sync_counter_overflow: 1"}},
     "sync_counter_overflow: 1", "cycle.sync_counter_overflow", "1 is reserved"},
    {"sync_counter_overflow_above_240_is_refused", "hdtorqued.yaml",
     {{"  sync_counter_overflow: 0", "  sync_counter_overflow: 241"}},
     "sync_counter_overflow: 241", "cycle.sync_counter_overflow", "out of range [0, 240]"},
    {"sample_counter_outside_the_manufacturer_and_profile_range_is_refused", "hdtorqued.yaml",
     {{"  sync_counter_overflow: 0", "  sync_counter_overflow: 240"},
      {"sample_counter_index: 0 ", "sample_counter_index: 0x1019 "}},
     "sample_counter_index: 0x1019", "axes[0].pdo.sample_counter_index", "not a manufacturer or profile object"},
    // axis 0's TPDO2 on 0x202 = axis 1's RPDO1
    {"sample_counter_tpdo_colliding_with_another_axis_rpdo_is_refused", "hdtorqued-2axes.yaml",
     {{"cycle:\n", "cycle:\n  sync_counter_overflow: 240\n"},
      {"torque_sensor_subindex: 0\n",
       "torque_sensor_subindex: 0\n      sample_counter_index: 0x2111\n      sample_counter_cob_id: 0x202\n"}},
     "", "axes[1].pdo", "PDO COB-ID 0x202 is already used by axes[0]"},
    // ---- keys and types -------------------------------------------------------------------------
    {"unknown_key_is_refused_with_a_suggestion", "hdtorqued.yaml", {{"  period_us: 1000", "  period_usec: 1000"}},
     "period_usec", "cycle.period_usec", "did you mean 'period_us'?"},
    {"unknown_key_in_the_controller_section_is_refused", "hdtorqued.yaml", {{"cutoff_hz: 180", "cutof_hz: 180"}},
     "", "axes[0].controller.dob.cutof_hz", "did you mean 'cutoff_hz'?"},
    {"wrong_type_is_refused", "hdtorqued.yaml", {{"  period_us: 1000", "  period_us: fast"}},
     "period_us: fast", "cycle.period_us", "expected an integer"},
    {"missing_required_section_is_refused", "hdtorqued.yaml", {{"    sensors:\n      torque_nm_per_lsb: 0.01\n", ""}},
     "", "axes[0].sensors", "required section is missing"},
    // ---- ranges ---------------------------------------------------------------------------------
    {"node_id_out_of_range_is_refused", "hdtorqued.yaml", {{"node_id: 1", "node_id: 128"}},
     "node_id: 128", "axes[0].node_id", "out of range [1, 127]"},
    {"cycle_period_out_of_range_is_refused", "hdtorqued.yaml", {{"  period_us: 1000", "  period_us: 20"}},
     "period_us: 20", "cycle.period_us", "out of range"},
    {"priority_out_of_range_is_refused", "hdtorqued.yaml", {{"priority: 80", "priority: 120"}},
     "priority: 120", "rt.priority", "out of range [0, 99]"},
    // ---- rules across keys ----------------------------------------------------------------------
    {"tpdo_deadline_not_shorter_than_the_period_is_refused", "hdtorqued.yaml",
     {{"tpdo_deadline_us: 700", "tpdo_deadline_us: 1000"}},
     "tpdo_deadline_us: 1000", "cycle.tpdo_deadline_us", "shorter than the period"},
    // 1 Mbit/s: one RPDO1 is 95 bits = 95 us; 50 us left after a 950 us deadline.
    {"tpdo_deadline_leaving_no_time_for_the_rpdos_before_the_next_sync_is_refused", "hdtorqued.yaml",
     {{"tpdo_deadline_us: 700", "tpdo_deadline_us: 950"}},
     "tpdo_deadline_us: 950", "cycle.tpdo_deadline_us",
     "deadline 950 us leaves 50 us before the next SYNC, less than the 145 us the RPDOs need "
     "(1 x 95 bits worst case at 1000000 bit/s = 95 us, + 50 us margin)"},
    // Two axes at 500 kbit/s: 2 x 190 us of RPDOs + 50 us do not fit in 1000 - 700 us.
    {"tpdo_deadline_leaving_no_time_for_two_axes_rpdos_is_refused", "hdtorqued-2axes.yaml",
     {{"bitrate: 1000000", "bitrate: 500000"}, {"max_load_percent: 60", "max_load_percent: 95"}},
     "tpdo_deadline_us", "cycle.tpdo_deadline_us", "less than the 430 us the RPDOs need (2 x 95 bits"},
    {"prefault_larger_than_the_rt_thread_stack_is_refused", "hdtorqued.yaml",
     {{"stack_kib: 512", "stack_kib: 256"}},
     "prefault_stack_kib: 256", "rt.prefault_stack_kib",
     "pre-faulting 256 KiB does not fit the RT thread's stack: rt.stack_kib = 256 KiB"},
    {"bus_load_over_the_bound_is_refused", "hdtorqued.yaml", {{"max_load_percent: 60", "max_load_percent: 20"}},
     "axes:", "axes", "bus load 28.5 %"},
    {"duplicate_node_id_is_refused", "hdtorqued-2axes.yaml", {{"node_id: 2", "node_id: 1"}},
     "", "axes[1].node_id", "already used by axes[0]"},
    {"heartbeat_timeout_not_longer_than_the_heartbeat_is_refused", "hdtorqued.yaml",
     {{"heartbeat_timeout_ms: 350", "heartbeat_timeout_ms: 100"}},
     "heartbeat_timeout_ms: 100", "canopen.heartbeat_timeout_ms", "must be longer than the drive's heartbeat period"},
    {"master_node_id_equal_to_an_axis_node_id_is_refused", "hdtorqued.yaml",
     {{"master_node_id: 0x7F", "master_node_id: 1"}},
     "    node_id: 1", "axes[0].node_id", "is the master's (canopen.master_node_id): both heartbeats would be 0x701"},
    {"drive_consumer_time_not_longer_than_the_master_heartbeat_is_refused", "hdtorqued.yaml",
     {{"drive_consumer_ms: 300", "drive_consumer_ms: 100"}},
     "drive_consumer_ms: 100", "canopen.drive_consumer_ms", "must be longer than the master heartbeat period 100 ms"},
    {"no_master_heartbeat_while_the_consumer_is_required_is_refused", "hdtorqued.yaml",
     {{"master_heartbeat_ms: 100", "master_heartbeat_ms: 0"}},
     "master_heartbeat_ms: 0", "canopen.master_heartbeat_ms", "no drive can notice that the master died"},
    {"unknown_abort_connection_option_is_refused", "hdtorqued.yaml",
     {{"abort_connection_option: quick_stop", "abort_connection_option: halt"}},
     "abort_connection_option: halt", "canopen.abort_connection_option", "halt"},
    {"controller_torque_limit_above_the_drive_max_is_refused", "hdtorqued.yaml",
     {{"max_torque_permille: 2800", "max_torque_permille: 1000"}},
     "torque_limit_nm: 98", "axes[0].controller.torque_limit_nm", "exceeds the drive's max torque"},
    // ---- controller: AFC loop stability and consistency (afc_stability.h) --------------------------
    {"dob_afc_gain_making_the_loop_unstable_is_refused_naming_the_largest_stable_gain", "hdtorqued.yaml",
     {{"- {order: 4, gain_dob: 100,", "- {order: 4, gain_dob: 300,"}},
     "order: 4, gain_dob: 300", "axes[0].controller.afc.harmonics[1].gain_dob",
     "AFC loop unstable at harmonic 4"},
    {"conventional_afc_gain_beyond_its_margins_is_refused_naming_the_largest_stable_gain", "hdtorqued.yaml",
     {{"- {order: 2, gain_dob: 100, gain_conventional: 3.5}", "- {order: 2, gain_dob: 100, gain_conventional: 8}"}},
     "gain_conventional: 8", "axes[0].controller.afc.harmonics[0].gain_conventional", "the largest stable gain here is"},
    {"duplicate_harmonic_order_is_refused", "hdtorqued.yaml", {{"- {order: 4, gain_dob: 100,", "- {order: 2, gain_dob: 100,"}},
     "", "axes[0].controller.afc.harmonics[1].order", "harmonic 2 is listed twice"},
    {"afc_min_speed_zero_is_refused", "hdtorqued.yaml",
     {{"        predict_angle: true\n", "        predict_angle: true\n        min_speed_rad_s: 0\n"}},
     "min_speed_rad_s: 0", "axes[0].controller.afc.min_speed_rad_s", "must be > 0"},
    {"afc_negative_notch_quality_is_refused", "hdtorqued.yaml",
     {{"        predict_angle: true\n", "        predict_angle: true\n        min_notch_q: -1\n"}},
     "min_notch_q: -1", "axes[0].controller.afc.min_notch_q", "-1"},
    {"afc_amplitude_bound_above_the_controller_torque_limit_is_refused", "hdtorqued.yaml",
     {{"        predict_angle: true\n", "        predict_angle: true\n        max_amplitude_nm: 120\n"}},
     "max_amplitude_nm: 120", "axes[0].controller.afc.max_amplitude_nm", "exceeds the controller torque limit"},
    {"sine_reference_at_nyquist_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: sine\n      amplitude_nm: 1\n      frequency_hz: 500\n"}},
     "frequency_hz: 500", "axes[0].reference.frequency_hz", "at or above the Nyquist frequency"},
    {"bus_delay_other_than_one_cycle_is_refused_for_the_can_daemon", "hdtorqued.yaml",
     {{"loop_delay_cycles: 1", "loop_delay_cycles: 2"}},
     "loop_delay_cycles: 2", "axes[0].controller.loop_delay_cycles", "must be 1 for hdtorqued"},
    // ---- reference.type external (the client exchange) ---------------------------------------------
    {"external_fallback_not_longer_than_hold_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      hold_cycles: 5\n      fallback_cycles: 5\n"}},
     "fallback_cycles: 5", "axes[0].reference.fallback_cycles", "must be larger than hold_cycles"},
    {"external_safe_configured_without_a_safe_reference_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      safe: configured\n"}},
     "safe: configured", "axes[0].reference.safe", "needs a safe_reference section"},
    {"external_safe_reference_with_safe_zero_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      safe_reference: {type: constant, value_nm: 1}\n"}},
     "safe_reference:", "axes[0].reference.safe_reference", "only with safe: configured"},
    {"external_safe_reference_generator_mistake_names_its_key", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      safe: configured\n      safe_reference: {type: sine, amplitude_nm: 1, frequency_hz: 500}\n"}},
     "safe_reference:", "axes[0].reference.safe_reference.frequency_hz", "at or above the Nyquist frequency"},
    {"external_unknown_group_is_refused_naming_the_key_and_the_fix", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      group: no-such-group-hdt\n"}},
     "group: no-such-group-hdt", "axes[0].reference.group", "does not exist: create it (groupadd no-such-group-hdt) or remove the key"},
    {"external_lease_shorter_than_the_fallback_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      lease_ms: 5\n"}},
     "lease_ms: 5", "axes[0].reference.lease_ms", "shorter than fallback_cycles (20)"},
    {"external_segment_mode_is_not_a_key_of_the_sealed_exchange", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      mode: \"0600\"\n"}},
     "mode: \"0600\"", "axes[0].reference.mode", "unknown key"},
    {"external_unknown_key_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      hold_ms: 3\n"}},
     "hold_ms: 3", "axes[0].reference.hold_ms", "unknown key"},
    {"external_ramp_out_of_range_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      ramp_ms: -1\n"}},
     "ramp_ms: -1", "axes[0].reference.ramp_ms", "-1"},
    {"external_negative_slew_limit_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      slew_nm_per_s: -5\n"}},
     "slew_nm_per_s: -5", "axes[0].reference.slew_nm_per_s", "-5"},
    {"external_feedforward_slew_limit_out_of_range_is_refused", "hdtorqued.yaml",
     {{"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
       "      type: external\n      feedforward_slew_nm_per_s: 1e9\n"}},
     "feedforward_slew_nm_per_s: 1e9", "axes[0].reference.feedforward_slew_nm_per_s", "1e+09"},
    {"instance_name_unusable_in_a_segment_name_is_refused", "hdtorqued.yaml",
     {{"\nbus:\n", "\ninstance: a.b\nbus:\n"}},
     "instance: a.b", "instance", "must be 1..31 characters of A-Z a-z 0-9 _ -"},
};

class DaemonConfigRefusal : public ::testing::TestWithParam<Refusal> {};

TEST_P(DaemonConfigRefusal, names_file_line_key_and_reason) {
  const Refusal& r = GetParam();
  expect_error(edited(r.file, r.edits), r.line_of, r.key_path, r.reason);
}

INSTANTIATE_TEST_SUITE_P(DaemonConfigErrors, DaemonConfigRefusal, ::testing::ValuesIn(kRefusals),
                         [](const ::testing::TestParamInfo<Refusal>& i) { return std::string(i.param.name); });

TEST(DaemonConfigErrors, q_do_cutoff_at_or_above_nyquist_is_refused) {
  // A 400 us period (Nyquist 1250 Hz) against a 1.3 kHz cut-off.
  const auto t = edited("hdtorqued.yaml", {{"cutoff_hz: 180", "cutoff_hz: 1300"},
                                           {"  period_us: 1000", "  period_us: 400"},
                                           {"tpdo_deadline_us: 700", "tpdo_deadline_us: 300"}});
  try {
    load_daemon_config_string(t, "bad.yaml");
    ADD_FAILURE() << "accepted Q_do above Nyquist";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("bad.yaml:", 0), 0u) << what;
    EXPECT_NE(e.key_path().find("axes[0].controller"), std::string::npos) << what;
    EXPECT_NE(what.find("Nyquist"), std::string::npos) << what;
  }
}

TEST(DaemonConfigErrors, empty_axes_list_is_refused) {
  std::string t = shipped();
  t = t.substr(0, t.find("axes:")) + "axes: []\n";
  expect_error(t, "axes: []", "axes", "at least one axis");
}

TEST(DaemonConfigErrors, yaml_syntax_error_names_the_line) {
  const auto t = edit("bus:\n", "bus:\n  interface: [vcan0\n");
  try {
    load_daemon_config_string(t, "bad.yaml");
    ADD_FAILURE() << "accepted broken YAML";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("bad.yaml:", 0), 0u) << e.what();
    EXPECT_GT(e.line(), 0);
  }
}

#include <cstdio>
#include <sys/wait.h>

namespace {
int run_check(const std::string& file, std::string& out) {
  const std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorqued --check-config " + file + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char buf[512];
  out.clear();
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int st = pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}
}  // namespace

TEST(CheckConfig, exits_0_for_every_shipped_config) {
  for (const char* f : {"hdtorqued.yaml", "hdtorqued-2axes.yaml", "hdtorqued-demo.yaml"}) {
    std::string out;
    EXPECT_EQ(run_check(std::string(HDT_SOURCE_DIR) + "/config/" + f, out), 0) << f << ": " << out;
    EXPECT_NE(out.find("valid"), std::string::npos) << out;
  }
}

TEST(CheckConfig, exits_2_with_file_line_key_reason) {
  const std::string bad = ::testing::TempDir() + "/hdt-bad-config.yaml";
  {
    std::ofstream f(bad);
    f << edit("  period_us: 1000", "  period_us: 1000\n  perod_us: 5");
  }
  std::string out;
  EXPECT_EQ(run_check(bad, out), 2);
  const std::string expected = bad + ":" + std::to_string(line_of(edit("  period_us: 1000", "  period_us: 1000\n  perod_us: 5"), "perod_us")) +
                               ": cycle.perod_us: unknown key; did you mean 'period_us'?";
  EXPECT_NE(out.find(expected), std::string::npos) << out;
}

TEST(DaemonConfigIdentification, keys_are_read_defaults_apply_and_bad_values_name_file_line_key) {
  const DaemonConfig d = load_daemon_config_string(shipped(), "ok.yaml");
  EXPECT_DOUBLE_EQ(d.identification.max_saturation_share, 0.01);
  EXPECT_FALSE(d.identification.max_output_nm.has_value());
  EXPECT_DOUBLE_EQ(d.identification.max_output_for(98.0), 0.9 * 98.0);
  EXPECT_EQ(d.identification.ramp_ms, 200u);
  EXPECT_EQ(d.identification.max_missed_tpdos, 3u);
  const std::string sec = "shutdown:\n  ramp_ms: 200\n";
  const DaemonConfig c = load_daemon_config_string(
      edit(sec, sec + "identification:\n  max_saturation_share: 0.05\n  max_output_nm: 40\n  ramp_ms: 500\n"
                      "  max_missed_tpdos: 1\n"),
      "ok.yaml");
  EXPECT_DOUBLE_EQ(c.identification.max_saturation_share, 0.05);
  EXPECT_DOUBLE_EQ(c.identification.max_output_for(98.0), 40.0);
  EXPECT_EQ(c.identification.ramp_ms, 500u);
  EXPECT_EQ(c.identification.max_missed_tpdos, 1u);
  std::string t = edit(sec, sec + "identification:\n  max_saturation_share: 1.5\n");
  expect_error(t, "max_saturation_share: 1.5", "identification.max_saturation_share", "1.5");
  t = edit(sec, sec + "identification:\n  ramp_ms: 20000\n");
  expect_error(t, "ramp_ms: 20000", "identification.ramp_ms", "20000");
  t = edit(sec, sec + "identification:\n  max_output: 4\n");
  expect_error(t, "max_output: 4", "identification.max_output", "unknown key");
}

TEST(DaemonConfigIdentification, motion_guard_and_sample_cap_are_read_with_defaults_and_range_checked) {
  const DaemonConfig d = load_daemon_config_string(shipped(), "ok.yaml");
  EXPECT_DOUBLE_EQ(d.identification.locked_max_speed_rad_s, 10.0);
  EXPECT_DOUBLE_EQ(d.identification.locked_max_travel_rad, 0.5);
  EXPECT_EQ(d.identification.max_samples, 1000000u);
  const std::string sec = "shutdown:\n  ramp_ms: 200\n";
  const DaemonConfig c = load_daemon_config_string(
      edit(sec, sec + "identification:\n  locked_max_speed_rad_s: 2.5\n  locked_max_travel_rad: 0.1\n"
                      "  max_samples: 50000\n"),
      "ok.yaml");
  EXPECT_DOUBLE_EQ(c.identification.locked_max_speed_rad_s, 2.5);
  EXPECT_DOUBLE_EQ(c.identification.locked_max_travel_rad, 0.1);
  EXPECT_EQ(c.identification.max_samples, 50000u);
  std::string t = edit(sec, sec + "identification:\n  locked_max_speed_rad_s: 0\n");
  expect_error(t, "locked_max_speed_rad_s: 0", "identification.locked_max_speed_rad_s", "0");
  t = edit(sec, sec + "identification:\n  locked_max_travel_rad: -1\n");
  expect_error(t, "locked_max_travel_rad: -1", "identification.locked_max_travel_rad", "-1");
  t = edit(sec, sec + "identification:\n  max_samples: 1000000000\n");
  expect_error(t, "max_samples: 1000000000", "identification.max_samples", "1000000000");
}

TEST(DaemonConfigExternal, external_reference_keys_are_read_with_their_defaults_and_the_instance) {
  const std::string t = edited("hdtorqued.yaml",
                               {{"\nbus:\n", "\ninstance: rig-2\nbus:\n"},
                                {"      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n",
                                 "      type: external\n      hold_cycles: 4\n      ramp_ms: 30\n      safe: configured\n"
                                 "      safe_afc_on: true\n      group: \"\"\n      lease_ms: 250\n"
                                 "      slew_nm_per_s: 2000\n      feedforward_slew_nm_per_s: 500\n"
                                 "      safe_reference: {type: constant, value_nm: 2}\n"}});
  const DaemonConfig c = load_daemon_config_string(t, "ext.yaml");
  EXPECT_EQ(c.instance, "rig-2");
  ASSERT_TRUE(c.axes[0].external.has_value());
  const ExternalReferenceConfig& x = *c.axes[0].external;
  EXPECT_EQ(x.freshness.hold_cycles, 4u);
  EXPECT_EQ(x.freshness.fallback_cycles, 20u);
  EXPECT_EQ(x.freshness.resume_cycles, 5u);
  EXPECT_EQ(x.freshness.ramp_cycles, 30u);  // 30 ms at 1 ms
  EXPECT_EQ(x.freshness.safe, exchange::SafeReference::configured);
  EXPECT_TRUE(x.freshness.safe_afc_on);
  EXPECT_EQ(x.group, "");
  EXPECT_EQ(x.lease_cycles, 250u);
  EXPECT_DOUBLE_EQ(x.freshness.ref_slew_nm_per_cycle, 2.0);  // 2000 Nm/s at 1 ms
  EXPECT_DOUBLE_EQ(x.freshness.ff_slew_nm_per_cycle, 0.5);
  EXPECT_EQ(x.safe_reference.type, control::ReferenceType::constant);
  EXPECT_DOUBLE_EQ(x.safe_reference.value_nm, 2.0);
  // Defaults, and no instance key.
  const DaemonConfig d = load_daemon_config_string(
      edit("      type: gravity\n      amplitude_nm: 35.4\n      gear_ratio: 50\n", "      type: external\n"), "d.yaml");
  EXPECT_EQ(d.instance, "default");
  ASSERT_TRUE(d.axes[0].external.has_value());
  EXPECT_EQ(d.axes[0].external->freshness.hold_cycles, 3u);
  EXPECT_EQ(d.axes[0].external->freshness.ramp_cycles, 100u);
  EXPECT_EQ(d.axes[0].external->freshness.safe, exchange::SafeReference::zero);
  EXPECT_EQ(d.axes[0].external->group, "") << "no group: the control socket's peer check decides";
  EXPECT_EQ(d.axes[0].external->lease_cycles, 1000u);
  EXPECT_EQ(d.axes[0].external->freshness.ref_slew_nm_per_cycle, 0.0) << "slew limit off by default";
  EXPECT_EQ(d.axes[0].external->freshness.ff_slew_nm_per_cycle, 0.0);
  // Other reference types have no exchange.
  EXPECT_FALSE(load_daemon_config_string(shipped(), "s.yaml").axes[0].external.has_value());
}

TEST(DaemonConfigSafety, off_sequence_heartbeat_return_and_auto_reset_codes_are_read_with_defaults_and_checked) {
  const DaemonConfig d = load_daemon_config_string(read_config("hdtorqued-2axes.yaml"), "ok.yaml");
  EXPECT_EQ(d.safety.off_cycles, 10u);
  EXPECT_EQ(d.safety.off_controlword, OffControlword::quick_stop);
  EXPECT_EQ(d.faults.on_heartbeat_return, FaultPolicyConfig::OnReturn::wait);
  EXPECT_TRUE(d.faults.auto_resets(0x8130));
  EXPECT_TRUE(d.faults.auto_resets(0x8250));
  EXPECT_TRUE(d.faults.auto_resets(0x8700));
  EXPECT_FALSE(d.faults.auto_resets(0x2310));
  EXPECT_FALSE(d.faults.auto_resets(0x7305));
  EXPECT_FALSE(d.faults.auto_resets(0xFF00));
  const std::string sec = "shutdown:\n  ramp_ms: 200\n";
  const std::string hb = "  on_heartbeat_loss: reset    # reset = zero torque, wait for boot-up, re-configure, resume\n";
  const DaemonConfig c = load_daemon_config_string(
      edited("hdtorqued-2axes.yaml",
             {{sec, sec + "safety:\n  off_cycles: 25\n  off_controlword: disable_voltage\n"},
              {hb, hb + "  on_heartbeat_return: resume\n  auto_reset_codes: [0x23xx, \"0x7305\", 0x2xxx]\n"}}),
      "ok.yaml");
  EXPECT_EQ(c.safety.off_cycles, 25u);
  EXPECT_EQ(c.safety.off_controlword, OffControlword::disable_voltage);
  EXPECT_EQ(c.faults.on_heartbeat_return, FaultPolicyConfig::OnReturn::resume);
  EXPECT_TRUE(c.faults.auto_resets(0x2310));
  EXPECT_TRUE(c.faults.auto_resets(0x2100));
  EXPECT_TRUE(c.faults.auto_resets(0x7305));
  EXPECT_FALSE(c.faults.auto_resets(0x7306));
  EXPECT_FALSE(c.faults.auto_resets(0x8130));  // the list replaces the default
  const DaemonConfig none = load_daemon_config_string(
      edited("hdtorqued-2axes.yaml", {{hb, hb + "  auto_reset_codes: []\n"}}), "ok.yaml");
  EXPECT_FALSE(none.faults.auto_resets(0x8130));

  auto bad = [&](const std::string& add, const std::string& needle, const std::string& key, const std::string& why,
                 bool safety = true) {
    expect_error(edited("hdtorqued-2axes.yaml", {{safety ? sec : hb, (safety ? sec + "safety:\n" : hb) + add}}), needle,
                 key, why);
  };
  bad("  off_cycles: 0\n", "off_cycles: 0", "safety.off_cycles", "0");
  bad("  off_cycles: 1001\n", "off_cycles: 1001", "safety.off_cycles", "1001");
  bad("  off_controlword: halt\n", "off_controlword: halt", "safety.off_controlword", "halt");
  bad("  off_cycle: 3\n", "off_cycle: 3", "safety.off_cycle", "unknown key");
  bad("  on_heartbeat_return: maybe\n", "on_heartbeat_return: maybe", "fault_policy.on_heartbeat_return", "maybe", false);
  bad("  auto_reset_codes: [0x81xx, 0x8x1x]\n", "auto_reset_codes", "fault_policy.auto_reset_codes[1]",
      "'0x8x1x' is not an error code class", false);
  bad("  auto_reset_codes: [0xxxxx]\n", "auto_reset_codes", "fault_policy.auto_reset_codes[0]",
      "not all four free", false);
  bad("  auto_reset_codes: [0x123]\n", "auto_reset_codes", "fault_policy.auto_reset_codes[0]",
      "0x and 4 hex digits", false);
}

TEST(DaemonConfig, identity_device_type_is_optional_and_when_given_must_be_a_402_profile) {
  // Absent: the boot compares only the low 16 bits of 0x1000 (any CiA 402 drive).
  const DaemonConfig c = load_daemon_config_string(
      edit("    identity:\n      device_type: 0x00020192\n", "    identity:\n      vendor_id: 0x1\n"), "good.yaml");
  EXPECT_FALSE(c.axes[0].identity.device_type.has_value());
  const DaemonConfig s = load_daemon_config_string(shipped(), "hdtorqued.yaml");
  ASSERT_TRUE(s.axes[0].identity.device_type.has_value());
  EXPECT_EQ(*s.axes[0].identity.device_type, 0x00020192u);
  expect_error(edit("device_type: 0x00020192", "device_type: 0x00020191"), "device_type: 0x00020191",
               "axes[0].identity.device_type", "low 16 bits must be 402");
}

TEST(DaemonConfig, cycle_period_without_an_exact_0x60c2_interpolation_period_is_refused) {
  expect_error(edit("  period_us: 1000", "  period_us: 333"), "  period_us: 333", "cycle.period_us",
               "no exact 0x60C2 interpolation time period");
}
