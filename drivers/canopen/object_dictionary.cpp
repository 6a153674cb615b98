#include "drivers/canopen/object_dictionary.h"

#include <algorithm>
#include <limits>

#include "drivers/canopen/pdo.h"
#include "drivers/canopen/sdo.h"

namespace hdtorque::canopen {

std::size_t data_type_size(DataType t) {
  switch (t) {
    case DataType::boolean: case DataType::integer8: case DataType::unsigned8: return 1;
    case DataType::integer16: case DataType::unsigned16: return 2;
    case DataType::integer32: case DataType::unsigned32: case DataType::real32: return 4;
    case DataType::integer64: case DataType::unsigned64: return 8;
    case DataType::visible_string: case DataType::octet_string: case DataType::domain: return 0;
  }
  return 0;
}

bool data_type_is_signed(DataType t) {
  return t == DataType::integer8 || t == DataType::integer16 || t == DataType::integer32 ||
         t == DataType::integer64;
}

const char* data_type_name(DataType t) {
  switch (t) {
    case DataType::boolean: return "BOOLEAN";
    case DataType::integer8: return "INTEGER8";
    case DataType::integer16: return "INTEGER16";
    case DataType::integer32: return "INTEGER32";
    case DataType::unsigned8: return "UNSIGNED8";
    case DataType::unsigned16: return "UNSIGNED16";
    case DataType::unsigned32: return "UNSIGNED32";
    case DataType::real32: return "REAL32";
    case DataType::visible_string: return "VISIBLE_STRING";
    case DataType::octet_string: return "OCTET_STRING";
    case DataType::domain: return "DOMAIN";
    case DataType::integer64: return "INTEGER64";
    case DataType::unsigned64: return "UNSIGNED64";
  }
  return "UNKNOWN";
}

const char* access_name(Access a) {
  switch (a) {
    case Access::read_only: return "ro";
    case Access::write_only: return "wo";
    case Access::read_write: return "rw";
    case Access::read_write_read: return "rwr";
    case Access::read_write_write: return "rww";
    case Access::constant: return "const";
  }
  return "?";
}

bool access_readable(Access a) { return a != Access::write_only; }
bool access_writable(Access a) {
  return a == Access::write_only || a == Access::read_write || a == Access::read_write_read ||
         a == Access::read_write_write;
}

std::size_t OdEntry::size_bytes() const {
  const std::size_t n = data_type_size(type);
  return n != 0 ? n : bytes.size();
}

void OdEntry::set_raw(std::uint64_t v) {
  const std::size_t n = data_type_size(type);
  if (n == 0 || n >= 8) {
    raw = v;
  } else {
    raw = v & ((std::uint64_t{1} << (8 * n)) - 1);
  }
}

std::int64_t OdEntry::get_signed() const {
  const std::size_t n = data_type_size(type);
  if (!data_type_is_signed(type)) return static_cast<std::int64_t>(raw);
  return sign_extend(raw, static_cast<unsigned>(8 * n));
}

OdEntry& ObjectDictionary::add(OdEntry e) {
  e.set_raw(e.raw);
  auto [it, inserted] = entries_.insert_or_assign(key(e.index, e.subindex), std::move(e));
  (void)inserted;
  return it->second;
}

OdEntry& ObjectDictionary::add_var(std::uint16_t index, std::uint8_t sub, std::string name, DataType type,
                                   Access access, std::uint64_t value, bool pdo_mappable) {
  OdEntry e;
  e.index = index;
  e.subindex = sub;
  e.name = std::move(name);
  e.type = type;
  e.access = access;
  e.raw = value;
  e.pdo_mappable = pdo_mappable;
  e.set_raw(value);
  e.default_raw = e.raw;
  return add(std::move(e));
}

OdEntry& ObjectDictionary::add_string(std::uint16_t index, std::uint8_t sub, std::string name,
                                      std::string value, Access access) {
  OdEntry e;
  e.index = index;
  e.subindex = sub;
  e.name = std::move(name);
  e.type = DataType::visible_string;
  e.access = access;
  e.bytes.assign(value.begin(), value.end());
  e.default_bytes = e.bytes;
  return add(std::move(e));
}

OdEntry& ObjectDictionary::set_limits_signed(std::uint16_t index, std::uint8_t sub, std::int64_t lo,
                                             std::int64_t hi) {
  OdEntry& e = entries_.at(key(index, sub));
  e.has_limits = true;
  e.min_signed = lo;
  e.max_signed = hi;
  return e;
}

OdEntry& ObjectDictionary::set_limits_unsigned(std::uint16_t index, std::uint8_t sub, std::uint64_t lo,
                                               std::uint64_t hi) {
  OdEntry& e = entries_.at(key(index, sub));
  e.has_limits = true;
  e.min_unsigned = lo;
  e.max_unsigned = hi;
  return e;
}

OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) {
  auto it = entries_.find(key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}

const OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) const {
  auto it = entries_.find(key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}

bool ObjectDictionary::has_index(std::uint16_t index) const {
  auto it = entries_.lower_bound(key(index, 0));
  return it != entries_.end() && it->second.index == index;
}

SdoAbort ObjectDictionary::read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                                std::size_t& out_len) {
  out_len = 0;
  OdEntry* e = find(index, sub);
  if (e == nullptr) return has_index(index) ? SdoAbort::no_subindex : SdoAbort::no_object;
  if (!access_readable(e->access)) return SdoAbort::write_only;
  if (e->on_read) {
    const SdoAbort a = e->on_read(*e);
    if (a != SdoAbort::none) return a;
  }
  const std::size_t n = data_type_size(e->type);
  if (n != 0) {
    if (out.size() < n) return SdoAbort::out_of_memory;
    for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<std::uint8_t>((e->raw >> (8 * i)) & 0xFFu);
    out_len = n;
    return SdoAbort::none;
  }
  if (out.size() < e->bytes.size()) return SdoAbort::out_of_memory;
  std::copy(e->bytes.begin(), e->bytes.end(), out.begin());
  out_len = e->bytes.size();
  return SdoAbort::none;
}

