// SDO server on an object dictionary: every answer and abort path, and client <-> server round trips.
#include <gtest/gtest.h>

#include <string>

#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo_server.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::C;
using test::F;

namespace {

ObjectDictionary make_od() {
  ObjectDictionary od;
  od.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, 0x00020192);
  od.add_string(0x1008, 0, "Manufacturer device name", "hd-vdrive virtual drive");
  od.add_var(0x1017, 0, "Producer heartbeat time", DataType::unsigned16, Access::read_write, 0);
  od.add_var(0x1018, 0, "Identity: highest sub-index", DataType::unsigned8, Access::constant, 1);
  od.add_var(0x1018, 1, "Vendor-ID", DataType::unsigned32, Access::read_only, 0x12345678);
  auto& mode = od.add_var(0x6060, 0, "Modes of operation", DataType::integer8, Access::read_write, 0);
  mode.on_write = [](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
    return raw == 10 ? SdoAbort::none : SdoAbort::value_range;
  };
  od.add_var(0x6071, 0, "Target torque", DataType::integer16, Access::read_write_write, 0, true);
  od.set_limits_signed(0x6071, 0, -1000, 1000);
  od.add_var(0x2002, 0, "Write-only command", DataType::unsigned8, Access::write_only, 0);
  auto& locked = od.add_var(0x2003, 0, "Locked while enabled", DataType::unsigned8, Access::read_write, 0);
  locked.on_write = [](const OdEntry&, std::uint64_t, std::span<const std::uint8_t>) {
    return SdoAbort::data_transfer_state;
  };
  OdEntry dom;
  dom.index = 0x2100;
  dom.name = "Domain";
  dom.type = DataType::domain;
  dom.access = Access::read_write;
  od.add(dom);
  return od;
}

struct Fixture : ::testing::Test {
  ObjectDictionary od = make_od();
  SdoServer srv{od, 5};
  std::string ask(const std::string& req, std::int64_t now = 0) {
    auto r = srv.on_frame(F(req), now);
    return r ? C(*r) : std::string("(none)");
  }
};

using SdoServerTest = Fixture;

}  // namespace

TEST_F(SdoServerTest, expedited_upload_of_u32_and_i8) {
  EXPECT_EQ(ask("605#4000100000000000"), "585#4300100092010200");
  EXPECT_EQ(ask("605#4060600000000000"), "585#4F60600000000000");
}

TEST_F(SdoServerTest, segmented_upload_of_a_string_with_size_and_toggle) {
  EXPECT_EQ(ask("605#4008100000000000"), "585#4108100017000000");  // 23 bytes
  EXPECT_EQ(ask("605#6000000000000000"), "585#0068642D76647269");  // "hd-vdri"
  EXPECT_EQ(ask("605#7000000000000000"), "585#107665207669727" "4");  // "ve virt"
  EXPECT_EQ(ask("605#6000000000000000"), "585#0075616C206472" "69");   // "ual dri"
  EXPECT_EQ(ask("605#7000000000000000"), "585#1B76650000000000");      // "ve", t=1 n=5 c=1
  EXPECT_FALSE(srv.in_transfer());
}

TEST_F(SdoServerTest, expedited_download_stores_value_and_answers_0x60) {
  EXPECT_EQ(ask("605#2B17100064000000"), "585#6017100000000000");
  EXPECT_EQ(od.find(0x1017, 0)->raw, 100u);
  EXPECT_EQ(ask("605#2F6060000A000000"), "585#6060600000000000");
  EXPECT_EQ(od.find(0x6060, 0)->get_signed(), 10);
}

TEST_F(SdoServerTest, expedited_download_without_size_uses_the_objects_length) {
  EXPECT_EQ(ask("605#2217100064000000"), "585#6017100000000000");
  EXPECT_EQ(od.find(0x1017, 0)->raw, 100u);
}

TEST_F(SdoServerTest, abort_paths_name_the_cia_code) {
  EXPECT_EQ(ask("605#4000200000000000"), "585#8000200000000206");  // 0x2000 missing: 0x06020000
  EXPECT_EQ(ask("605#4018100500000000"), "585#8018100511000906");  // 0x1018:05: 0x06090011
  EXPECT_EQ(ask("605#2300100001000000"), "585#8000100002000106");  // write ro: 0x06010002
  EXPECT_EQ(ask("605#4002200000000000"), "585#8002200001000106");  // read wo: 0x06010001
  EXPECT_EQ(ask("605#2317100064000000"), "585#8017100010000706");  // 4 bytes to U16: 0x06070010
  EXPECT_EQ(ask("605#2F6060000B000000"), "585#8060600030000906");  // hook refuses 11: 0x06090030
  EXPECT_EQ(ask("605#2B716000E9030000"), "585#8071600031000906");  // 1001 > 1000: 0x06090031
  EXPECT_EQ(ask("605#2B71600017FC0000"), "585#8071600032000906");  // -1001: 0x06090032
  EXPECT_EQ(ask("605#2F03200001000000"), "585#8003200022000008");  // state: 0x08000022
  EXPECT_EQ(ask("605#E000000000000000"), "585#8000000001000405");  // ccs 7: 0x05040001
  EXPECT_EQ(ask("605#C000100000000000"), "585#8000100001000405");  // block download: 0x05040001
  EXPECT_EQ(ask("605#6000000000000000"), "585#8003200001000405");  // segment without transfer (last initiate)
  EXPECT_EQ(ask("605#40001000"), "585#8000000001000405");          // 4-byte request
  EXPECT_EQ(srv.aborts_sent(), 13u);
  EXPECT_EQ(od.find(0x6060, 0)->raw, 0u);  // nothing refused was stored
}

