// PDO mapping pack/unpack and the device-side re-mapping rules of CiA 301.
#include <gtest/gtest.h>

#include "drivers/canopen/device_pdo.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/sdo_server.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::C;
using test::F;

TEST(PdoMapping, entry_encoding_is_index_subindex_bits) {
  EXPECT_EQ(encode_map_entry({0x6040, 0, 16}), 0x60400010u);
  EXPECT_EQ(encode_map_entry({0x1018, 4, 32}), 0x10180420u);
  EXPECT_EQ(decode_map_entry(0x60640020u), (PdoMapEntry{0x6064, 0, 32}));
}

TEST(PdoMapping, tpdo1_layout_packs_little_endian_back_to_back) {
  PdoMapping m;
  m.add(0x6041, 0, 16);
  m.add(0x2001, 0, 16);
  m.add(0x6064, 0, 32);
  ASSERT_TRUE(m.valid());
  EXPECT_EQ(m.frame_length(), 8);
  const std::uint64_t v[] = {0x0637, static_cast<std::uint16_t>(-250), static_cast<std::uint32_t>(-123456)};
  can::CanFrame f;
  f.id = 0x185;
  ASSERT_TRUE(pdo_pack(m, v, f));
  EXPECT_EQ(C(f), "185#370606FFC01DFEFF");
  std::uint64_t out[3];
  ASSERT_TRUE(pdo_unpack(m, f, out));
  EXPECT_EQ(out[0], 0x0637u);
  EXPECT_EQ(sign_extend(out[1], 16), -250);
  EXPECT_EQ(sign_extend(out[2], 32), -123456);
}

TEST(PdoMapping, bit_fields_and_wrong_length_frames) {
  PdoMapping m;
  m.add(0x2000, 1, 1);
  m.add(0x2000, 2, 3);
  m.add(0x2000, 3, 12);
  EXPECT_EQ(m.frame_length(), 2);
  const std::uint64_t v[] = {1, 5, 0xABC};
  can::CanFrame f;
  ASSERT_TRUE(pdo_pack(m, v, f));
  EXPECT_EQ(f.len, 2);
  EXPECT_EQ(f.data[0], 0xCB);  // 1 | 5<<1 | 0xC<<4
  EXPECT_EQ(f.data[1], 0xAB);
  std::uint64_t out[3] = {9, 9, 9};
  can::CanFrame shorter = f;
  shorter.len = 1;
  EXPECT_FALSE(pdo_unpack(m, shorter, out));
  EXPECT_EQ(out[0], 9u);  // nothing written
  can::CanFrame longer = f;
  longer.len = 3;
  EXPECT_FALSE(pdo_unpack(m, longer, out));
  ASSERT_TRUE(pdo_unpack(m, f, out));
  EXPECT_EQ(out[2], 0xABCu);
  EXPECT_EQ(sign_extend(0xABC, 12), 0xABC - 4096);
}

TEST(PdoMapping, invalid_mappings_are_refused) {
  PdoMapping m;
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(m.add(0x2000, static_cast<std::uint8_t>(i), 16));
  EXPECT_FALSE(m.add(0x2000, 9, 8));
  EXPECT_FALSE(m.valid());  // 128 bits
  can::CanFrame f;
  const std::uint64_t v[8] = {};
  EXPECT_FALSE(pdo_pack(m, v, f));
  PdoMapping z;
  z.add(0x2000, 0, 0);
  EXPECT_FALSE(z.valid());
}

namespace {

struct DeviceFixture : ::testing::Test {
  ObjectDictionary od;
  DevicePdos pdos{od, 5};
  SdoServer srv{od, 5};
  void SetUp() override {
    od.add_var(0x6040, 0, "Controlword", DataType::unsigned16, Access::read_write_write, 0, true);
    od.add_var(0x6071, 0, "Target torque", DataType::integer16, Access::read_write_write, 0, true);
    od.add_var(0x6041, 0, "Statusword", DataType::unsigned16, Access::read_only, 0x0250, true);
    od.add_var(0x6064, 0, "Position actual value", DataType::integer32, Access::read_only, 0, true);
    od.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, 0x00020192);
    PdoConfig r;
    r.direction = PdoDirection::rpdo;
    r.number = 1;
    r.mapping.add(0x6040, 0, 16);
    r.mapping.add(0x6071, 0, 16);
    pdos.add(r);
    PdoConfig t;
    t.direction = PdoDirection::tpdo;
    t.number = 1;
    t.mapping.add(0x6041, 0, 16);
    t.mapping.add(0x6064, 0, 32);
    pdos.add(t);
  }
  std::string ask(const std::string& req) {
    auto r = srv.on_frame(F(req), 0);
    return r ? C(*r) : std::string("(none)");
  }
};

using DevicePdoTest = DeviceFixture;

}  // namespace