SdoAbort ObjectDictionary::write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) {
  OdEntry* e = find(index, sub);
  if (e == nullptr) return has_index(index) ? SdoAbort::no_subindex : SdoAbort::no_object;
  if (!access_writable(e->access)) return SdoAbort::read_only;
  const std::size_t n = data_type_size(e->type);
  if (n != 0) {
    if (data.size() != n) return SdoAbort::type_length;
    const std::uint64_t v = from_le(data);
    if (e->type == DataType::boolean && v > 1) return SdoAbort::value_range;
    if (e->has_limits) {
      if (data_type_is_signed(e->type)) {
        const std::int64_t sv = sign_extend(v, static_cast<unsigned>(8 * n));
        if (sv > e->max_signed) return SdoAbort::value_too_high;
        if (sv < e->min_signed) return SdoAbort::value_too_low;
      } else {
        if (v > e->max_unsigned) return SdoAbort::value_too_high;
        if (v < e->min_unsigned) return SdoAbort::value_too_low;
      }
    }
    if (e->on_write) {
      const SdoAbort a = e->on_write(*e, v, data);
      if (a != SdoAbort::none) return a;
    }
    e->set_raw(v);
  } else {
    if (e->on_write) {
      const SdoAbort a = e->on_write(*e, 0, data);
      if (a != SdoAbort::none) return a;
    }
    e->bytes.assign(data.begin(), data.end());
  }
  if (e->after_write) e->after_write(*e);
  return SdoAbort::none;
}

void ObjectDictionary::reset_to_defaults(std::uint16_t from_index, std::uint16_t to_index) {
  for (auto& [k, e] : entries_) {
    if (e.index < from_index || e.index > to_index) continue;
    e.raw = e.default_raw;
    if (data_type_size(e.type) == 0) e.bytes = e.default_bytes;
  }
}

}  // namespace hdtorque::canopen
