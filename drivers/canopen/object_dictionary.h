// Object dictionary for the device side (CiA 301 §7.4): entries (index, subindex) with data type,
// access, PDO mappability, limits, a value and optional callbacks. Filled from code by the device
// (hd-vdrive) and checked against its EDS file with check_against_eds() (eds.h).
//
// Values of numeric types live in `raw` (the little-endian bit pattern, zero-extended to 64 bits);
// VISIBLE_STRING / OCTET_STRING / DOMAIN live in `bytes`. SDO access goes through read()/write(),
// which apply access rights, length and limit checks and callbacks and return a CiA abort code.
// PDO access on the device's cyclic path uses find() once (at mapping time) and then raw
// get_raw()/set_raw() on the entry: no allocation, no lookup per cycle.
// Adding entries allocates (set-up only). Not thread-safe: one owner thread.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "drivers/canopen/sdo_abort.h"

namespace hdtorque::canopen {

// CiA 301 data type indices (the values used in EDS "DataType=").
enum class DataType : std::uint16_t {
  boolean = 0x0001,
  integer8 = 0x0002,
  integer16 = 0x0003,
  integer32 = 0x0004,
  unsigned8 = 0x0005,
  unsigned16 = 0x0006,
  unsigned32 = 0x0007,
  real32 = 0x0008,
  visible_string = 0x0009,
  octet_string = 0x000A,
  domain = 0x000F,
  integer64 = 0x0015,
  unsigned64 = 0x001B,
};

// Size in bytes of a numeric type; 0 for strings/domain.
std::size_t data_type_size(DataType t);
bool data_type_is_signed(DataType t);
const char* data_type_name(DataType t);

// EDS AccessType: ro, wo, rw, rwr (rw, mapped to TPDO), rww (rw, mapped to RPDO), const.
enum class Access : std::uint8_t { read_only, write_only, read_write, read_write_read, read_write_write, constant };
const char* access_name(Access a);  // "ro", "wo", "rw", "rwr", "rww", "const"
bool access_readable(Access a);
bool access_writable(Access a);

struct OdEntry;
// Called before a write is stored; return an abort code to refuse (None accepts). The new value is
// `raw` for numeric types, `bytes` for strings. The callback may also veto by state (0x08000022).
using OdWriteHook = std::function<SdoAbort(const OdEntry& entry, std::uint64_t raw,
                                           std::span<const std::uint8_t> bytes)>;
// Called after a write was stored (apply side effects, e.g. restart the heartbeat timer).
using OdAfterWriteHook = std::function<void(OdEntry& entry)>;
// Called before a read is answered (refresh the value, e.g. from the plant); may refuse.
using OdReadHook = std::function<SdoAbort(OdEntry& entry)>;

struct OdEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::string name;
  DataType type = DataType::unsigned32;
  Access access = Access::read_only;
  bool pdo_mappable = false;
  // Limits for numeric writes, as signed or unsigned per type (inclusive). Defaults: the type's range.
  bool has_limits = false;
  std::int64_t min_signed = 0, max_signed = 0;
  std::uint64_t min_unsigned = 0, max_unsigned = 0;
  std::uint64_t default_raw = 0;
  std::uint64_t raw = 0;
  std::vector<std::uint8_t> bytes;  // strings / domain (also default for them)
  std::vector<std::uint8_t> default_bytes;
  OdWriteHook on_write;
  OdAfterWriteHook after_write;
  OdReadHook on_read;

  std::size_t size_bytes() const;  // numeric: type size; strings: current length
  std::uint64_t get_raw() const { return raw; }
  void set_raw(std::uint64_t v);    // masks to the type's width; RT-safe
  std::int64_t get_signed() const;  // sign-extended from the type's width; RT-safe
  std::uint32_t bit_length() const { return static_cast<std::uint32_t>(size_bytes() * 8); }
};

class ObjectDictionary {
 public:
  // Add entries (set-up). Adding an existing (index, subindex) replaces it.
  OdEntry& add(OdEntry e);
  OdEntry& add_var(std::uint16_t index, std::uint8_t sub, std::string name, DataType type, Access access,
                   std::uint64_t value = 0, bool pdo_mappable = false);
  OdEntry& add_string(std::uint16_t index, std::uint8_t sub, std::string name, std::string value,
                      Access access = Access::constant);
  // Numeric limits (for ValueTooHigh/ValueTooLow checks).
  OdEntry& set_limits_signed(std::uint16_t index, std::uint8_t sub, std::int64_t lo, std::int64_t hi);
  OdEntry& set_limits_unsigned(std::uint16_t index, std::uint8_t sub, std::uint64_t lo, std::uint64_t hi);

  OdEntry* find(std::uint16_t index, std::uint8_t sub);
  const OdEntry* find(std::uint16_t index, std::uint8_t sub) const;
  bool has_index(std::uint16_t index) const;

  // SDO-side access. read(): writes the value (little endian / string bytes) to `out`, sets
  // `out_len`. Abort codes: NoObject, NoSubindex, WriteOnly, hook's code, OutOfMemory (out too small).
  SdoAbort read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out, std::size_t& out_len);
  // write(): NoObject, NoSubindex, ReadOnly, TypeLength (numeric length mismatch), ValueRange (BOOLEAN
  // not 0/1), ValueTooHigh/ValueTooLow (limits), hook's code (e.g. ValueRange, DataTransferState).
  SdoAbort write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data);

  // Restore every entry to its default (NMT reset node / reset communication for 0x1000-0x1FFF).
  void reset_to_defaults(std::uint16_t from_index = 0x0000, std::uint16_t to_index = 0xFFFF);

  const std::map<std::uint32_t, OdEntry>& entries() const { return entries_; }

 private:
  static std::uint32_t key(std::uint16_t index, std::uint8_t sub) {
    return (static_cast<std::uint32_t>(index) << 8) | sub;
  }
  std::map<std::uint32_t, OdEntry> entries_;
};

}  // namespace hdtorque::canopen
