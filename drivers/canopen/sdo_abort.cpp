#include "drivers/canopen/sdo_abort.h"

#include <cstdio>

namespace hdtorque::canopen {

namespace {
struct AbortText {
  SdoAbort code;
  const char* text;
};
constexpr AbortText kAborts[] = {
    {SdoAbort::ToggleBit, "toggle bit not alternated"},
    {SdoAbort::Timeout, "SDO protocol timed out"},
    {SdoAbort::BadCommand, "client/server command specifier not valid or unknown"},
    {SdoAbort::BadBlockSize, "invalid block size"},
    {SdoAbort::BadSequence, "invalid sequence number"},
    {SdoAbort::CrcError, "CRC error"},
    {SdoAbort::OutOfMemory, "out of memory"},
    {SdoAbort::UnsupportedAccess, "unsupported access to an object"},
    {SdoAbort::WriteOnly, "attempt to read a write only object"},
    {SdoAbort::ReadOnly, "attempt to write a read only object"},
    {SdoAbort::NoObject, "object does not exist in the object dictionary"},
    {SdoAbort::NotMappable, "object cannot be mapped to the PDO"},
    {SdoAbort::PdoLength, "number and length of objects to be mapped would exceed PDO length"},
    {SdoAbort::ParamIncompatible, "general parameter incompatibility"},
    {SdoAbort::DeviceIncompatible, "general internal incompatibility in the device"},
    {SdoAbort::Hardware, "access failed due to a hardware error"},
    {SdoAbort::TypeLength, "data type does not match, length of service parameter does not match"},
    {SdoAbort::TypeLengthHigh, "data type does not match, length of service parameter too high"},
    {SdoAbort::TypeLengthLow, "data type does not match, length of service parameter too low"},
    {SdoAbort::NoSubindex, "sub-index does not exist"},
    {SdoAbort::ValueRange, "invalid value for parameter (download only)"},
    {SdoAbort::ValueTooHigh, "value of parameter written too high"},
    {SdoAbort::ValueTooLow, "value of parameter written too low"},
    {SdoAbort::MaxLessMin, "maximum value is less than minimum value"},
    {SdoAbort::NoResource, "resource not available: SDO connection"},
    {SdoAbort::General, "general error"},
    {SdoAbort::DataTransfer, "data cannot be transferred or stored to the application"},
    {SdoAbort::DataTransferLocal, "data cannot be transferred or stored to the application because of local control"},
    {SdoAbort::DataTransferState, "data cannot be transferred or stored to the application because of the present device state"},
    {SdoAbort::NoDictionary, "object dictionary dynamic generation fails or no object dictionary is present"},
    {SdoAbort::NoData, "no data available"},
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