TEST_F(SdoServerTest, segmented_download_collects_then_writes_once) {
  EXPECT_EQ(ask("605#210021000A000000"), "585#6000210000000000");
  EXPECT_EQ(ask("605#0030313233343536"), "585#2000000000000000");
  EXPECT_TRUE(od.find(0x2100, 0)->bytes.empty());
  EXPECT_EQ(ask("605#1937383900000000"), "585#3000000000000000");  // t=1 n=4 c=1
  const auto& b = od.find(0x2100, 0)->bytes;
  EXPECT_EQ(std::string(b.begin(), b.end()), "0123456789");
}

TEST_F(SdoServerTest, segmented_download_toggle_error_and_size_mismatch) {
  EXPECT_EQ(ask("605#210021000A000000"), "585#6000210000000000");
  EXPECT_EQ(ask("605#1030313233343536"), "585#8000210000000305");  // toggle 1 first: 0x05030000
  EXPECT_FALSE(srv.in_transfer());
  EXPECT_EQ(ask("605#2100210005000000"), "585#6000210000000000");  // 5 indicated
  EXPECT_EQ(ask("605#0030313233343536"), "585#8000210012000706");  // 7 > 5: 0x06070012
  EXPECT_EQ(ask("605#2117100005000000"), "585#8017100010000706");  // 5 bytes for a U16: 0x06070010
}

TEST_F(SdoServerTest, abandoned_segmented_transfer_times_out_and_client_abort_ends_it) {
  EXPECT_EQ(ask("605#2100210014000000", 0), "585#6000210000000000");
  EXPECT_FALSE(srv.poll(999'999'999));
  auto r = srv.poll(1'000'000'000);
  ASSERT_TRUE(r);
  EXPECT_EQ(C(*r), "585#8000210000000405");
  EXPECT_EQ(ask("605#2100210014000000", 2'000'000'000), "585#6000210000000000");
  EXPECT_EQ(ask("605#8000210000000008", 2'000'000'001), "(none)");
  EXPECT_FALSE(srv.in_transfer());
}

TEST_F(SdoServerTest, ignores_other_nodes_and_is_silent_when_disabled) {
  EXPECT_EQ(ask("606#4000100000000000"), "(none)");
  EXPECT_EQ(ask("585#4000100000000000"), "(none)");
  srv.set_enabled(false);
  EXPECT_EQ(ask("605#4000100000000000"), "(none)");
}

TEST(SdoRoundTrip, client_and_server_agree_on_every_length_from_1_to_300_bytes) {
  ObjectDictionary od;
  OdEntry dom;
  dom.index = 0x2100;
  dom.name = "Domain";
  dom.type = DataType::domain;
  dom.access = Access::read_write;
  od.add(dom);
  SdoServer srv(od, 9);
  SdoClient cli(9, 1'000'000);
  for (std::size_t n = 1; n <= 300; ++n) {
    std::vector<std::uint8_t> v(n);
    for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(i * 7 + n);
    cli.start_download(0x2100, 0, v, 0);
    can::CanFrame f;
    int frames = 0;
    while (cli.pop_tx(f)) {
      ++frames;
      auto r = srv.on_frame(f, 0);
      ASSERT_TRUE(r);
      cli.on_frame(*r, 0);
    }
    ASSERT_EQ(cli.status(), SdoClient::Status::done) << n;
    EXPECT_EQ(od.find(0x2100, 0)->bytes, v) << n;
    EXPECT_EQ(frames, n <= 4 ? 1 : 1 + static_cast<int>((n + 6) / 7)) << n;
    cli.start_upload(0x2100, 0, 0);
    while (cli.pop_tx(f)) {
      auto r = srv.on_frame(f, 0);
      ASSERT_TRUE(r);
      cli.on_frame(*r, 0);
    }
    ASSERT_EQ(cli.status(), SdoClient::Status::done) << n;
    EXPECT_TRUE(std::equal(v.begin(), v.end(), cli.data().begin(), cli.data().end())) << n;
  }
}

}  // namespace hdtorque::canopen
