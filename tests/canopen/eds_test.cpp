#include <gtest/gtest.h>

#include "drivers/canopen/eds.h"

namespace hdtorque::canopen {

namespace {
const char* kEds = R"([FileInfo]
FileName=test.eds

[MandatoryObjects]
SupportedObjects=2
1=0x1000
2=0x1018

[OptionalObjects]
SupportedObjects=1
1=0x6060

[1000]
ParameterName=Device type
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x00020192
PDOMapping=0

[1018]
ParameterName=Identity object
ObjectType=0x9
SubNumber=2

[1018sub0]
ParameterName=Highest sub-index supported
ObjectType=0x7
DataType=0x0005
AccessType=const
DefaultValue=1
PDOMapping=0

[1018sub1]
ParameterName=Vendor-ID
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x12345678
PDOMapping=0

[6060]
ParameterName=Modes of operation
ObjectType=0x7
DataType=0x0002
AccessType=rw
DefaultValue=0
PDOMapping=1
LowLimit=-128
HighLimit=127
)";

ObjectDictionary matching_od() {
  ObjectDictionary od;
  od.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, 0x00020192);
  od.add_var(0x1018, 0, "Identity", DataType::unsigned8, Access::constant, 1);
  od.add_var(0x1018, 1, "Vendor-ID", DataType::unsigned32, Access::read_only, 0x12345678);
  od.add_var(0x6060, 0, "Modes of operation", DataType::integer8, Access::read_write, 0, true);
  return od;
}
}  // namespace

TEST(Eds, parses_sections_objects_and_lists) {
  const EdsFile e = parse_eds_string(kEds, "test.eds");
  EXPECT_EQ(e.listed_objects.size(), 3u);
  const EdsObject* o = e.find(0x1018, 1);
  ASSERT_NE(o, nullptr);
  EXPECT_EQ(o->name, "Vendor-ID");
  EXPECT_EQ(o->data_type, 0x0007);
  EXPECT_EQ(o->line, 34);
  EXPECT_EQ(e.find(0x6060, 0)->access, "rw");
  EXPECT_TRUE(e.find(0x6060, 0)->pdo_mapping);
  EXPECT_EQ(e.sections.at("FileInfo").at("filename"), "test.eds");
}

TEST(Eds, numbers_in_every_eds_notation) {
  EXPECT_EQ(parse_eds_number("0x1A"), 26);
  EXPECT_EQ(parse_eds_number("26"), 26);
  EXPECT_EQ(parse_eds_number("032"), 26);
  EXPECT_EQ(parse_eds_number("-5"), -5);
  EXPECT_EQ(parse_eds_number("$NODEID+0x180", 5), 0x185);
  EXPECT_EQ(parse_eds_number("$NODEID", 5), 5);
  EXPECT_FALSE(parse_eds_number("abc"));
  EXPECT_FALSE(parse_eds_number("0x"));
  EXPECT_FALSE(parse_eds_number(""));
}

TEST(Eds, a_matching_dictionary_has_no_problems) {
  const EdsFile e = parse_eds_string(kEds, "test.eds");
  const auto p = check_against_eds(matching_od(), e, 5);
  EXPECT_TRUE(p.empty()) << (p.empty() ? "" : p[0]);
}

TEST(Eds, every_difference_is_reported_with_file_line_and_object) {
  const EdsFile e = parse_eds_string(kEds, "test.eds");
  ObjectDictionary od = matching_od();
  od.add_var(0x6060, 0, "Modes of operation", DataType::unsigned8, Access::read_write, 0, true);  // type
  od.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_write, 0x00020191);     // access, default
  od.add_var(0x6061, 0, "Mode display", DataType::integer8, Access::read_only, 0, true);          // missing in EDS
  const auto p = check_against_eds(od, e, 5);
  std::string all;
  for (const auto& s : p) all += s + "\n";
  EXPECT_NE(all.find("test.eds:42: [6060] 'Modes of operation': data type: EDS 0x0002, code UNSIGNED8 (0x0005)"),
            std::string::npos) << all;
  EXPECT_NE(all.find("test.eds:13: [1000] 'Device type': access: EDS ro, code rw"), std::string::npos) << all;
  EXPECT_NE(all.find("test.eds:13: [1000] 'Device type': default: EDS 0x00020192, code 131473"), std::string::npos) << all;
  EXPECT_NE(all.find("[6061sub0] 'Mode display': in code, missing from the EDS"), std::string::npos) << all;
  EXPECT_NE(all.find("[6061]: not listed in Mandatory/Optional/ManufacturerObjects"), std::string::npos) << all;
  ObjectDictionary small;
  small.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, 0x00020192);
  const auto q = check_against_eds(small, e, 5);
  std::string all2;
  for (const auto& s : q) all2 += s + "\n";
  EXPECT_NE(all2.find("test.eds:34: [1018sub1] 'Vendor-ID': in the EDS, missing from the code"), std::string::npos)
      << all2;
}

