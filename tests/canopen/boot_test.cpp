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
      {"605#2300140105020080", ""},                      // RPDO1 COB-ID 0x205 | disabled
      {"605#2F00160000000000", ""},                      // 0x1600:00 = 0
      {"605#2300160110004060", ""},                      // 0x6040:00, 16 bit
      {"605#2300160210007160", ""},                      // 0x6071:00, 16 bit
      {"605#2F00160002000000", ""},                      // 0x1600:00 = 2
      {"605#2300140105020000", ""},                      // enable
      {"605#2F00140201000000", ""},                      // transmission type 1
      {"605#2300180185010080", ""},                      // TPDO1 COB-ID 0x185 | disabled
      {"605#2F001A0000000000", ""},
      {"605#23001A0110004160", ""},                      // 0x6041:00, 16
      {"605#23001A0210001021", ""},                      // 0x2110:00, 16
      {"605#23001A0320006460", ""},                      // 0x6064:00, 32
      {"605#2F001A0003000000", ""},
      {"605#2300180185010000", ""},
      {"605#2F00180201000000", ""},
      {"605#23061000E8030000", ""},                      // 0x1006 = 1000 us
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
  ASSERT_EQ(seq.status(), BootSequence::Status::Done) << seq.error().message(5);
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
    else if (c.rfind("605#2", 0) == 0) seq.on_frame(F(ack(c)), now);
  }
  ASSERT_EQ(seq.status(), BootSequence::Status::Done) << seq.error().message(5);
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
  EXPECT_EQ(d.nmt.state(), NmtState::Operational);
  EXPECT_EQ(d.od.find(0x1017, 0)->raw, 100u);
  EXPECT_EQ(d.od.find(0x6061, 0)->raw, 10u);
  PdoConfig tp;
  ASSERT_TRUE(d.pdos.current(PdoDirection::Tpdo, 1, tp));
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
  EXPECT_NE(d.nmt.state(), NmtState::Operational);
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
  EXPECT_EQ(r.error.sdo.code, SdoAbort::ValueRange);
  EXPECT_EQ(r.error.sdo.index, 0x6060);
  EXPECT_EQ(r.message(5),
            "boot node 5: step 22 'set mode of operation 0x6060:00 = 9': SDO node 5 0x6060:00: abort 0x06090030 "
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
  EXPECT_EQ(r.error.sdo.code, SdoAbort::Timeout);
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
  EXPECT_EQ(seq.status(), BootSequence::Status::Running);
  EXPECT_TRUE(seq.on_frame(F("705#00"), 2));
  ASSERT_TRUE(seq.pop_tx(f));
  EXPECT_EQ(C(f), "605#4000100000000000");
  EXPECT_FALSE(seq.on_frame(F("586#4300100092010200"), 3));  // another node's answer
  EXPECT_TRUE(seq.on_frame(F("585#4300100092010200"), 3));
  ASSERT_TRUE(seq.pop_tx(f));
  EXPECT_EQ(C(f), "605#4018100100000000");
}

}  // namespace hdtorque::canopen
