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
  od.add_var(0x1000, 0, "Device type", DataType::Unsigned32, Access::ReadOnly, 0x00020192);
  od.add_var(0x1018, 0, "Identity", DataType::Unsigned8, Access::Const, 1);
  od.add_var(0x1018, 1, "Vendor-ID", DataType::Unsigned32, Access::ReadOnly, 0x12345678);
  od.add_var(0x6060, 0, "Modes of operation", DataType::Integer8, Access::ReadWrite, 0, true);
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
  od.add_var(0x6060, 0, "Modes of operation", DataType::Unsigned8, Access::ReadWrite, 0, true);  // type
  od.add_var(0x1000, 0, "Device type", DataType::Unsigned32, Access::ReadWrite, 0x00020191);     // access, default
  od.add_var(0x6061, 0, "Mode display", DataType::Integer8, Access::ReadOnly, 0, true);          // missing in EDS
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
  small.add_var(0x1000, 0, "Device type", DataType::Unsigned32, Access::ReadOnly, 0x00020192);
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

}  // namespace hdtorque::canopen