TEST(Eds, syntax_errors_name_file_and_line) {
  try {
    parse_eds_string("[1000]\nParameterName=x\nDataType=0x0007\nAccessType=rx\n", "bad.eds");
    FAIL() << "no error";
  } catch (const EdsError& e) {
    EXPECT_STREQ(e.what(), "bad.eds:1: [1000]: AccessType 'rx' is not one of ro, wo, rw, rwr, rww, const");
  }
  try {
    parse_eds_string("[1000]\nParameterName=x\nDataType=zz\n", "bad.eds");
    FAIL() << "no error";
  } catch (const EdsError& e) {
    EXPECT_STREQ(e.what(), "bad.eds:3: [1000] datatype: 'zz' is not a number in 0..65535");
  }
  EXPECT_THROW(parse_eds_string("[1000\n", "bad.eds"), EdsError);
  EXPECT_THROW(parse_eds_string("junk\n", "bad.eds"), EdsError);
  EXPECT_THROW(parse_eds_file("/nonexistent/x.eds"), EdsError);
}

// ---- vendor files: each quirk on a small input, then the two fixture drives -------------------

TEST(Eds, dcf_parameter_value_is_preferred_over_the_default) {
  const EdsFile e = parse_eds_string(
      "[1017]\nParameterName=Producer heartbeat time\nDataType=0x0006\nAccessType=rw\nDefaultValue=0\n"
      "ParameterValue=100\n\n[1006]\nParameterName=Cycle\nDataType=0x0007\nAccessType=rw\nDefaultValue=0\n",
      "d.dcf");
  ASSERT_NE(e.find(0x1017, 0), nullptr);
  EXPECT_EQ(e.find(0x1017, 0)->value(), "100");
  EXPECT_EQ(e.find(0x1017, 0)->default_value, "0");
  EXPECT_EQ(e.find(0x1006, 0)->value(), "0");  // no ParameterValue: the default
}

TEST(Eds, nodeid_expressions_in_every_vendor_spelling) {
  EXPECT_EQ(parse_eds_number("$NODEID + 0x180", 5), 0x185);
  EXPECT_EQ(parse_eds_number("$nodeid+0x180", 5), 0x185);
  EXPECT_EQ(parse_eds_number("0x180+$NODEID", 5), 0x185);
  EXPECT_EQ(parse_eds_number("0x40000180 + $NodeId", 5), 0x40000185);
  EXPECT_EQ(parse_eds_number("$NODEID+0xC0000280", 1), 0xC0000281);
  EXPECT_EQ(parse_eds_number("$NODEID+384", 5), 389);
  EXPECT_FALSE(parse_eds_number("$NODEID-1", 5));
  EXPECT_FALSE(parse_eds_number("$NODEID+$NODEID", 5));
  EXPECT_FALSE(parse_eds_number("0x180+$NODEID+1", 5));
  EXPECT_FALSE(parse_eds_number("$NODEID+", 5));
}

TEST(Eds, malformed_numbers_are_not_numbers) {
  EXPECT_FALSE(parse_eds_number("0x-5"));  // the library would read it as a huge value
  EXPECT_FALSE(parse_eds_number("0x 5"));
  EXPECT_FALSE(parse_eds_number("1 2"));
  EXPECT_FALSE(parse_eds_number("09"));    // not octal
  EXPECT_EQ(parse_eds_number("0X1a"), 26);
  EXPECT_EQ(parse_eds_number("-0x10"), -16);
  EXPECT_EQ(parse_eds_number("010"), 8);
  EXPECT_EQ(parse_eds_number("0"), 0);
  EXPECT_EQ(parse_eds_number("0xFFFFFFFF"), 0xFFFFFFFFll);
}