TEST_F(DevicePdoTest, defaults_use_predefined_cob_ids_and_move_values) {
  EXPECT_EQ(ask("605#4000140100000000"), "585#4300140105020000");  // 0x1400:01 = 0x205
  EXPECT_EQ(ask("605#4000180100000000"), "585#4300180185010000");  // 0x1800:01 = 0x185
  EXPECT_EQ(ask("605#4000160100000000"), "585#4300160110004060");  // 0x1600:01 = 0x60400010
  EXPECT_TRUE(pdos.is_rpdo(F("205#0F00E803")));
  EXPECT_EQ(pdos.apply_rpdo_from_rt(F("205#0F00E803")), PdoRxResult::applied);
  EXPECT_EQ(od.find(0x6040, 0)->raw, 0x0Fu);
  EXPECT_EQ(od.find(0x6071, 0)->get_signed(), 1000);
  EXPECT_EQ(pdos.apply_rpdo_from_rt(F("205#0F00E8")), PdoRxResult::length_error);
  EXPECT_EQ(pdos.apply_rpdo_from_rt(F("206#0F00E803")), PdoRxResult::not_mine);
  od.find(0x6041, 0)->set_raw(0x0637);
  od.find(0x6064, 0)->set_raw(static_cast<std::uint32_t>(-2));
  can::CanFrame out[4];
  EXPECT_EQ(pdos.on_sync_from_rt(out), 1u);
  EXPECT_EQ(C(out[0]), "185#3706FEFFFFFF");
}

TEST_F(DevicePdoTest, remapping_in_cia_order_is_accepted_and_takes_effect) {
  // disable, clear count, entries, count, enable, transmission type (what the master's boot does)
  EXPECT_EQ(ask("605#2300180185010080"), "585#6000180100000000");
  EXPECT_EQ(ask("605#2F001A0000000000"), "585#60001A0000000000");
  EXPECT_EQ(ask("605#23001A0110004160"), "585#60001A0100000000");
  EXPECT_EQ(ask("605#23001A0210007160"), "585#60001A0200000000");  // 0x6071 is rww: not readable? it is
  EXPECT_EQ(ask("605#23001A0320006460"), "585#60001A0300000000");
  EXPECT_EQ(ask("605#2F001A0003000000"), "585#60001A0000000000");
  EXPECT_EQ(ask("605#2300180185010000"), "585#6000180100000000");
  EXPECT_EQ(ask("605#2F00180202000000"), "585#6000180200000000");  // every 2nd SYNC
  PdoConfig cur;
  ASSERT_TRUE(pdos.current(PdoDirection::tpdo, 1, cur));
  EXPECT_EQ(cur.mapping.count, 3);
  EXPECT_EQ(cur.transmission_type, 2);
  can::CanFrame out[2];
  EXPECT_EQ(pdos.on_sync_from_rt(out), 0u);
  EXPECT_EQ(pdos.on_sync_from_rt(out), 1u);
  EXPECT_EQ(out[0].len, 8);
}

TEST_F(DevicePdoTest, remapping_rules_are_enforced_with_cia_abort_codes) {
  // mapping count while the PDO is valid: 0x08000022
  EXPECT_EQ(ask("605#2F00160000000000"), "585#8000160022000008");
  // mapping entry while valid: 0x08000022
  EXPECT_EQ(ask("605#2300160110004060"), "585#8000160122000008");
  // change COB-ID while valid: 0x06090030
  EXPECT_EQ(ask("605#2300140106020000"), "585#8000140130000906");
  // 29-bit frame bit: 0x06090030
  EXPECT_EQ(ask("605#2300140105020020"), "585#8000140130000906");
  // disable, clear, then map a missing object, an unmappable object, a wrong length
  EXPECT_EQ(ask("605#2300140105020080"), "585#6000140100000000");
  EXPECT_EQ(ask("605#2F00160000000000"), "585#6000160000000000");
  EXPECT_EQ(ask("605#2300160110007760"), "585#6000160100000000");  // entry itself is just stored
  EXPECT_EQ(ask("605#2F00160001000000"), "585#8000160000000206");  // 0x6077 missing: 0x06020000
  EXPECT_EQ(ask("605#2300160120000010"), "585#6000160100000000");  // 0x1000 not mappable
  EXPECT_EQ(ask("605#2F00160001000000"), "585#8000160041000406");  // 0x06040041
  EXPECT_EQ(ask("605#2300160120004060"), "585#6000160100000000");  // 0x6040 with 32 bits
  EXPECT_EQ(ask("605#2F00160001000000"), "585#8000160041000406");
  EXPECT_EQ(ask("605#2300160110004160"), "585#6000160100000000");  // 0x6041 is ro: not for an RPDO
  EXPECT_EQ(ask("605#2F00160001000000"), "585#8000160041000406");
  EXPECT_EQ(ask("605#2F00160009000000"), "585#8000160042000406");  // 9 entries: 0x06040042
  // entry while count != 0
  EXPECT_EQ(ask("605#2300160110004060"), "585#6000160100000000");
  EXPECT_EQ(ask("605#2F00160001000000"), "585#6000160000000000");
  EXPECT_EQ(ask("605#2300160210007160"), "585#8000160222000008");
  // transmission types 241..251 reserved
  EXPECT_EQ(ask("605#2F001402F1000000"), "585#8000140230000906");
  // disabled RPDO frames are reported, not applied
  EXPECT_EQ(pdos.apply_rpdo_from_rt(F("205#0F00")), PdoRxResult::disabled);
  EXPECT_FALSE(pdos.is_rpdo(F("205#0F00")));
}

