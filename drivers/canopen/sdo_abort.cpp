#include "drivers/canopen/sdo_abort.h"

#include <cstdio>

namespace hdtorque::canopen {

namespace {
struct AbortText {
  SdoAbort code;
  const char* text;
};
constexpr AbortText kAborts[] = {
    {SdoAbort::toggle_bit, "toggle bit not alternated"},
    {SdoAbort::timeout, "SDO protocol timed out"},
    {SdoAbort::bad_command, "client/server command specifier not valid or unknown"},
    {SdoAbort::bad_block_size, "invalid block size"},
    {SdoAbort::bad_sequence, "invalid sequence number"},
    {SdoAbort::crc_error, "CRC error"},
    {SdoAbort::out_of_memory, "out of memory"},
    {SdoAbort::unsupported_access, "unsupported access to an object"},
    {SdoAbort::write_only, "attempt to read a write only object"},
    {SdoAbort::read_only, "attempt to write a read only object"},
    {SdoAbort::no_object, "object does not exist in the object dictionary"},
    {SdoAbort::not_mappable, "object cannot be mapped to the PDO"},
    {SdoAbort::pdo_length, "number and length of objects to be mapped would exceed PDO length"},
    {SdoAbort::param_incompatible, "general parameter incompatibility"},
    {SdoAbort::device_incompatible, "general internal incompatibility in the device"},
    {SdoAbort::hardware, "access failed due to a hardware error"},
    {SdoAbort::type_length, "data type does not match, length of service parameter does not match"},
    {SdoAbort::type_length_high, "data type does not match, length of service parameter too high"},
    {SdoAbort::type_length_low, "data type does not match, length of service parameter too low"},
    {SdoAbort::no_subindex, "sub-index does not exist"},
    {SdoAbort::value_range, "invalid value for parameter (download only)"},
    {SdoAbort::value_too_high, "value of parameter written too high"},
    {SdoAbort::value_too_low, "value of parameter written too low"},
    {SdoAbort::max_less_min, "maximum value is less than minimum value"},
    {SdoAbort::no_resource, "resource not available: SDO connection"},
    {SdoAbort::general, "general error"},
    {SdoAbort::data_transfer, "data cannot be transferred or stored to the application"},
    {SdoAbort::data_transfer_local, "data cannot be transferred or stored to the application because of local control"},
    {SdoAbort::data_transfer_state,
     "data cannot be transferred or stored to the application because of the present device state"},
    {SdoAbort::no_dictionary, "object dictionary dynamic generation fails or no object dictionary is present"},
    {SdoAbort::no_data, "no data available"},
};
}  // namespace

const char* sdo_abort_text(SdoAbort code) { return sdo_abort_text(static_cast<std::uint32_t>(code)); }

const char* sdo_abort_text(std::uint32_t code) {
  if (code == 0) return "no error";
  for (const auto& a : kAborts) {
    if (static_cast<std::uint32_t>(a.code) == code) return a.text;
  }
  return "unknown abort code";
}

bool is_known_sdo_abort(std::uint32_t code) {
  for (const auto& a : kAborts) {
    if (static_cast<std::uint32_t>(a.code) == code) return true;
  }
  return false;
}

std::string SdoError::message() const {
  char buf[96];
  std::snprintf(buf, sizeof buf, "SDO node %u 0x%04X:%02X: %s 0x%08X (", static_cast<unsigned>(node),
                static_cast<unsigned>(index), static_cast<unsigned>(subindex), local ? "local abort" : "abort",
                static_cast<unsigned>(code));
  return std::string(buf) + sdo_abort_text(code) + ")";
}

}  // namespace hdtorque::canopen
