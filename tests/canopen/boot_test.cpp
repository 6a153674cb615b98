// Boot sequence: frame by frame against a scripted peer, and every failure path against FakeDrive.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "drivers/canopen/boot.h"
#include "fake_drive.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::C;
using test::F;

namespace {
constexpr std::int64_t kMs = 1'000'000;

// Download acknowledgement for a request (0x60 + the request's multiplexor).
std::string ack(const std::string& req) { return "585#60" + req.substr(6, 6) + "00000000"; }
}  // namespace

TEST(BootSequence, default_cst_configuration_frame_by_frame_in_cia_order) {
  // (master frame, peer answer); an empty answer means "none".
  const std::vector<std::pair<std::string, std::string>> script = {
      {"000#8205", "705#00"},
      {"605#4000100000000000", "585#4300100092010200"},  // 0x1000 = 0x00020192
      {"605#4018100100000000", "585#4318100178563412"},  // 0x1018:01 vendor
      {"605#2B71600000000000", ""},                      // step down: 0x6071:00 = 0
      {"605#2B40600000000000", ""},                      // step down: 0x6040:00 = 0x0000
      {"605#4000140100000000", "585#4300140105020000"},  // RPDO1 COB-ID as the drive has it
      {"605#2300140105020080", ""},                      // RPDO1 COB-ID 0x205 | disabled
      {"605#2F00160000000000", ""},                      // 0x1600:00 = 0
      {"605#2300160110004060", ""},                      // 0x6040:00, 16 bit
      {"605#2300160210007160", ""},                      // 0x6071:00, 16 bit
      {"605#2F00160002000000", ""},                      // 0x1600:00 = 2
      {"605#2300140105020000", ""},                      // enable
      {"605#2F00140201000000", ""},                      // transmission type 1
      {"605#4000180100000000", "585#4300180185010000"},  // TPDO1 COB-ID as the drive has it
      {"605#2300180185010080", ""},                      // TPDO1 COB-ID 0x185 | disabled
      {"605#2B00180300000000", ""},                      // TPDO1 inhibit time 0
      {"605#2B00180500000000", ""},                      // TPDO1 event timer 0
      {"605#2F001A0000000000", ""},
      {"605#23001A0110004160", ""},                      // 0x6041:00, 16
      {"605#23001A0210001021", ""},                      // 0x2110:00, 16
      {"605#23001A0320006460", ""},                      // 0x6064:00, 32
      {"605#2F001A0003000000", ""},
      {"605#2300180185010000", ""},
      {"605#2F00180201000000", ""},
      {"605#23061000E8030000", ""},                      // 0x1006 = 1000 us
      {"605#2FC2600101000000", ""},                      // 0x60C2:01 = 1
      {"605#2FC26002FD000000", ""},                      // 0x60C2:02 = -3 (1 x 10^-3 s)
      {"605#2B17100064000000", ""},                      // 0x1017 = 100 ms
      {"605#2F6060000A000000", ""},                      // 0x6060 = 10
      {"605#4061600000000000", "585#4F6160000A000000"},  // 0x6061 = 10
      {"000#0105", "-"},
  };
  BootSequence seq(BootConfig::default_cst(5));
  std::int64_t now = 0;
  seq.start(now);
  std::size_t i = 0;
  can::CanFrame f;
  while (seq.pop_tx(f)) {
    ASSERT_LT(i, script.size()) << "extra frame " << C(f);
    EXPECT_EQ(C(f), script[i].first) << "frame " << i;
    now += kMs;
    std::string answer = script[i].second;
    if (answer.empty()) answer = ack(script[i].first);
    if (answer != "-") seq.on_frame(F(answer), now);
    ++i;
  }
  EXPECT_EQ(i, script.size());
  ASSERT_EQ(seq.status(), BootSequence::Status::done) << seq.error().message(5);
  EXPECT_EQ(seq.device_type(), 0x00020192u);
  bool logged_mode = false;
  for (const auto& l : seq.log()) logged_mode = logged_mode || l == "SDO download 0x6060:00 = 10 -> ok";
  EXPECT_TRUE(logged_mode);
}

