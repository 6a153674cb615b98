// PDO mapping (CiA 301 §7.4.8 / §7.2.2): a table of (index, subindex, bit length) entries packed
// back to back, least significant bit first, into the 0..8 data bytes of one frame.
//
// Mapping entry as stored in 0x1600.. / 0x1A00.. sub 1..8: U32 = index << 16 | subindex << 8 | bits.
// Communication parameters 0x1400.. (RPDO) / 0x1800.. (TPDO): sub 1 COB-ID (bit 31 = PDO not valid),
// sub 2 transmission type (0 acyclic sync, 1..240 every n-th SYNC, 254/255 event driven).
// pdo_pack()/pdo_unpack() allocate nothing and are RT-safe.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

inline constexpr std::size_t kPdoMaxEntries = 8;
inline constexpr std::uint8_t kTransmissionSync1 = 1;      // every SYNC
inline constexpr std::uint8_t kTransmissionEventMfr = 254;
inline constexpr std::uint8_t kTransmissionEventProfile = 255;

struct PdoMapEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;  // 1..64
  friend bool operator==(const PdoMapEntry&, const PdoMapEntry&) = default;
};

constexpr std::uint32_t encode_map_entry(const PdoMapEntry& e) {
  return (static_cast<std::uint32_t>(e.index) << 16) | (static_cast<std::uint32_t>(e.subindex) << 8) | e.bits;
}
constexpr PdoMapEntry decode_map_entry(std::uint32_t v) {
  return PdoMapEntry{static_cast<std::uint16_t>(v >> 16), static_cast<std::uint8_t>((v >> 8) & 0xFFu),
                     static_cast<std::uint8_t>(v & 0xFFu)};
}

struct PdoMapping {
  std::array<PdoMapEntry, kPdoMaxEntries> entries{};
  std::uint8_t count = 0;

  // Appends; false when full. Set-up only.
  bool add(std::uint16_t index, std::uint8_t sub, std::uint8_t bits);
  std::uint32_t total_bits() const;
  std::uint8_t frame_length() const { return static_cast<std::uint8_t>((total_bits() + 7u) / 8u); }
  // count <= 8, every entry 1..64 bits, total <= 64 bits.
  bool valid() const;
  std::span<const PdoMapEntry> view() const { return {entries.data(), count}; }
  friend bool operator==(const PdoMapping& a, const PdoMapping& b);
};

// Packs values[i] (low `bits` bits of the raw value) into out.data; sets out.len to frame_length().
// Does not touch out.id. false: invalid mapping or values.size() < count. RT-safe.
bool pdo_pack(const PdoMapping& m, std::span<const std::uint64_t> values, can::CanFrame& out);
// Unpacks into values[0..count) (zero-extended raw). false (and nothing written) when the frame's
// length differs from frame_length() (CiA: a PDO with the wrong length is not processed), RTR, or
// invalid mapping. RT-safe.
bool pdo_unpack(const PdoMapping& m, const can::CanFrame& in, std::span<std::uint64_t> values);
// Sign-extends the low `bits` bits. RT-safe.
constexpr std::int64_t sign_extend(std::uint64_t raw, unsigned bits) {
  if (bits == 0 || bits >= 64) return static_cast<std::int64_t>(raw);
  const std::uint64_t m = std::uint64_t{1} << (bits - 1);
  const std::uint64_t v = raw & ((std::uint64_t{1} << bits) - 1);
  return static_cast<std::int64_t>((v ^ m) - m);
}

enum class PdoDirection : std::uint8_t { rpdo /* device receives */, tpdo /* device transmits */ };

// One PDO's complete configuration (what the master writes and the device holds).
struct PdoConfig {
  PdoDirection direction = PdoDirection::rpdo;
  std::uint16_t number = 1;        // 1..512
  std::uint32_t cob_id = 0;        // 11-bit id without flags; 0 = predefined default for number 1..4
  std::uint8_t transmission_type = kTransmissionSync1;
  PdoMapping mapping;

  std::uint16_t comm_index() const {
    return static_cast<std::uint16_t>((direction == PdoDirection::rpdo ? 0x1400u : 0x1800u) + number - 1u);
  }
  std::uint16_t mapping_index() const { return static_cast<std::uint16_t>(comm_index() + 0x200u); }
  // The COB-ID in effect for `node` (default when cob_id == 0).
  std::uint32_t effective_cob_id(std::uint8_t node) const {
    if (cob_id != 0) return cob_id;
    return direction == PdoDirection::rpdo ? rpdo_cob_id(number, node) : tpdo_cob_id(number, node);
  }
};

}  // namespace hdtorque::canopen
