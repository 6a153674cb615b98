// The plant's RT path (advance, sample) allocates nothing: global operator new is counted around it.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "vcan_sim/plant/plant.h"

// The replacements below pair malloc/free on purpose.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
}  // namespace

void* operator new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace hdtorque::plant {
namespace {

TEST(PlantRt, advance_and_sample_allocate_nothing) {
  PlantConfig c;  // full plant: moving load, two harmonics, noise, ADC
  Plant p(c, 3);
  p.advance(1.0, 1e-3);
  g_allocations = 0;
  g_counting = true;
  double acc = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const auto o = p.sample();
    acc += o.sensor_torque_nm;
    // Every 7th cycle a different dt: the discretisation is recomputed in place.
    p.advance(-35.4 * std::sin(o.theta_m_rad / 50.0), k % 7 == 0 ? 1.3e-3 : 1e-3);
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_TRUE(std::isfinite(acc));
  // The counter works: a vector allocation is seen.
  g_counting = true;
  auto* v = new std::vector<double>(10);
  g_counting = false;
  delete v;
  EXPECT_GE(g_allocations.load(), 1);
}

}  // namespace
}  // namespace hdtorque::plant
