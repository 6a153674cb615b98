// Fuzz target pdo: PDO mapping tables and frames through pdo_unpack()/pdo_pack() (drivers/canopen/pdo.h),
// the code that turns every TPDO into statusword, torque and position on the RT path.
//
// Input: byte 0 = number of mapping entries (0..15, so counts above 8 occur), then per entry
// index (2), subindex (1), bit length (1, any value: 0 and > 64 occur); then one frame in
// FuzzInput::frame() format; then 8 × 8 bytes of values for pdo_pack().
// Properties besides "no crash, no UB":
//   - pdo_unpack succeeds exactly when the mapping is valid, the frame is not RTR/error and its length
//     equals frame_length(); every unpacked value fits in its entry's bit length;
//   - unpack then pack reproduces the frame's mapped bits; pack then unpack returns the masked values;
//   - sign_extend stays within the signed range of the bit length.
#include <array>
#include <cstddef>
#include <cstdint>

#include "drivers/canopen/pdo.h"
#include "tests/fuzz/fuzz_input.h"

namespace co = hdtorque::canopen;
namespace can = hdtorque::can;

namespace {

std::uint64_t low_mask(unsigned bits) { return bits >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1; }

std::uint64_t frame_bits(const can::CanFrame& f) {
  std::uint64_t acc = 0;
  for (std::size_t i = 0; i < f.len && i < 8; ++i) acc |= static_cast<std::uint64_t>(f.data[i]) << (8 * i);
  return acc;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  co::PdoMapping m;
  const unsigned wanted = in.u8() & 0x0Fu;
  for (unsigned i = 0; i < wanted; ++i) {
    const std::uint16_t index = in.u16();
    const std::uint8_t sub = in.u8();
    const std::uint8_t bits = in.u8();
    const bool added = m.add(index, sub, bits);
    FUZZ_CHECK(added == (i < co::kPdoMaxEntries));
  }
  FUZZ_CHECK(m.count <= co::kPdoMaxEntries);
  FUZZ_CHECK(co::decode_map_entry(co::encode_map_entry(m.entries[0])) == m.entries[0]);

  bool entries_ok = true;
  for (const auto& e : m.view()) entries_ok = entries_ok && e.bits >= 1 && e.bits <= 64;
  const bool valid = m.valid();
  FUZZ_CHECK(valid == (entries_ok && m.total_bits() <= 64));

  const can::CanFrame f = in.frame({0x185, 0x205});
  std::array<std::uint64_t, co::kPdoMaxEntries> values{};
  values.fill(0xA5A5A5A5A5A5A5A5u);  // must stay untouched on failure
  const bool unpacked = co::pdo_unpack(m, f, values);
  FUZZ_CHECK(unpacked == (valid && !f.rtr && !f.error && f.len == m.frame_length()));
  if (!unpacked) {
    for (auto v : values) FUZZ_CHECK(v == 0xA5A5A5A5A5A5A5A5u);
  } else {
    for (std::size_t i = 0; i < m.count; ++i) {
      const unsigned bits = m.entries[i].bits;
      FUZZ_CHECK((values[i] & ~low_mask(bits)) == 0);
      const std::int64_t s = co::sign_extend(values[i], bits);
      if (bits < 64) {
        const std::int64_t lim = std::int64_t{1} << (bits - 1);
        FUZZ_CHECK(s >= -lim && s < lim);
      }
    }
    can::CanFrame again;
    FUZZ_CHECK(co::pdo_pack(m, {values.data(), m.count}, again));
    FUZZ_CHECK(again.len == f.len);
    const std::uint64_t covered = low_mask(m.total_bits());
    FUZZ_CHECK((frame_bits(again) & covered) == (frame_bits(f) & covered));
  }

  if (valid) {
    std::array<std::uint64_t, co::kPdoMaxEntries> in_values{};
    for (auto& v : in_values) v = static_cast<std::uint64_t>(in.u32()) | (static_cast<std::uint64_t>(in.u32()) << 32);
    can::CanFrame packed;
    packed.id = 0x185;
    FUZZ_CHECK(co::pdo_pack(m, {in_values.data(), m.count}, packed));
    FUZZ_CHECK(packed.len == m.frame_length() && packed.len <= 8);
    std::array<std::uint64_t, co::kPdoMaxEntries> out{};
    FUZZ_CHECK(co::pdo_unpack(m, packed, out));
    for (std::size_t i = 0; i < m.count; ++i) {
      FUZZ_CHECK(out[i] == (in_values[i] & low_mask(m.entries[i].bits)));
    }
    // Too few values: refused.
    if (m.count > 0) FUZZ_CHECK(!co::pdo_pack(m, {in_values.data(), m.count - 1u}, packed));
  }
  return 0;
}