TEST(Eds, compact_sub_obj_makes_sub0_and_the_entries_with_names_and_dcf_values) {
  const EdsFile e = parse_eds_string(
      "[1016]\nParameterName=Consumer heartbeat time\nObjectType=0x8\nDataType=0x0007\nAccessType=rw\n"
      "DefaultValue=0\nPDOMapping=0\nCompactSubObj=3\n\n"
      "[1016Name]\nNrOfEntries=1\n2=Master heartbeat\n\n"
      "[1016Value]\nNrOfEntries=1\n0x3=0x000100C8\n",
      "c.eds");
  const EdsObject* s0 = e.find(0x1016, 0);
  ASSERT_NE(s0, nullptr);
  EXPECT_EQ(s0->data_type, 0x0005);
  EXPECT_EQ(s0->access, "ro");
  EXPECT_EQ(parse_eds_number(s0->value()), 3);
  for (std::uint8_t s = 1; s <= 3; ++s) {
    const EdsObject* o = e.find(0x1016, s);
    ASSERT_NE(o, nullptr) << int(s);
    EXPECT_EQ(o->data_type, 0x0007);
    EXPECT_EQ(o->access, "rw");
    EXPECT_TRUE(o->writable());
  }
  EXPECT_EQ(e.find(0x1016, 1)->name, "Consumer heartbeat time1");
  EXPECT_EQ(e.find(0x1016, 2)->name, "Master heartbeat");
  EXPECT_EQ(e.find(0x1016, 3)->value(), "0x000100C8");
  EXPECT_EQ(e.find(0x1016, 4), nullptr);
  EXPECT_THROW(parse_eds_string("[1016]\nParameterName=x\nObjectType=0x7\nDataType=0x0007\nAccessType=rw\n"
                                "CompactSubObj=2\n"),
               EdsError);  // only an ARRAY can be compact
}

TEST(Eds, record_header_without_object_type_and_odd_optional_keys) {
  // ObjectType missing on a header with SubNumber; vendor keys (ObjFlags, Denotation) ignored;
  // AccessType in capitals; ObjectType in decimal; no DefaultValue, no PDOMapping.
  const EdsFile e = parse_eds_string(
      "[1018]\nParameterName=Identity\nSubNumber=2\n\n"
      "[1018sub0]\nParameterName=Highest sub-index\nObjectType=7\nDataType=5\nAccessType=RO\nDefaultValue=1\n"
      "ObjFlags=1\nDenotation=\n\n"
      "[1018sub1]\nParameterName=Vendor-ID\nDataType=0x7\nAccessType=Const\n",
      "r.eds");
  ASSERT_NE(e.find(0x1018, 1), nullptr);
  EXPECT_EQ(e.find(0x1018, 1)->access, "const");
  EXPECT_EQ(e.find(0x1018, 1)->default_value, "");
  EXPECT_FALSE(e.find(0x1018, 1)->pdo_mapping);
  EXPECT_EQ(e.find(0x1018, 0)->access, "ro");
  EXPECT_EQ(e.find(0x1018, 0)->data_type, 5);
}

TEST(Eds, crlf_comments_and_hex_subindexes) {
  const EdsFile e = parse_eds_string(
      "; vendor header\r\n# another comment\r\n[1A00]\r\nParameterName=TPDO1 mapping\r\nObjectType=0x9\r\n"
      "SubNumber=2\r\n\r\n[1A00subA]\r\nParameterName=Entry 10\r\nObjectType=0x7\r\nDataType=0x0007\r\n"
      "AccessType=rw\r\nDefaultValue=0x60410010\r\n\r\n[1a00Subb]\r\nParameterName=Entry 11\r\n"
      "DataType=0x0007\r\nAccessType=rw\r\n",
      "crlf.eds");
  ASSERT_NE(e.find(0x1A00, 10), nullptr);
  EXPECT_EQ(e.find(0x1A00, 10)->name, "Entry 10");  // no '\r' left
  EXPECT_EQ(e.find(0x1A00, 10)->default_value, "0x60410010");
  ASSERT_NE(e.find(0x1A00, 11), nullptr);
  EXPECT_EQ(e.find(0x1A00, 11)->line, 15);
}