TEST(BootSequence, sync_counter_is_written_while_the_cycle_period_is_zero_then_the_period_restored) {
  auto cfg = BootConfig::default_cst(5);
  cfg.sync_counter_overflow = 240;
  BootSequence seq(cfg);
  std::int64_t now = 0;
  seq.start(now);
  std::vector<std::string> sent;
  can::CanFrame f;
  while (seq.pop_tx(f)) {
    sent.push_back(C(f));
    now += kMs;
    const std::string c = C(f);
    if (c == "000#8205") seq.on_frame(F("705#00"), now);
    else if (c == "605#4000100000000000") seq.on_frame(F("585#4300100092010200"), now);
    else if (c == "605#4018100100000000") seq.on_frame(F("585#4318100178563412"), now);
    else if (c == "605#4061600000000000") seq.on_frame(F("585#4F6160000A000000"), now);
    else if (c == "605#4000140100000000") seq.on_frame(F("585#4300140105020000"), now);
    else if (c == "605#4000180100000000") seq.on_frame(F("585#4300180185010000"), now);
    else if (c.rfind("605#2", 0) == 0) seq.on_frame(F(ack(c)), now);
  }
  ASSERT_EQ(seq.status(), BootSequence::Status::done) << seq.error().message(5);
  const auto at = [&](const std::string& x) {
    return static_cast<std::size_t>(std::find(sent.begin(), sent.end(), x) - sent.begin());
  };
  const std::size_t zero = at("605#2306100000000000"), ovf = at("605#2F191000F0000000"),
                    period = at("605#23061000E8030000"), hb = at("605#2B17100064000000");
  ASSERT_LT(zero, sent.size()) << "0x1006 = 0 not written";
  ASSERT_LT(ovf, sent.size()) << "0x1019 = 240 not written";
  ASSERT_LT(period, sent.size());
  EXPECT_LT(zero, ovf);
  EXPECT_LT(ovf, period);
  EXPECT_LT(period, hb);
  // Without a counter, neither 0x1019 nor the extra 0x1006 write.
  BootSequence plain(BootConfig::default_cst(5));
  plain.start(0);
  for (const auto& st : plain.steps()) EXPECT_NE(st.index, 0x1019);
}

TEST(BootSequence, succeeds_against_a_device_built_from_the_device_side_blocks) {
  test::FakeDrive d;
  test::FakeBusIo io(d);
  std::vector<std::string> log;
  auto cfg = BootConfig::default_cst(5);
  cfg.identity.vendor_id = 0x12345678;
  cfg.identity.product_code = 0x402;
  cfg.expected_device_type = 0x00020192;
  const BootResult r = run_boot_non_rt(io, cfg, [&](const std::string& s) { log.push_back(s); });
  ASSERT_TRUE(r.ok) << r.message(5);
  EXPECT_EQ(d.nmt.state(), NmtState::operational);
  EXPECT_EQ(d.od.find(0x1017, 0)->raw, 100u);
  EXPECT_EQ(d.od.find(0x6061, 0)->raw, 10u);
  PdoConfig tp;
  ASSERT_TRUE(d.pdos.current(PdoDirection::tpdo, 1, tp));
  EXPECT_EQ(tp.mapping, cfg.pdos[1].mapping);
  EXPECT_EQ(tp.cob_id, 0x185u);
  EXPECT_FALSE(log.empty());
}

TEST(BootSequence, device_that_is_not_cia402_is_refused_with_its_type) {
  test::FakeDrive d(0x00000191);  // CiA 401 I/O module
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.step_what, "check device type 0x1000:00");
  EXPECT_NE(r.message(5).find("0x00000191 is not a CiA 402 drive (profile 401"), std::string::npos) << r.message(5);
  EXPECT_NE(d.nmt.state(), NmtState::operational);
}

