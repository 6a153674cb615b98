// SDO abort codes (CiA 301 §7.2.4.3.17) as an enum whose values are the codes on the wire, and
// SdoError: a failed transfer with node id, index, subindex and code, printable as
//   "SDO node 5 0x6060:00: abort 0x06090030 (value range of parameter exceeded)".
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace hdtorque::canopen {

enum class SdoAbort : std::uint32_t {
  none = 0x00000000,                 // not an abort: success
  toggle_bit = 0x05030000,           // toggle bit not alternated
  timeout = 0x05040000,              // SDO protocol timed out
  bad_command = 0x05040001,          // client/server command specifier not valid or unknown
  bad_block_size = 0x05040002,       // invalid block size (block mode)
  bad_sequence = 0x05040003,         // invalid sequence number (block mode)
  crc_error = 0x05040004,            // CRC error (block mode)
  out_of_memory = 0x05040005,        // out of memory
  unsupported_access = 0x06010000,   // unsupported access to an object
  write_only = 0x06010001,           // attempt to read a write-only object
  read_only = 0x06010002,            // attempt to write a read-only object
  no_object = 0x06020000,            // object does not exist in the object dictionary
  not_mappable = 0x06040041,         // object cannot be mapped to the PDO
  pdo_length = 0x06040042,           // number and length of mapped objects would exceed PDO length
  param_incompatible = 0x06040043,   // general parameter incompatibility
  device_incompatible = 0x06040047,  // general internal incompatibility in the device
  hardware = 0x06060000,             // access failed due to a hardware error
  type_length = 0x06070010,          // data type does not match, length of service parameter does not match
  type_length_high = 0x06070012,     // data type does not match, length of service parameter too high
  type_length_low = 0x06070013,      // data type does not match, length of service parameter too low
  no_subindex = 0x06090011,          // sub-index does not exist
  value_range = 0x06090030,          // invalid value for parameter (download only)
  value_too_high = 0x06090031,       // value of parameter written too high
  value_too_low = 0x06090032,        // value of parameter written too low
  max_less_min = 0x06090036,         // maximum value is less than minimum value
  no_resource = 0x060A0023,          // resource not available: SDO connection
  general = 0x08000000,              // general error
  data_transfer = 0x08000020,        // data cannot be transferred or stored to the application
  data_transfer_local = 0x08000021,  // ... because of local control
  data_transfer_state = 0x08000022,  // ... because of the present device state
  no_dictionary = 0x08000023,        // object dictionary dynamic generation fails or no OD present
  no_data = 0x08000024,              // no data available
};

// CiA text of the code; unknown codes give "unknown abort code". Never null; RT-safe.
const char* sdo_abort_text(SdoAbort code);
const char* sdo_abort_text(std::uint32_t code);
// True for every value listed in the enum (other than None).
bool is_known_sdo_abort(std::uint32_t code);

struct SdoError {
  std::uint8_t node = 0;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  SdoAbort code = SdoAbort::none;
  // Abort sent by us (client timeout, protocol error) rather than received from the peer.
  bool local = false;

  explicit operator bool() const { return code != SdoAbort::none; }
  // "SDO node 5 0x6060:00: abort 0x06090030 (invalid value for parameter)"; non-RT (allocates).
  std::string message() const;
};

// Exception form for non-RT code that prefers throwing (start-up sequencing).
class SdoException : public std::runtime_error {
 public:
  explicit SdoException(const SdoError& e) : std::runtime_error(e.message()), error_(e) {}
  const SdoError& error() const { return error_; }

 private:
  SdoError error_;
};

}  // namespace hdtorque::canopen
