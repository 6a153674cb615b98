// SpscRing<T, N>: a bounded lock-free queue from one producer thread (try_push) to one consumer
// thread (try_pop).
//
// Either side may be the RT thread (commands: non-RT -> RT; telemetry, events: RT -> non-RT); the
// owner's wrappers name the calling side. Capacity N must be a power of two; N - 1 elements can be held. A full ring never blocks:
// try_push returns false and the drop counter is incremented. No allocation after construction
// (storage is inline), T must be trivially copyable.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "common/rt_annotations.h"
namespace hdtorque::rt {

template <typename T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");
  static_assert(std::is_trivially_copyable_v<T>, "elements are copied by value");

 public:
  // Producer side. Wait-free; false (and one more drop) when full.
  bool try_push(const T& v) noexcept HDT_NONBLOCKING {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    const std::size_t next = (head + 1) & (N - 1);
    if (next == tail_.load(std::memory_order_acquire)) {
      drops_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    buf_[head] = v;
    head_.store(next, std::memory_order_release);
    return true;
  }

  // Consumer side. Wait-free; false when empty.
  bool try_pop(T& out) noexcept HDT_NONBLOCKING {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) return false;
    out = buf_[tail];
    tail_.store((tail + 1) & (N - 1), std::memory_order_release);
    return true;
  }

  // Approximate when read from a third thread; exact from either end.
  std::size_t size() const noexcept HDT_NONBLOCKING {
    const std::size_t h = head_.load(std::memory_order_acquire);
    const std::size_t t = tail_.load(std::memory_order_acquire);
    return (h - t) & (N - 1);
  }
  static constexpr std::size_t capacity() noexcept { return N - 1; }
  std::uint64_t drops() const noexcept { return drops_.load(std::memory_order_relaxed); }

 private:
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  alignas(64) std::atomic<std::uint64_t> drops_{0};
  std::array<T, N> buf_{};
};

}  // namespace hdtorque::rt