TEST(BootSequence, wrong_identity_names_the_object_and_both_values) {
  test::FakeDrive d;
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.identity.product_code = 0x999;
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.step_what, "check product code 0x1018:02");
  EXPECT_NE(r.message(5).find("read 0x00000402, expected 0x00000999"), std::string::npos) << r.message(5);
}

TEST(BootSequence, server_abort_fails_the_step_with_object_and_abort_code) {
  test::FakeDrive d;
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.mode_of_operation = 9;  // the drive only accepts 10
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.sdo.code, SdoAbort::value_range);
  EXPECT_EQ(r.error.sdo.index, 0x6060);
  EXPECT_EQ(r.message(5),
            "boot node 5: step 30 'set mode of operation 0x6060:00 = 9': SDO node 5 0x6060:00: abort 0x06090030 "
            "(invalid value for parameter (download only))");
}

TEST(BootSequence, silent_server_is_retried_then_reported_as_timeout) {
  test::FakeDrive d;
  d.silent_index = 0x1017;
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.sdo.retries = 2;
  cfg.sdo.timeout_ns = 50 * kMs;
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.sdo.code, SdoAbort::timeout);
  EXPECT_TRUE(r.error.sdo.local);
  EXPECT_EQ(r.error.sdo.index, 0x1017);
  EXPECT_NE(r.message(5).find("no answer after 3 attempt(s)"), std::string::npos) << r.message(5);
  EXPECT_NE(r.message(5).find("timeout"), std::string::npos) << r.message(5);
  EXPECT_NE(r.message(5).find("0x1017:00"), std::string::npos) << r.message(5);
  EXPECT_NE(r.message(5).find("0x05040000"), std::string::npos) << r.message(5);
  int timeouts_logged = 0;
  for (const auto& l : r.log) timeouts_logged += l.find("timeout: no answer within 50 ms") != std::string::npos;
  EXPECT_EQ(timeouts_logged, 3) << "each attempt's timeout is logged";
  int requests = 0, aborts = 0;
  for (const auto& f : io.sent) {
    if (f.id == 0x605 && f.data[1] == 0x17 && f.data[2] == 0x10) {
      if (f.data[0] == 0x80) ++aborts; else ++requests;
    }
  }
  EXPECT_EQ(requests, 3);
  EXPECT_EQ(aborts, 3);
}

TEST(BootSequence, missing_bootup_times_out) {
  test::FakeDrive d;
  d.send_bootup = false;
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.bootup_timeout_ns = 500 * kMs;
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.step_what, "wait for boot-up");
  EXPECT_NE(r.message(5).find("no boot-up (0x705 00) within 500 ms"), std::string::npos) << r.message(5);
}

TEST(BootSequence, reboot_in_the_middle_fails_instead_of_configuring_a_reset_device) {
  test::FakeDrive d;
  d.reboot_after_requests = 6;
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  ASSERT_FALSE(r.ok);
  EXPECT_NE(r.message(5).find("unexpected boot-up"), std::string::npos) << r.message(5);
}

TEST(BootSequence, mode_display_that_does_not_follow_is_reported) {
  test::FakeDrive d;
  d.mode_display_follows = false;
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.step_what, "check mode of operation display 0x6061:00");
  EXPECT_NE(r.message(5).find("mode of operation display is 0 after writing 10"), std::string::npos);
}

TEST(BootSequence, unrelated_frames_go_to_the_sink_and_do_not_disturb) {
  BootSequence seq(BootConfig::default_cst(5));
  seq.start(0);
  can::CanFrame f;
  ASSERT_TRUE(seq.pop_tx(f));
  EXPECT_FALSE(seq.on_frame(F("186#0000000000000000"), 1));
  EXPECT_TRUE(seq.on_frame(F("705#7F"), 1));  // old heartbeat while waiting for boot-up: ignored
  EXPECT_EQ(seq.status(), BootSequence::Status::running);
  EXPECT_TRUE(seq.on_frame(F("705#00"), 2));
  ASSERT_TRUE(seq.pop_tx(f));
  EXPECT_EQ(C(f), "605#4000100000000000");
  EXPECT_FALSE(seq.on_frame(F("586#4300100092010200"), 3));  // another node's answer
  EXPECT_TRUE(seq.on_frame(F("585#4300100092010200"), 3));
  ASSERT_TRUE(seq.pop_tx(f));
  EXPECT_EQ(C(f), "605#4018100100000000");
}

