// The RT controller is constructed from a design value and designs nothing: this test links only the
// RT library hdt_control (no design library, no Eigen) and builds the ControllerDesign by hand.
//
// With every block the identity (P = 1, Q_im P^-1 = 1, Q_do = Q_do P^-1 = 1), the AFC off and
// D = 1, per cycle k: v_d = v[k-1], ym = v_d, u_fb = r − (y − ym), ξ = y − v_d, u = sat(u_fb).
#include <gtest/gtest.h>

#include "daemon/control/controller.h"
#include "daemon/control/controller_design.h"

using namespace hdtorque::control;

namespace {

ControllerDesign identity_design() {
  ControllerDesign d;
  d.config.afc.mode = AfcMode::off;
  d.config.afc.harmonics.clear();
  d.config.model_delay_cycles = 1.0;
  d.config.torque_limit_nm = 10.0;
  d.settle_cycles = 3;
  d.reference_delay_cycles = 7.5;
  return d;  // SosCascade{} has no sections: the identity
}

}  // namespace

TEST(ControllerFromDesign, keeps_the_design_it_is_given) {
  ControllerDesign d = identity_design();
  d.model.count = 1;
  d.model.sections[0] = Biquad{0.5, 0.0, 0.0, -0.5, 0.0};  // y[k] = 0.5 x[k] + 0.5 y[k-1]
  const TorqueController c(d);
  EXPECT_EQ(c.model().count, 1u);
  EXPECT_EQ(c.model().sections[0].b0, 0.5);
  EXPECT_EQ(c.imc_controller().count, 0u);
  EXPECT_EQ(c.dob_filter().count, 0u);
  EXPECT_EQ(c.dob_inverse().count, 0u);
  EXPECT_EQ(c.reference_delay_cycles(), 7.5);
  EXPECT_EQ(c.config().torque_limit_nm, 10.0);
  EXPECT_EQ(c.afc_mode(), AfcMode::off);
  EXPECT_EQ(c.harmonic_count(), 0u);
}

TEST(ControllerFromDesign, steps_the_identity_blocks) {
  TorqueController c(identity_design());
  ControllerInput in;
  in.r_nm = 2.0;
  in.y_nm = 0.5;
  ControllerOutput o = c.step(in);  // v_d = 0: ym = 0, u_fb = 2 − 0.5, ξ = 0.5
  EXPECT_TRUE(o.valid);
  EXPECT_DOUBLE_EQ(o.y_model_nm, 0.0);
  EXPECT_DOUBLE_EQ(o.u_fb_nm, 1.5);
  EXPECT_DOUBLE_EQ(o.xi_nm, 0.5);
  EXPECT_DOUBLE_EQ(o.u_ff_nm, 0.0);
  EXPECT_DOUBLE_EQ(o.u_nm, 1.5);
  o = c.step(in);  // v_d = 1.5: ym = 1.5, u_fb = 2 − (0.5 − 1.5) = 3, ξ = 0.5 − 1.5
  EXPECT_DOUBLE_EQ(o.y_model_nm, 1.5);
  EXPECT_DOUBLE_EQ(o.u_fb_nm, 3.0);
  EXPECT_DOUBLE_EQ(o.xi_nm, -1.0);
  in.r_nm = 100.0;  // saturated at the design's torque limit
  o = c.step(in);
  EXPECT_TRUE(o.saturated);
  EXPECT_DOUBLE_EQ(o.u_nm, 10.0);
  EXPECT_EQ(c.state().saturated_steps, 1u);
}
