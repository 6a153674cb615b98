// Unit tests for bugs the fuzzers found (docs/reliability.md, section 3), beside the raw inputs kept
// in regressions/<target>/: each names the behaviour that was wrong.
#include <gtest/gtest.h>

#include <string>

#include "common/config_node.h"
#include "daemon/config/daemon_config.h"

// F1: ConfigNode::elements(key) on a missing key threw YAML::InvalidNode (not a ConfigError), which
// terminated hdtorqued when its configuration had no `axes:` list.
TEST(FuzzRegression, missing_list_key_is_a_config_error_with_its_line) {
  auto root = hdtorque::ConfigNode::load_string("bus:\n  interface: can0\n", "f1.yaml");
  try {
    (void)root.elements("axes");
    FAIL() << "no error for a missing list";
  } catch (const hdtorque::ConfigError& e) {
    EXPECT_EQ(e.file(), "f1.yaml");
    EXPECT_EQ(e.key_path(), "axes");
    EXPECT_NE(e.reason().find("required list is missing"), std::string::npos) << e.what();
  }
}

TEST(FuzzRegression, daemon_config_without_axes_is_refused_with_file_and_key) {
  try {
    (void)hdtorque::daemon::load_daemon_config_string("bus: {interface: can0}\ncycle: {period_us: 1000}\n",
                                                      "f1.yaml");
    FAIL() << "a configuration without axes was accepted";
  } catch (const hdtorque::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("f1.yaml:", 0), 0u) << what;
    EXPECT_NE(what.find("axes"), std::string::npos) << what;
  }
}