namespace {
// A FakeDrive with the heartbeat consumer 0x1016 and the abort connection option 0x6007.
void add_master_supervision(test::FakeDrive& d) {
  d.od.add_var(0x1016, 0, "Consumer heartbeat time: entries", DataType::unsigned8, Access::constant, 1);
  d.od.add_var(0x1016, 1, "Consumer heartbeat time 1", DataType::unsigned32, Access::read_write, 0);
  d.od.add_var(0x6007, 0, "Abort connection option code", DataType::integer16, Access::read_write, 0);
}
BootConfig supervised_cfg() {
  auto cfg = BootConfig::default_cst(5);
  cfg.master_node_id = 0x7F;
  cfg.heartbeat_consumer_ms = 300;
  cfg.abort_connection_option = 3;
  return cfg;
}
std::size_t index_of(const std::vector<can::CanFrame>& sent, const std::string& c) {
  for (std::size_t i = 0; i < sent.size(); ++i)
    if (C(sent[i]) == c) return i;
  return sent.size();
}
}  // namespace

TEST(BootSequence, steps_a_drive_left_enabled_down_to_zero_torque_and_disable_voltage_before_the_mapping) {
  test::FakeDrive d;
  d.od.find(0x6071, 0)->raw = 280;     // a dead master's last target torque (28 % of rated)
  d.od.find(0x6040, 0)->raw = 0x000F;  // ... and its enable operation
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  ASSERT_TRUE(r.ok) << r.message(5);
  EXPECT_EQ(d.od.find(0x6071, 0)->raw, 0u);
  EXPECT_EQ(d.od.find(0x6040, 0)->raw, 0u);
  const std::size_t torque = index_of(io.sent, "605#2B71600000000000");
  const std::size_t cw = index_of(io.sent, "605#2B40600000000000");
  const std::size_t first_mapping = index_of(io.sent, "605#2300140105020080");  // disable RPDO1
  const std::size_t bootup_check = index_of(io.sent, "605#4000100000000000");
  ASSERT_LT(cw, io.sent.size());
  EXPECT_LT(bootup_check, torque) << "after the boot-up and the device type check";
  EXPECT_LT(torque, cw) << "torque 0 before the controlword";
  EXPECT_LT(cw, first_mapping) << "before the PDO mapping";
}

TEST(BootSequence, writes_abort_connection_option_then_heartbeat_consumer_and_reads_both_back) {
  test::FakeDrive d;
  add_master_supervision(d);
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, supervised_cfg());
  ASSERT_TRUE(r.ok) << r.message(5);
  EXPECT_EQ(d.od.find(0x6007, 0)->raw, 3u);
  EXPECT_EQ(d.od.find(0x1016, 1)->raw, 0x007F012Cu);  // master 127, 300 ms
  const std::size_t opt_w = index_of(io.sent, "605#2B07600003000000");
  const std::size_t opt_r = index_of(io.sent, "605#4007600000000000");
  const std::size_t hb_w = index_of(io.sent, "605#23161001" "2C017F00");
  const std::size_t hb_r = index_of(io.sent, "605#4016100100000000");
  const std::size_t start = index_of(io.sent, "000#0105");
  ASSERT_LT(hb_r, io.sent.size());
  EXPECT_LT(opt_w, opt_r);
  EXPECT_LT(opt_r, hb_w) << "the reaction is set before the supervision starts";
  EXPECT_LT(hb_w, hb_r);
  EXPECT_LT(hb_r, start);
}

