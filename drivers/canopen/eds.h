// EDS (CiA 306 electronic data sheet) reader and a checker that compares an ObjectDictionary built in
// code with the EDS that describes it. Non-RT (allocates, reads files).
//
// Reads sections [XXXX] and [XXXXsubN] (N hex, any case) with ParameterName, ObjectType (0x7 VAR,
// 0x8 ARRAY, 0x9 RECORD; hex or decimal; absent: VAR, or RECORD when the section has SubNumber and
// no DataType), DataType, AccessType (any case), DefaultValue, ParameterValue (DCF: the value
// configured on the device, preferred by EdsObject::value()), PDOMapping, LowLimit, HighLimit,
// SubNumber, CompactSubObj (an ARRAY whose subentries are not written out: sub 0 UNSIGNED8 ro =
// N, subs 1..N of the header's DataType, AccessType, PDOMapping and DefaultValue, named from
// [XXXXName], DCF values from [XXXXValue]); the object lists [MandatoryObjects]/[OptionalObjects]/
// [ManufacturerObjects]; everything else is kept as key/value text. Unknown keys (ObjFlags,
// Denotation, ...) are ignored. Lines starting with ';' or '#' are comments; CRLF and LF line ends.
// Numbers may be decimal, 0x hex or octal (leading 0), and "$NODEID+0x180", "$NODEID + 0x180",
// "0x180+$NODEID" (any case). Errors: EdsError with what() == "FILE:LINE: [section] key: reason".
#pragma once

#include <cstddef>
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
  std::optional<std::string> parameter_value;  // DCF ParameterValue, as written
  bool pdo_mapping = false;
  std::optional<std::string> low_limit, high_limit;
  std::uint8_t sub_number = 0;     // ARRAY/RECORD
  std::uint8_t compact_sub_obj = 0;  // ARRAY header with CompactSubObj (its subs are generated)
  bool generated = false;          // a subentry made from a CompactSubObj header

  // The value the device holds: ParameterValue when the file gives one (DCF), else DefaultValue.
  const std::string& value() const { return parameter_value ? *parameter_value : default_value; }
  bool readable() const { return access == "ro" || access == "rw" || access == "rwr" || access == "rww" || access == "const"; }
  bool writable() const { return access == "wo" || access == "rw" || access == "rwr" || access == "rww"; }
  // May be mapped into an RPDO (the device receives it) / a TPDO (the device sends it): PDOMapping=1
  // and an access type that allows that direction (CiA 306: rww only RPDO, rwr only TPDO).
  bool rpdo_mappable() const { return pdo_mapping && (access == "wo" || access == "rw" || access == "rww"); }
  bool tpdo_mappable() const {
    return pdo_mapping && (access == "ro" || access == "rw" || access == "rwr" || access == "const");
  }
};

struct EdsFile {
  std::string path;
  std::vector<EdsObject> objects;   // VAR objects and subentries (ARRAY/RECORD headers too, is_sub false)
  std::map<std::string, std::map<std::string, std::string>> sections;  // all raw key/values, lower-case keys
  std::vector<std::uint16_t> listed_objects;  // from the *Objects lists

  const EdsObject* find(std::uint16_t index, std::uint8_t sub) const;
  // An object with any entry at this index (VAR, ARRAY/RECORD header or subentry).
  bool has_index(std::uint16_t index) const;
};

// Size in bytes of the CiA 301 basic data types 0x0001..0x001B (BOOLEAN 1, INTEGER24 3, ...);
// 0 for strings, DOMAIN and unknown types.
std::size_t eds_data_type_size(std::uint16_t data_type);
// "UNSIGNED16", ..., or "0x00XX" for a type without a name.
std::string eds_data_type_name(std::uint16_t data_type);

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
