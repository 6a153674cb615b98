// The plant's RT path (advance, sample) allocates nothing: global operator new is counted around it.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tests/support/alloc_counter.h"
#include "vcan_sim/plant/plant.h"

namespace hdtorque::plant {
namespace {

TEST(PlantRt, advance_and_sample_allocate_nothing) {
  PlantConfig c;  // full plant: moving load, two harmonics, noise, ADC
  Plant p(c, 3);
  p.advance(1.0, 1e-3);
  const test::AllocationCount rt;
  double acc = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const auto o = p.sample();
    acc += o.sensor_torque_nm;
    // Every 7th cycle a different dt: the discretisation is recomputed in place.
    p.advance(-35.4 * std::sin(o.theta_m_rad / 50.0), k % 7 == 0 ? 1.3e-3 : 1e-3);
  }
  EXPECT_EQ(rt.count(), 0);
  EXPECT_TRUE(std::isfinite(acc));
  // The counter works: a vector allocation is seen.
  const test::AllocationCount probe;
  auto* v = new std::vector<double>(10);
  EXPECT_GE(probe.count(), 1);
  delete v;
}

}  // namespace
}  // namespace hdtorque::plant
