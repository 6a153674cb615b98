// `hdtorquectl gain H G`: the daemon's stability check of a new AFC gain (law_binding.h
// check_gain_change_non_rt), without a bus.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "daemon/config/law_binding.h"
#include "daemon/law/torque_law.h"

using namespace hdtorque;
using control::AfcMode;

TEST(GainCommand, a_gain_beyond_the_sanity_bound_is_refused_naming_the_largest_stable_gain) {
  const control::ControllerConfig cfg;
  const std::string why = daemon::check_gain_change_non_rt(cfg, AfcMode::dob, {100, 100}, 2, 1e6, 0);
  std::printf("[measured] %s\n", why.c_str());
  EXPECT_EQ(why.rfind("gain 1e+06 for harmonic 2 on axis 0 refused: gain times period exceeds 1", 0), 0u) << why;
  EXPECT_NE(why.find("; largest stable gain 1"), std::string::npos) << why;
}

TEST(GainCommand, an_unstable_dob_gain_is_refused_and_a_stable_one_accepted) {
  const control::ControllerConfig cfg;
  const std::string bad = daemon::check_gain_change_non_rt(cfg, AfcMode::dob, {100, 100}, 4, 300, 1);
  std::printf("[measured] %s\n", bad.c_str());
  EXPECT_EQ(bad.rfind("gain 300 for harmonic 4 on axis 1 refused: AFC loop unstable at harmonic", 0), 0u) << bad;
  EXPECT_NE(bad.find("needs >= 15"), std::string::npos) << bad;
  EXPECT_NE(bad.find("largest stable gain"), std::string::npos) << bad;
  EXPECT_EQ(daemon::check_gain_change_non_rt(cfg, AfcMode::dob, {100, 100}, 4, 120, 1), "");
}

TEST(GainCommand, the_check_uses_the_other_harmonics_present_gains_and_the_active_mode) {
  const control::ControllerConfig cfg;
  // h2 at 150 passes with h4 at 100 but not with h4 at 150 (the two loops add up).
  EXPECT_EQ(daemon::check_gain_change_non_rt(cfg, AfcMode::dob, {100, 100}, 2, 150, 0), "");
  EXPECT_NE(daemon::check_gain_change_non_rt(cfg, AfcMode::dob, {100, 150}, 2, 150, 0), "");
  // Conventional AFC: 3.5 passes, 8 (unstable in the simulator) is refused.
  EXPECT_EQ(daemon::check_gain_change_non_rt(cfg, AfcMode::conventional, {3.5, 3.5}, 2, 3.5, 0), "");
  const std::string conv = daemon::check_gain_change_non_rt(cfg, AfcMode::conventional, {3.5, 3.5}, 2, 8, 0);
  EXPECT_NE(conv.find("gain 8 for harmonic 2 on axis 0 refused"), std::string::npos) << conv;
}

TEST(GainCommand, torque_law_checks_against_its_own_controller_configuration) {
  control::ControllerConfig cfg;
  control::ReferenceConfig ref;
  daemon::TorqueLaw law(cfg, ref);
  EXPECT_EQ(law.controller_config_non_rt().afc.harmonics.size(), 2u);
  EXPECT_EQ(law.check_gain_change_non_rt(2, 50, 0), "");
  EXPECT_NE(law.check_gain_change_non_rt(2, 400, 0), "");
  EXPECT_NE(law.check_gain_change_non_rt(3, 50, 0).find("harmonic not configured"), std::string::npos);
}

// While the AFC is off there is no mode whose gain `gain` could set (Afc::set_gain changes the
// running mode's): the command is refused and says why, instead of answering "gain set".
TEST(GainCommand, torque_law_refuses_a_gain_while_the_afc_is_off_and_says_why) {
  control::ControllerConfig cfg;
  control::ReferenceConfig ref;
  daemon::TorqueLaw law(cfg, ref);
  daemon::LawCommand off;
  off.kind = daemon::LawCommand::Kind::afc_off;
  law.command_from_rt(off);
  ASSERT_EQ(law.afc_mode_from_any(), AfcMode::off);
  const std::string why = law.check_gain_change_non_rt(2, 50, 0);
  EXPECT_NE(why.find("gain 50 for harmonic 2 on axis 0 refused: the AFC is off"), std::string::npos) << why;
  EXPECT_NE(why.find("afc on"), std::string::npos) << why;
  daemon::LawCommand on;
  on.kind = daemon::LawCommand::Kind::afc_on;
  law.command_from_rt(on);
  EXPECT_EQ(law.check_gain_change_non_rt(2, 50, 0), "");
}