TEST(BootSequence, heartbeat_consumer_read_back_that_differs_fails_naming_object_written_and_read) {
  test::FakeDrive d;
  add_master_supervision(d);
  // A drive that keeps only the low 16 bits (the time) and drops the node id.
  d.od.find(0x1016, 1)->after_write = [](OdEntry& e) { e.raw &= 0xFFFFu; };
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, supervised_cfg());
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.step_what, "read back heartbeat consumer 0x1016:01");
  EXPECT_NE(r.message(5).find("read back 0x0000012C, written 0x007F012C"), std::string::npos) << r.message(5);
  EXPECT_EQ(index_of(io.sent, "000#0105"), io.sent.size()) << "the node is not started";
}

TEST(BootSequence, drive_without_heartbeat_consumer_is_refused_naming_the_object_unless_configured) {
  {
    test::FakeDrive d;  // neither 0x6007 nor 0x1016
    test::FakeBusIo io(d);
    const BootResult r = run_boot_non_rt(io, supervised_cfg());
    ASSERT_FALSE(r.ok);
    EXPECT_EQ(r.error.sdo.code, SdoAbort::no_object);
    EXPECT_NE(r.message(5).find("the drive has no abort connection option code 0x6007:00"), std::string::npos)
        << r.message(5);
    EXPECT_NE(r.message(5).find("require_heartbeat_consumer: false"), std::string::npos) << r.message(5);
    EXPECT_EQ(index_of(io.sent, "000#0105"), io.sent.size());
  }
  {
    test::FakeDrive d;
    d.od.add_var(0x6007, 0, "Abort connection option code", DataType::integer16, Access::read_write, 0);
    test::FakeBusIo io(d);
    const BootResult r = run_boot_non_rt(io, supervised_cfg());
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.message(5).find("the drive has no heartbeat consumer 0x1016:01"), std::string::npos) << r.message(5);
  }
  {
    test::FakeDrive d;
    test::FakeBusIo io(d);
    auto cfg = supervised_cfg();
    cfg.require_heartbeat_consumer = false;
    const BootResult r = run_boot_non_rt(io, cfg);
    ASSERT_TRUE(r.ok) << r.message(5);
    int accepted = 0;
    for (const auto& l : r.log) accepted += l.rfind("accepted: the drive has no", 0) == 0;
    EXPECT_EQ(accepted, 2) << "both missing objects are logged";
    EXPECT_EQ(index_of(io.sent, "605#4007600000000000"), io.sent.size()) << "no read-back of a missing object";
    EXPECT_LT(index_of(io.sent, "000#0105"), io.sent.size());
  }
}

TEST(BootSequence, interpolation_period_is_whole_ms_else_us_else_the_coarsest_exact_unit) {
  const auto enc = [](std::uint32_t us) {
    const auto p = interpolation_period_of_us(us);
    return p ? std::to_string(p->value) + "e" + std::to_string(p->index) : std::string("none");
  };
  EXPECT_EQ(enc(1000), "1e-3");
  EXPECT_EQ(enc(100000), "100e-3");
  EXPECT_EQ(enc(250), "250e-6");
  EXPECT_EQ(enc(500), "5e-4");
  EXPECT_EQ(enc(2500), "25e-4");
  EXPECT_EQ(enc(1250), "125e-5");
  EXPECT_EQ(enc(333), "none");
  EXPECT_EQ(enc(0), "none");
}

