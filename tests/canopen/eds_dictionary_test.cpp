// dictionary_from_eds_non_rt: the object dictionary a vendor EDS describes, as an SDO server sees it.
#include "drivers/canopen/eds_dictionary.h"

#include <gtest/gtest.h>

#include <array>
#include <string>

namespace hdtorque::canopen {
namespace {

EdsDictionary load(const char* file, std::uint8_t node) {
  return dictionary_from_eds_non_rt(parse_eds_file(std::string(HDT_SOURCE_DIR) + "/tests/data/eds/" + file), node);
}

SdoAbort write_u32(ObjectDictionary& od, std::uint16_t i, std::uint8_t s, std::uint32_t v) {
  const std::array<std::uint8_t, 4> b{static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
                                      static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 24)};
  return od.write(i, s, b);
}

TEST(EdsDictionary, objects_absent_from_the_file_are_absent_and_node_id_expressions_are_resolved) {
  EdsDictionary d = load("epos4_cst.eds", 5);
  EXPECT_TRUE(d.skipped.empty()) << d.skipped.front();
  EXPECT_FALSE(d.od.has_index(0x1006));  // no communication cycle period on this drive
  EXPECT_FALSE(d.od.has_index(0x1019));
  EXPECT_EQ(write_u32(d.od, 0x1006, 0, 1000), SdoAbort::no_object);
  const OdEntry* cob = d.od.find(0x1800, 1);
  ASSERT_NE(cob, nullptr);
  EXPECT_EQ(cob->raw, 0x40000185u);  // $NODEID+0x40000180, reserved bit 30 set by default
  const OdEntry* rated = d.od.find(0x6076, 0);
  ASSERT_NE(rated, nullptr);
  EXPECT_EQ(rated->raw, 0u);
  EXPECT_EQ(rated->type, DataType::unsigned32);
  EXPECT_TRUE(access_writable(rated->access));
}

TEST(EdsDictionary, access_types_and_sizes_of_the_file_are_enforced_by_sdo_writes) {
  EdsDictionary d = load("c5e_cst.eds", 3);
  EXPECT_EQ(write_u32(d.od, 0x6041, 0, 0), SdoAbort::read_only);         // statusword ro
  EXPECT_EQ(write_u32(d.od, 0x6072, 0, 1000), SdoAbort::type_length);    // U16 written with 4 bytes
  const std::array<std::uint8_t, 2> v{0xE8, 0x03};
  EXPECT_EQ(d.od.write(0x6072, 0, v), SdoAbort::none);
  EXPECT_EQ(d.od.find(0x6072, 0)->raw, 1000u);
  const OdEntry* dt = d.od.find(0x1000, 0);
  ASSERT_NE(dt, nullptr);
  EXPECT_EQ(dt->raw, 0x00060192u);
  EXPECT_TRUE(d.od.find(0x6071, 0)->pdo_mappable);
}

TEST(EdsDictionary, an_unsupported_data_type_is_left_out_with_a_line_naming_it) {
  const EdsFile e = parse_eds_string(
      "[1000]\nParameterName=Device type\nObjectType=0x7\nDataType=0x0007\nAccessType=ro\nDefaultValue=0x192\n"
      "[2000]\nParameterName=Odd\nObjectType=0x7\nDataType=0x0010\nAccessType=rw\nDefaultValue=0\n",
      "odd.eds");
  EdsDictionary d = dictionary_from_eds_non_rt(e, 1);
  ASSERT_EQ(d.skipped.size(), 1u);
  EXPECT_NE(d.skipped[0].find("0x2000:00"), std::string::npos) << d.skipped[0];
  EXPECT_NE(d.skipped[0].find("0x0010"), std::string::npos) << d.skipped[0];
  EXPECT_TRUE(d.od.has_index(0x1000));
  EXPECT_FALSE(d.od.has_index(0x2000));
}

}  // namespace
}  // namespace hdtorque::canopen
