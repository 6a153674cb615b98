// EDS (CiA 306 electronic data sheet) reader and a checker that compares an ObjectDictionary built in
// code with the EDS that describes it. Non-RT (allocates, reads files).
//
// Reads sections [XXXX] and [XXXXsubN] with ParameterName, ObjectType (0x7 VAR, 0x8 ARRAY,
// 0x9 RECORD), DataType, AccessType, DefaultValue, PDOMapping, LowLimit, HighLimit, SubNumber;
// the object lists [MandatoryObjects]/[OptionalObjects]/[ManufacturerObjects]; everything else is
// kept as key/value text. Numbers may be decimal, 0x hex or octal (leading 0), and "$NODEID+0x180".
// Errors: EdsError with what() == "FILE:LINE: [section] key: reason".
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/canopen/object_dictionary.h"

namespace hdtorque::canopen {

class EdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct EdsObject {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  bool is_sub = false;             // from a [XXXXsubN] section
  int line = 0;                    // line of the section header
  std::string name;
  std::uint8_t object_type = 0x7;  // 0x7 VAR, 0x8 ARRAY, 0x9 RECORD
  std::uint16_t data_type = 0;     // 0 when absent (ARRAY/RECORD headers)
  std::string access;              // lower case: ro, wo, rw, rwr, rww, const
  std::string default_value;       // as written
  bool pdo_mapping = false;
  std::optional<std::string> low_limit, high_limit;
  std::uint8_t sub_number = 0;     // ARRAY/RECORD
};

struct EdsFile {
  std::string path;
  std::vector<EdsObject> objects;   // VAR objects and subentries (ARRAY/RECORD headers too, is_sub false)
  std::map<std::string, std::map<std::string, std::string>> sections;  // all raw key/values, lower-case keys
  std::vector<std::uint16_t> listed_objects;  // from the *Objects lists

  const EdsObject* find(std::uint16_t index, std::uint8_t sub) const;
};

EdsFile parse_eds_file(const std::string& path);
EdsFile parse_eds_string(const std::string& text, const std::string& name = "<string>");

// Parses an EDS number ("0x1A", "10", "$NODEID+0x180"); nullopt when not a number.
std::optional<std::int64_t> parse_eds_number(const std::string& text, std::uint8_t node_id = 0);

// Compares: every OD entry must be in the EDS with the same data type, access, PDO mapping and (for
// numeric entries with a numeric DefaultValue) the same default; every EDS VAR entry must be in the
// OD; every object must be listed in an *Objects section. Returns one line per problem, each
// "FILE:LINE: [6060] 'Modes of operation': data type: EDS INTEGER8 (0x0002), code UNSIGNED8 (0x0005)".
// Empty: consistent.
std::vector<std::string> check_against_eds(const ObjectDictionary& od, const EdsFile& eds,
                                           std::uint8_t node_id);

}  // namespace hdtorque::canopen