TEST(BootSequence, pdo_cob_ids_keep_the_drives_bit_30_and_change_only_bit_31) {
  test::FakeDrive d;
  // A drive whose TPDO1 COB-ID carries bit 30 (no RTR) by default, as an EPOS4's does.
  OdEntry* c = d.od.find(0x1800, 1);
  c->raw = c->default_raw = 0x40000185u;
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  ASSERT_TRUE(r.ok) << r.message(5);
  std::vector<std::uint32_t> tpdo1, rpdo1;
  for (const auto& f : io.sent) {
    if (f.id != 0x605 || f.data[0] != 0x23 || f.data[3] != 1) continue;
    const std::uint32_t v = std::uint32_t{f.data[4]} | (std::uint32_t{f.data[5]} << 8) | (std::uint32_t{f.data[6]} << 16) |
                            (std::uint32_t{f.data[7]} << 24);
    if (f.data[1] == 0x00 && f.data[2] == 0x18) tpdo1.push_back(v);
    if (f.data[1] == 0x00 && f.data[2] == 0x14) rpdo1.push_back(v);
  }
  EXPECT_EQ(tpdo1, (std::vector<std::uint32_t>{0xC0000185u, 0x40000185u}));
  EXPECT_EQ(rpdo1, (std::vector<std::uint32_t>{0x80000205u, 0x00000205u}));
  EXPECT_EQ(d.od.find(0x1800, 1)->raw, 0x40000185u);
  // The COB-ID is read before it is written.
  EXPECT_LT(index_of(io.sent, "605#4000180100000000"), index_of(io.sent, "605#23001801850100C0"));
}

TEST(BootSequence, sync_tpdo_inhibit_time_and_event_timer_are_zeroed_while_the_pdo_is_disabled) {
  test::FakeDrive d;
  d.od.add_var(0x1800, 3, "Inhibit time", DataType::unsigned16, Access::read_write, 100);
  d.od.add_var(0x1800, 5, "Event timer", DataType::unsigned16, Access::read_write, 20);
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, BootConfig::default_cst(5));
  ASSERT_TRUE(r.ok) << r.message(5);
  EXPECT_EQ(d.od.find(0x1800, 3)->raw, 0u);
  EXPECT_EQ(d.od.find(0x1800, 5)->raw, 0u);
  const std::size_t off = index_of(io.sent, "605#2300180185010080"), inhibit = index_of(io.sent, "605#2B00180300000000"),
                    timer = index_of(io.sent, "605#2B00180500000000"), on = index_of(io.sent, "605#2300180185010000");
  ASSERT_LT(on, io.sent.size());
  EXPECT_LT(off, inhibit);
  EXPECT_LT(inhibit, timer);
  EXPECT_LT(timer, on);
}

TEST(BootSequence, without_an_eds_optional_objects_the_drive_lacks_are_skipped_with_a_log_line) {
  test::FakeDrive d;  // no 0x1800:03/:05, no 0x60C2, no 0x6072
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.max_torque_permille = 1000;
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_TRUE(r.ok) << r.message(5);
  for (const char* o : {"0x1800:03", "0x1800:05", "0x60C2:01", "0x60C2:02", "0x6072:00"}) {
    bool logged = false;
    for (const auto& l : r.log) logged = logged || l.rfind(std::string(o) + " absent on the drive: not written (abort 0x06", 0) == 0;
    EXPECT_TRUE(logged) << o;
  }
  EXPECT_EQ(index_of(io.sent, "605#4072600000000000"), io.sent.size()) << "no read-back of a skipped 0x6072";
}

TEST(BootSequence, with_an_eds_absent_objects_are_not_written_and_each_is_logged) {
  test::FakeDrive d;
  d.od.add_var(0x6072, 0, "Max torque", DataType::unsigned16, Access::read_write, 1000);
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.max_torque_permille = 1000;
  cfg.eds_known = true;
  cfg.eds_name = "drive.eds";
  cfg.absent = {{0x1006, 0}, {0x1800, 3}, {0x1800, 5}, {0x60C2, 1}, {0x60C2, 2}};
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_TRUE(r.ok) << r.message(5);
  for (const auto& f : io.sent) {
    if (f.id != 0x605) continue;
    const unsigned idx = f.data[1] | (unsigned{f.data[2]} << 8);
    EXPECT_NE(idx, 0x1006u) << C(f);
    EXPECT_NE(idx, 0x60C2u) << C(f);
    EXPECT_FALSE(idx == 0x1800u && (f.data[3] == 3 || f.data[3] == 5)) << C(f);
  }
  for (const char* o : {"0x1006:00", "0x1800:03", "0x1800:05", "0x60C2:01", "0x60C2:02"})
    EXPECT_NE(std::find(r.log.begin(), r.log.end(), std::string(o) + " absent in drive.eds: not written"), r.log.end())
        << o;
  // An object the EDS has must be there: its abort fails the boot.
  test::FakeDrive bare;
  test::FakeBusIo io2(bare);
  const BootResult r2 = run_boot_non_rt(io2, cfg);
  ASSERT_FALSE(r2.ok);
  EXPECT_EQ(r2.error.sdo.index, 0x6072);
}

