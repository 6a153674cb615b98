#include "drivers/canopen/eds_dictionary.h"

#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>

namespace hdtorque::canopen {

namespace {

Result<DataType> data_type_from_eds(std::uint16_t t) {
  switch (t) {
    case 0x0001: return DataType::boolean;
    case 0x0002: return DataType::integer8;
    case 0x0003: return DataType::integer16;
    case 0x0004: return DataType::integer32;
    case 0x0005: return DataType::unsigned8;
    case 0x0006: return DataType::unsigned16;
    case 0x0007: return DataType::unsigned32;
    case 0x0008: return DataType::real32;
    case 0x0009: return DataType::visible_string;
    case 0x000A: return DataType::octet_string;
    case 0x000F: return DataType::domain;
    case 0x0015: return DataType::integer64;
    case 0x001B: return DataType::unsigned64;
    default: break;
  }
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%04X", t);
  return Failure{std::string("DataType ") + buf + " is not supported"};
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

Result<Access> access_from_eds(const std::string& text) {
  if (text == "ro") return Access::read_only;
  if (text == "wo") return Access::write_only;
  if (text == "rw") return Access::read_write;
  if (text == "rwr") return Access::read_write_read;
  if (text == "rww") return Access::read_write_write;
  if (text == "const") return Access::constant;
  return Failure{"AccessType \"" + text + "\" is not one of ro wo rw rwr rww const"};
}

EdsDictionary dictionary_from_eds_non_rt(const EdsFile& eds, std::uint8_t node_id) {
  EdsDictionary d;
  for (const EdsObject& o : eds.objects) {
    if (!o.is_sub && o.object_type != 0x7) continue;  // ARRAY / RECORD header: no data
    const Result<DataType> type_of = data_type_from_eds(o.data_type);
    if (!type_of) {
      d.skipped.push_back(where(o) + ": " + type_of.message() + "; left out");
      continue;
    }
    const Result<Access> access_of = access_from_eds(o.access);
    if (!access_of) {
      d.skipped.push_back(where(o) + ": " + access_of.message() + "; left out");
      continue;
    }
    const DataType type = *type_of;
    const Access access = *access_of;
    OdEntry e;
    e.index = o.index;
    e.subindex = o.subindex;
    e.name = o.name;
    e.type = type;
    e.access = access;
    e.pdo_mappable = o.pdo_mapping;
    const std::string& text = o.value();
    if (type == DataType::visible_string || type == DataType::octet_string) {
      e.bytes.assign(text.begin(), text.end());
      e.default_bytes = e.bytes;
    } else if (type != DataType::domain) {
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