TEST_F(DevicePdoTest, reset_to_defaults_restores_mapping_after_refresh) {
  EXPECT_EQ(ask("605#2300140105020080"), "585#6000140100000000");
  EXPECT_FALSE(pdos.is_rpdo(F("205#0F00E803")));
  od.reset_to_defaults(0x1000, 0x1FFF);
  pdos.refresh();
  EXPECT_TRUE(pdos.is_rpdo(F("205#0F00E803")));
}

}  // namespace hdtorque::canopen

namespace hdtorque::canopen {

// A TPDO whose objects exist already (as an EDS gives them): 2 mapping sub-indices, inhibit time.
struct AttachedFixture : ::testing::Test {
  ObjectDictionary od;
  void SetUp() override {
    od.add_var(0x6041, 0, "Statusword", DataType::unsigned16, Access::read_only, 0x0237, true);
    od.add_var(0x6064, 0, "Position actual value", DataType::integer32, Access::read_only, 7, true);
    od.add_var(0x6077, 0, "Torque actual value", DataType::integer16, Access::read_only, 0, true);
    od.add_var(0x1800, 0, "Highest sub-index", DataType::unsigned8, Access::read_only, 3);
    od.add_var(0x1800, 1, "COB-ID", DataType::unsigned32, Access::read_write, 0x40000185);
    od.add_var(0x1800, 2, "Transmission type", DataType::unsigned8, Access::read_write, 1);
    od.add_var(0x1800, 3, "Inhibit time", DataType::unsigned16, Access::read_write, 100);  // 10 ms
    od.add_var(0x1A00, 0, "Number of mapped objects", DataType::unsigned8, Access::read_write, 1);
    od.add_var(0x1A00, 1, "Mapped object 1", DataType::unsigned32, Access::read_write, 0x60410010);
    od.add_var(0x1A00, 2, "Mapped object 2", DataType::unsigned32, Access::read_write, 0);
  }
  static std::array<std::uint8_t, 1> u8(std::uint8_t v) { return {v}; }
  static std::array<std::uint8_t, 2> u16(std::uint16_t v) {
    return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8)};
  }
  static std::array<std::uint8_t, 4> u32(std::uint32_t v) {
    return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8), static_cast<std::uint8_t>(v >> 16),
            static_cast<std::uint8_t>(v >> 24)};
  }
};

TEST_F(AttachedFixture, attached_pdo_keeps_the_files_capacity_cob_id_bits_and_inhibit_rule) {
  DevicePdos pdos(od, 5);
  ASSERT_TRUE(pdos.attach(PdoDirection::tpdo, 1));
  EXPECT_FALSE(pdos.attach(PdoDirection::tpdo, 2));  // no 0x1801 / 0x1A01
  std::array<can::CanFrame, 4> out{};
  ASSERT_EQ(pdos.on_sync_from_rt(out, 0), 1u);  // valid by default, bit 30 kept
  EXPECT_EQ(out[0].id, 0x185u);
  EXPECT_EQ(od.find(0x1800, 1)->raw, 0x40000185u);
  // Inhibit time may not change while valid; mapping count above the 2 sub-indices is refused.
  EXPECT_EQ(od.write(0x1800, 3, u16(0)), SdoAbort::value_range);
  EXPECT_EQ(od.write(0x1800, 1, u32(0xC0000185)), SdoAbort::none);
  EXPECT_EQ(od.write(0x1A00, 0, u8(0)), SdoAbort::none);
  EXPECT_EQ(od.write(0x1A00, 2, u32(0x60640020)), SdoAbort::none);
  EXPECT_EQ(od.write(0x1A00, 0, u8(3)), SdoAbort::pdo_length);
  EXPECT_EQ(od.write(0x1A00, 0, u8(2)), SdoAbort::none);
  EXPECT_EQ(od.write(0x1800, 1, u32(0x40000185)), SdoAbort::none);
  // Inhibit kept only when asked for: off, every SYNC; on, 10 ms between two transmissions.
  EXPECT_EQ(pdos.on_sync_from_rt(out, 1'000'000), 1u);
  EXPECT_EQ(out[0].len, 6u);
  pdos.set_sync_inhibit(true);
  EXPECT_EQ(pdos.on_sync_from_rt(out, 2'000'000), 0u);  // 1 ms after the last one
  EXPECT_EQ(pdos.on_sync_from_rt(out, 10'999'999), 0u);
  EXPECT_EQ(pdos.on_sync_from_rt(out, 11'000'000), 1u);
  EXPECT_EQ(pdos.on_sync_from_rt(out, 12'000'000), 0u);
}

}  // namespace hdtorque::canopen
