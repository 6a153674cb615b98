#include "drivers/canopen/pdo.h"

namespace hdtorque::canopen {

bool PdoMapping::add(std::uint16_t index, std::uint8_t sub, std::uint8_t bits) {
  if (count >= kPdoMaxEntries) return false;
  entries[count++] = PdoMapEntry{index, sub, bits};
  return true;
}

std::uint32_t PdoMapping::total_bits() const {
  std::uint32_t n = 0;
  for (std::size_t i = 0; i < count && i < kPdoMaxEntries; ++i) n += entries[i].bits;
  return n;
}

bool PdoMapping::valid() const {
  if (count > kPdoMaxEntries) return false;
  for (std::size_t i = 0; i < count; ++i) {
    if (entries[i].bits == 0 || entries[i].bits > 64) return false;
  }
  return total_bits() <= 64;
}

bool operator==(const PdoMapping& a, const PdoMapping& b) {
  if (a.count != b.count) return false;
  for (std::size_t i = 0; i < a.count && i < kPdoMaxEntries; ++i) {
    if (!(a.entries[i] == b.entries[i])) return false;
  }
  return true;
}

namespace {
constexpr std::uint64_t low_mask(unsigned bits) {
  return bits >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
}
}  // namespace

bool pdo_pack(const PdoMapping& m, std::span<const std::uint64_t> values, can::CanFrame& out) {
  if (!m.valid() || values.size() < m.count) return false;
  std::uint64_t acc = 0;
  unsigned pos = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const unsigned bits = m.entries[i].bits;
    if (pos < 64) acc |= (values[i] & low_mask(bits)) << pos;
    pos += bits;
  }
  out.len = m.frame_length();
  out.data = {};
  for (std::size_t i = 0; i < out.len; ++i) out.data[i] = static_cast<std::uint8_t>((acc >> (8 * i)) & 0xFFu);
  out.rtr = false;
  return true;
}

bool pdo_unpack(const PdoMapping& m, const can::CanFrame& in, std::span<std::uint64_t> values) {
  if (!m.valid() || values.size() < m.count || in.rtr || in.error) return false;
  if (in.len != m.frame_length()) return false;
  std::uint64_t acc = 0;
  for (std::size_t i = 0; i < in.len && i < 8; ++i) acc |= static_cast<std::uint64_t>(in.data[i]) << (8 * i);
  unsigned pos = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const unsigned bits = m.entries[i].bits;
    values[i] = (acc >> pos) & low_mask(bits);
    pos += bits;
  }
  return true;
}

}  // namespace hdtorque::canopen
