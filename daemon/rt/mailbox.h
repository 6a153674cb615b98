// Mailbox<T>: latest-value hand-over from one writer thread (publish) to one reader thread
// (take), lock-free (triple buffer).
//
// Either side may be the RT thread: the owner's wrappers name the calling side (e.g. the cycle
// publishes each axis' snapshot from the RT thread and the service takes it on a non-RT thread).
// The writer publishes whole values; the reader takes the newest published value, if any. Neither
// side ever waits; a value that is overwritten before the reader looked at it is simply superseded
// (count in overwritten()). Use it for state-like values (snapshots, a reference value); use
// SpscRing for events that must all arrive in order.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <type_traits>

#include "common/rt_annotations.h"
namespace hdtorque::rt {

template <typename T>
class Mailbox {
  static_assert(std::is_trivially_copyable_v<T>, "values are copied by value");

 public:
  // Writer side (single writer).
  void publish(const T& v) noexcept HDT_NONBLOCKING {
    buf_[write_] = v;
    const std::uint8_t prev =
        middle_.exchange(static_cast<std::uint8_t>(write_ | kFresh), std::memory_order_acq_rel);
    if (prev & kFresh) overwritten_.fetch_add(1, std::memory_order_relaxed);
    write_ = prev & kIndex;
  }

  // Reader side (single reader): true and the newest value when something new was published
  // since the last successful take.
  bool take(T& out) noexcept HDT_NONBLOCKING {
    if (!(middle_.load(std::memory_order_acquire) & kFresh)) return false;
    const std::uint8_t prev = middle_.exchange(read_, std::memory_order_acq_rel);
    read_ = prev & kIndex;
    out = buf_[read_];
    return true;
  }

  std::uint64_t overwritten() const noexcept {
    return overwritten_.load(std::memory_order_relaxed);
  }

 private:
  static constexpr std::uint8_t kIndex = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;
  std::array<T, 3> buf_{};
  std::uint8_t write_ = 0;                    // owned by the writer
  std::uint8_t read_ = 1;                     // owned by the reader
  std::atomic<std::uint8_t> middle_{2};       // index of the spare buffer, | kFresh when new
  std::atomic<std::uint64_t> overwritten_{0};
};

}  // namespace hdtorque::rt