TEST(Eds, data_type_sizes_and_names_of_the_basic_types) {
  EXPECT_EQ(eds_data_type_size(0x0001), 1u);
  EXPECT_EQ(eds_data_type_size(0x0002), 1u);
  EXPECT_EQ(eds_data_type_size(0x0003), 2u);
  EXPECT_EQ(eds_data_type_size(0x0007), 4u);
  EXPECT_EQ(eds_data_type_size(0x0010), 3u);
  EXPECT_EQ(eds_data_type_size(0x0011), 8u);
  EXPECT_EQ(eds_data_type_size(0x0016), 3u);
  EXPECT_EQ(eds_data_type_size(0x001B), 8u);
  EXPECT_EQ(eds_data_type_size(0x0009), 0u);
  EXPECT_EQ(eds_data_type_size(0x0017), 0u);
  EXPECT_EQ(eds_data_type_name(0x0006), "UNSIGNED16");
  EXPECT_EQ(eds_data_type_name(0x001A), "UNSIGNED56");
  EXPECT_EQ(eds_data_type_name(0x0017), "0x0017");
  EXPECT_EQ(eds_data_type_name(0x1234), "0x1234");
}

TEST(Eds, epos4_fixture_has_the_quirks_of_that_drive) {
  const EdsFile e = parse_eds_file(std::string(HDT_SOURCE_DIR) + "/tests/data/eds/epos4_cst.eds");
  EXPECT_FALSE(e.has_index(0x1006));
  EXPECT_FALSE(e.has_index(0x1019));
  EXPECT_FALSE(e.has_index(0x2110));
  EXPECT_FALSE(e.has_index(0x2111));
  EXPECT_FALSE(e.has_index(0x6072));
  ASSERT_NE(e.find(0x1000, 0), nullptr);
  EXPECT_EQ(e.find(0x1000, 0)->value(), "");  // no device type value in the EDS
  EXPECT_EQ(parse_eds_number(e.find(0x6076, 0)->value()), 0);
  EXPECT_EQ(parse_eds_number(e.find(0x1800, 1)->value(), 3), 0x40000183);
  EXPECT_EQ(parse_eds_number(e.find(0x1800, 3)->value()), 10);  // inhibit time, 100 us units
  ASSERT_NE(e.find(0x1A00, 12), nullptr);                        // [1A00subC]
  EXPECT_EQ(e.find(0x1A00, 13), nullptr);
  EXPECT_TRUE(e.find(0x6071, 0)->rpdo_mappable());
  EXPECT_FALSE(e.find(0x6071, 0)->tpdo_mappable());  // rww
  EXPECT_TRUE(e.find(0x6064, 0)->tpdo_mappable());
  EXPECT_EQ(e.find(0x6060, 0)->data_type, 0x0002);
}

TEST(Eds, c5e_fixture_has_the_quirks_of_that_drive) {
  const EdsFile e = parse_eds_file(std::string(HDT_SOURCE_DIR) + "/tests/data/eds/c5e_cst.eds");
  EXPECT_EQ(parse_eds_number(e.find(0x1000, 0)->value()), 0x00060192);
  EXPECT_FALSE(e.has_index(0x6076));
  EXPECT_FALSE(e.has_index(0x2110));
  EXPECT_FALSE(e.has_index(0x2111));
  EXPECT_EQ(parse_eds_number(e.find(0x6072, 0)->value()), 100);
  EXPECT_EQ(parse_eds_number(e.find(0x1800, 3)->value()), 100);  // 10 ms
  EXPECT_EQ(parse_eds_number(e.find(0x203B, 1)->value()), 1000);  // rated current, mA
  ASSERT_NE(e.find(0x1016, 1), nullptr);                          // from CompactSubObj
  EXPECT_EQ(e.find(0x1016, 2), nullptr);
  EXPECT_TRUE(e.has_index(0x1407));
  EXPECT_FALSE(e.has_index(0x1408));
  ASSERT_NE(e.find(0x1A07, 8), nullptr);
  EXPECT_EQ(e.find(0x1A07, 9), nullptr);
  EXPECT_EQ(e.find(0x6041, 0)->object_type, 0x7);  // ObjectType=7 (decimal)
}

}  // namespace hdtorque::canopen
