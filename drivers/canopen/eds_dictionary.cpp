#include "drivers/canopen/eds_dictionary.h"

#include <cstdint>
#include <cstdio>
#include <optional>

namespace hdtorque::canopen {

namespace {

bool data_type_from_eds(std::uint16_t t, DataType& out) {
  switch (t) {
    case 0x0001: out = DataType::Boolean; return true;
    case 0x0002: out = DataType::Integer8; return true;
    case 0x0003: out = DataType::Integer16; return true;
    case 0x0004: out = DataType::Integer32; return true;
    case 0x0005: out = DataType::Unsigned8; return true;
    case 0x0006: out = DataType::Unsigned16; return true;
    case 0x0007: out = DataType::Unsigned32; return true;
    case 0x0008: out = DataType::Real32; return true;
    case 0x0009: out = DataType::VisibleString; return true;
    case 0x000A: out = DataType::OctetString; return true;
    case 0x000F: out = DataType::Domain; return true;
    case 0x0015: out = DataType::Integer64; return true;
    case 0x001B: out = DataType::Unsigned64; return true;
    default: return false;
  }
}

std::string where(const EdsObject& o) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", o.index, o.subindex);
  return std::string(buf) + " \"" + o.name + "\"";
}

// The bit pattern of a numeric value of `type` (two's complement, masked to the type's width).
std::uint64_t raw_of(std::int64_t v, DataType type) {
  const std::size_t n = data_type_size(type);
  const auto u = static_cast<std::uint64_t>(v);
  return n >= 8 ? u : (u & ((std::uint64_t{1} << (8 * n)) - 1));
}

}  // namespace

bool access_from_eds(const std::string& text, Access& out) {
  if (text == "ro") out = Access::ReadOnly;
  else if (text == "wo") out = Access::WriteOnly;
  else if (text == "rw") out = Access::ReadWrite;
  else if (text == "rwr") out = Access::ReadWriteRead;
  else if (text == "rww") out = Access::ReadWriteWrite;
  else if (text == "const") out = Access::Const;
  else return false;
  return true;
}

EdsDictionary dictionary_from_eds_non_rt(const EdsFile& eds, std::uint8_t node_id) {
  EdsDictionary d;
  for (const EdsObject& o : eds.objects) {
    if (!o.is_sub && o.object_type != 0x7) continue;  // ARRAY / RECORD header: no data
    DataType type{};
    if (!data_type_from_eds(o.data_type, type)) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "0x%04X", o.data_type);
      d.skipped.push_back(where(o) + ": DataType " + buf + " is not supported; left out");
      continue;
    }
    Access access{};
    if (!access_from_eds(o.access, access)) {
      d.skipped.push_back(where(o) + ": AccessType \"" + o.access + "\" is not one of ro wo rw rwr rww const; left out");
      continue;
    }
    OdEntry e;
    e.index = o.index;
    e.subindex = o.subindex;
    e.name = o.name;
    e.type = type;
    e.access = access;
    e.pdo_mappable = o.pdo_mapping;
    const std::string& text = o.value();
    if (type == DataType::VisibleString || type == DataType::OctetString) {
      e.bytes.assign(text.begin(), text.end());
      e.default_bytes = e.bytes;
    } else if (type != DataType::Domain) {
      std::int64_t v = 0;
      if (!text.empty()) {
        const auto n = parse_eds_number(text, node_id);
        if (!n) {
          d.skipped.push_back(where(o) + ": value \"" + text + "\" is not a number; taken as 0");
        } else {
          v = *n;
        }
      }
      e.raw = e.default_raw = raw_of(v, type);
      const bool is_signed = data_type_is_signed(type);
      std::optional<std::int64_t> lo, hi;
      if (o.low_limit) lo = parse_eds_number(*o.low_limit, node_id);
      if (o.high_limit) hi = parse_eds_number(*o.high_limit, node_id);
      if (lo.has_value() || hi.has_value()) {
        const std::size_t bits = 8 * data_type_size(type);
        e.has_limits = true;
        if (is_signed) {
          const std::int64_t tmin = bits >= 64 ? INT64_MIN : -(std::int64_t{1} << (bits - 1));
          const std::int64_t tmax = bits >= 64 ? INT64_MAX : (std::int64_t{1} << (bits - 1)) - 1;
          e.min_signed = lo.value_or(tmin);
          e.max_signed = hi.value_or(tmax);
        } else {
          const std::uint64_t tmax = bits >= 64 ? UINT64_MAX : (std::uint64_t{1} << bits) - 1;
          e.min_unsigned = static_cast<std::uint64_t>(lo.value_or(0));
          e.max_unsigned = hi.has_value() ? static_cast<std::uint64_t>(hi.value_or(0)) : tmax;
        }
      }
    }
    d.od.add(std::move(e));
  }
  return d;
}

}  // namespace hdtorque::canopen
