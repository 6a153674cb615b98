// FuzzInput: reads a fuzzer's byte string as a sequence of small decisions (operations, frames,
// time steps), so that every target's input format is simple, documented and replayable.
//
// Reading past the end yields zeros (the input simply ends), never an error: every byte string is
// a valid input. Frames are built so that most of them are addressed to the object under test
// (COB-ID picked from a short list of "interesting" identifiers) while any identifier, length,
// RTR/extended/error flag can still occur. Lengths are 0..8, the contract of CanFrame (the socket
// layer clamps what the kernel delivers to 8).
//
// FUZZ_CHECK(cond) aborts with a message when a property of the code under test is violated: under
// libFuzzer that is a crash with the input saved, under the replay test a failed test.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <span>
#include <string>
#include <string_view>

#include "drivers/can/can_frame.h"

#define FUZZ_CHECK(cond)                                                                      \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      std::fprintf(stderr, "%s:%d: property violated: %s\n", __FILE__, __LINE__, #cond);     \
      std::abort();                                                                           \
    }                                                                                         \
  } while (0)

namespace hdtorque::fuzz {

class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}

  bool empty() const { return pos_ >= n_; }
  std::size_t remaining() const { return pos_ < n_ ? n_ - pos_ : 0; }

  std::uint8_t u8() { return pos_ < n_ ? p_[pos_++] : 0; }
  std::uint16_t u16() {
    const auto lo = u8();
    return static_cast<std::uint16_t>(lo | (u8() << 8));
  }
  std::uint32_t u32() {
    const std::uint32_t lo = u16();
    return lo | (static_cast<std::uint32_t>(u16()) << 16);
  }
  bool flag() { return (u8() & 1u) != 0; }
  // The rest of the input as text.
  std::string_view rest_as_text() {
    std::string_view s(reinterpret_cast<const char*>(p_ + (pos_ < n_ ? pos_ : n_)), remaining());
    pos_ = n_;
    return s;
  }

  // One frame. Byte 0: bits 0..3 length (9..15 -> 8), bit 4 RTR, bit 5 extended, bit 6 error frame
  // (only together with bit 7), bit 7 free identifier; then the identifier (free: 2 bytes, 11 bits,
  // or 4 bytes, 29 bits, when extended; else 1 byte choosing one of `ids`), then `length` data bytes.
  can::CanFrame frame(std::initializer_list<std::uint32_t> ids) {
    can::CanFrame f;
    const std::uint8_t c = u8();
    const unsigned len = c & 0x0Fu;
    f.len = static_cast<std::uint8_t>(len > 8 ? 8 : len);
    f.rtr = (c & 0x10u) != 0;
    f.extended = (c & 0x20u) != 0;
    if ((c & 0x80u) != 0 || ids.size() == 0) {
      f.error = (c & 0x40u) != 0;
      f.id = f.extended ? (u32() & 0x1FFFFFFFu) : (u16() & 0x7FFu);
    } else {
      f.extended = false;  // the chosen identifiers are 11-bit
      f.id = *(ids.begin() + (u8() % ids.size()));
    }
    for (std::size_t i = 0; i < f.len; ++i) f.data[i] = u8();
    return f;
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

}  // namespace hdtorque::fuzz
