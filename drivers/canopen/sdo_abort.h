// SDO abort codes (CiA 301 §7.2.4.3.17) as an enum whose values are the codes on the wire, and
// SdoError: a failed transfer with node id, index, subindex and code, printable as
//   "SDO node 5 0x6060:00: abort 0x06090030 (value range of parameter exceeded)".
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace hdtorque::canopen {

enum class SdoAbort : std::uint32_t {
  None = 0x00000000,                   // not an abort: success
  ToggleBit = 0x05030000,              // toggle bit not alternated
  Timeout = 0x05040000,                // SDO protocol timed out
  BadCommand = 0x05040001,             // client/server command specifier not valid or unknown
  BadBlockSize = 0x05040002,           // invalid block size (block mode)
  BadSequence = 0x05040003,            // invalid sequence number (block mode)
  CrcError = 0x05040004,               // CRC error (block mode)
  OutOfMemory = 0x05040005,            // out of memory
  UnsupportedAccess = 0x06010000,      // unsupported access to an object
  WriteOnly = 0x06010001,              // attempt to read a write-only object
  ReadOnly = 0x06010002,               // attempt to write a read-only object
  NoObject = 0x06020000,               // object does not exist in the object dictionary
  NotMappable = 0x06040041,            // object cannot be mapped to the PDO
  PdoLength = 0x06040042,              // number and length of mapped objects would exceed PDO length
  ParamIncompatible = 0x06040043,      // general parameter incompatibility
  DeviceIncompatible = 0x06040047,     // general internal incompatibility in the device
  Hardware = 0x06060000,               // access failed due to a hardware error
  TypeLength = 0x06070010,             // data type does not match, length of service parameter does not match
  TypeLengthHigh = 0x06070012,         // data type does not match, length of service parameter too high
  TypeLengthLow = 0x06070013,          // data type does not match, length of service parameter too low
  NoSubindex = 0x06090011,             // sub-index does not exist
  ValueRange = 0x06090030,             // invalid value for parameter (download only)
  ValueTooHigh = 0x06090031,           // value of parameter written too high
  ValueTooLow = 0x06090032,            // value of parameter written too low
  MaxLessMin = 0x06090036,             // maximum value is less than minimum value
  NoResource = 0x060A0023,             // resource not available: SDO connection
  General = 0x08000000,                // general error
  DataTransfer = 0x08000020,           // data cannot be transferred or stored to the application
  DataTransferLocal = 0x08000021,      // ... because of local control
  DataTransferState = 0x08000022,      // ... because of the present device state
  NoDictionary = 0x08000023,           // object dictionary dynamic generation fails or no OD present
  NoData = 0x08000024,                 // no data available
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
  SdoAbort code = SdoAbort::None;
  // Abort sent by us (client timeout, protocol error) rather than received from the peer.
  bool local = false;

  explicit operator bool() const { return code != SdoAbort::None; }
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
