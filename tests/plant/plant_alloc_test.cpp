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

TEST(PlantRt, gear_effects_allocate_nothing) {
  PlantConfig c;  // every gear effect on
  c.gear.current_loop = {800.0, 1.5e-4};
  c.gear.compliance.enabled = true;
  c.gear.compliance.stiffness_nm_per_rad = {3.1e4, 5.0e4, 5.7e4};
  c.gear.compliance.torque_breaks_nm = {7.0, 25.0};
  c.gear.compliance.hysteresis_nm = 0.5;
  c.gear.compliance.lost_motion_rad = 1e-4;
  c.gear.friction = {true, 0.5, 0.8, 0.2, 0.001, 20.0, 0.5};
  c.gear.transmission_error.harmonics = {{2, 0.1, 0.3, 0.0}, {4, 0.05, 0.1, 1.0}};
  c.gear.sensor = {500.0, 0.1, 0.2, 0.01, 60.0};
  Plant p(c, 3);
  p.advance(1.0, 1e-3);
  const test::AllocationCount rt;
  double acc = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const auto o = p.sample();
    acc += o.sensor_torque_nm;
    p.advance(-35.4 * std::sin(o.theta_m_rad / 50.0), k % 7 == 0 ? 1.3e-3 : 1e-3);
  }
  EXPECT_EQ(rt.count(), 0);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
}  // namespace hdtorque::plant
