// One controller step (and a hold step, a bounded step, a reference rebase) allocates nothing: global operator new is counted around the RT calls.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "daemon/control/angle_estimator.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/design/design_torque_controller.h"
#include "tests/support/alloc_counter.h"

using namespace hdtorque::control;

TEST(ControllerStep, allocates_nothing_in_any_afc_mode) {
  ControllerConfig cfg;
  TorqueController c(design_torque_controller(cfg));
  AngleEstimator est(cfg.estimator, cfg.period_s);
  ReferenceConfig rc;
  rc.type = ReferenceType::eq14;
  rc.steps = {{0.1, 1.0}, {0.2, 0.0}};
  ReferenceGenerator ref(rc);
  EXPECT_GT(hdtorque::test::allocations_so_far(), 0);  // the counter works (construction allocated)
  const hdtorque::test::AllocationCount rt;
  double sink = 0.0, last_u = 0.0;
  for (AfcMode m : {AfcMode::dob, AfcMode::conventional, AfcMode::off, AfcMode::dob}) {
    c.set_afc_mode(m);
    for (int k = 0; k < 2000; ++k) {
      // Every 50th cycle without a sample (hold step), the next one 2 cycles on; a stop-ramp bound
      // with adaptation held in between; the reference rebased once.
      if (k % 50 == 49) {
        c.hold_from_rt(last_u);
        continue;
      }
      const auto a = est.step(68 * k, k % 50 == 0 && k > 0 ? 2u : 1u);
      const double r = ref.step(k * 1e-3, a.theta_m_rad);
      ControllerInput in{r + 0.5 * std::sin(2.0 * a.theta_m_rad), a.theta_m_rad, a.omega_m_rad_s, r};
      if (k > 1500) {
        in.limit_nm = 5.0 * (2000 - k) / 500.0;
        in.hold_adaptation = true;
      }
      if (k == 1000) ref.rebase_from_rt(0.5);
      const auto o = c.step(in);
      last_u = o.u_nm;
      sink += o.u_nm;
    }
    c.set_gain(0, 50.0);
    c.reset_afc();
  }
  c.reset();
  EXPECT_EQ(rt.count(), 0);
  EXPECT_TRUE(std::isfinite(sink));
  // And an allocation is seen when one happens.
  auto* v = new std::vector<int>(10);
  EXPECT_GT(rt.count(), 0);
  delete v;
}