TEST(BootSequence, max_torque_is_written_and_a_drive_that_reads_back_less_is_refused_naming_both) {
  {
    test::FakeDrive d;
    d.od.add_var(0x6072, 0, "Max torque", DataType::unsigned16, Access::read_write, 100);
    test::FakeBusIo io(d);
    auto cfg = BootConfig::default_cst(5);
    cfg.max_torque_permille = 2800;
    const BootResult r = run_boot_non_rt(io, cfg);
    ASSERT_TRUE(r.ok) << r.message(5);
    EXPECT_EQ(d.od.find(0x6072, 0)->raw, 2800u);
    EXPECT_LT(index_of(io.sent, "605#2B726000F00A0000"), index_of(io.sent, "605#4072600000000000"));
  }
  test::FakeDrive d;
  // A drive that keeps its own limit of 1000 per mille.
  auto& mt = d.od.add_var(0x6072, 0, "Max torque", DataType::unsigned16, Access::read_write, 100);
  mt.after_write = [](OdEntry& e) { e.raw = std::min<std::uint64_t>(e.raw, 1000); };
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.max_torque_permille = 2800;
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.step_what, "read back max torque 0x6072:00");
  EXPECT_NE(r.message(5).find("read back 1000 after writing 2800"), std::string::npos) << r.message(5);
  EXPECT_EQ(index_of(io.sent, "000#0105"), io.sent.size()) << "the node is not started";
}

TEST(BootSequence, configured_sdo_writes_go_after_the_mapping_in_order_and_an_abort_names_the_entry) {
  test::FakeDrive d;
  d.od.add_var(0x2000, 1, "Vendor parameter", DataType::unsigned32, Access::read_write, 0);
  d.od.add_var(0x2000, 2, "Vendor status", DataType::unsigned16, Access::read_only, 0);
  test::FakeBusIo io(d);
  auto cfg = BootConfig::default_cst(5);
  cfg.sdo_writes.push_back({0x2000, 1, {0x10, 0x27, 0, 0}, 10000, "axes[0].sdo[0] (drive.yaml:40)"});
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_TRUE(r.ok) << r.message(5);
  EXPECT_EQ(d.od.find(0x2000, 1)->raw, 10000u);
  const std::size_t w = index_of(io.sent, "605#2300200110270000");
  EXPECT_LT(index_of(io.sent, "605#2F00180201000000"), w) << "after the PDO mapping";
  EXPECT_LT(w, index_of(io.sent, "605#23061000E8030000")) << "before 0x1006";
  // A read-only object: the boot fails naming the entry, its line, the object and the abort.
  cfg.sdo_writes.push_back({0x2000, 2, {1, 0}, 1, "axes[0].sdo[1] (drive.yaml:41)"});
  test::FakeBusIo io2(d);
  const BootResult r2 = run_boot_non_rt(io2, cfg);
  ASSERT_FALSE(r2.ok);
  EXPECT_NE(r2.message(5).find("'axes[0].sdo[1] (drive.yaml:41) 0x2000:02 = 1': SDO node 5 0x2000:02: abort 0x06010002 "
                               "(attempt to write a read only object)"),
            std::string::npos)
      << r2.message(5);
}

}  // namespace hdtorque::canopen
