// An object dictionary built from an EDS / DCF (CiA 306): every VAR object and ARRAY/RECORD
// subentry of the file becomes an OdEntry with the file's data type, access type, PDOMapping flag,
// LowLimit/HighLimit and value (ParameterValue where the file has one, else DefaultValue, with
// $NODEID resolved for `node_id`). Strings keep their text; a numeric entry without a value is 0.
// ARRAY/RECORD headers carry no data and are not entries; DOMAIN objects get an empty value.
//
// What an EDS cannot state (what the device does with a value) is left to the caller: it adds
// hooks to the entries it simulates. Non-RT, set-up only (allocates).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "drivers/canopen/eds.h"
#include "drivers/canopen/object_dictionary.h"

namespace hdtorque::canopen {

struct EdsDictionary {
  ObjectDictionary od;
  // One line per object that could not be taken as written ("0x2000:01 "x": DataType 0x0020 is not
  // supported; left out"): the dictionary has every other object.
  std::vector<std::string> skipped;
};

EdsDictionary dictionary_from_eds_non_rt(const EdsFile& eds, std::uint8_t node_id);

// The Access value of an EDS AccessType ("ro", "wo", "rw", "rwr", "rww", "const"); a failure naming
// the text when it is none of them.
Result<Access> access_from_eds(const std::string& text);

}  // namespace hdtorque::canopen
