#include "common/config_node.h"

#include <gtest/gtest.h>

using hdtorque::ConfigError;
using hdtorque::ConfigNode;

TEST(ConfigNode, reads_typed_values_and_defaults) {
  auto root = ConfigNode::load_string("a: 1.5\nb: 7\nc: true\nname: x\nlist: [1, 2, 3]\n", "t.yaml");
  EXPECT_DOUBLE_EQ(root.get<double>("a"), 1.5);
  EXPECT_EQ(root.get<int>("b"), 7);
  EXPECT_TRUE(root.get<bool>("c"));
  EXPECT_EQ(root.get<std::string>("name"), "x");
  EXPECT_EQ(root.get_doubles("list").size(), 3u);
  EXPECT_EQ(root.get<int>("missing", 42), 42);
  EXPECT_NO_THROW(root.finish());
}

TEST(ConfigNode, unknown_key_names_file_line_path_and_suggests_the_intended_key) {
  auto root = ConfigNode::load_string("dob:\n  cutoff_hz: 180\n  cutof_hz: 200\n", "cfg.yaml");
  auto dob = root.child("dob");
  EXPECT_DOUBLE_EQ(dob.get<double>("cutoff_hz"), 180.0);
  try {
    dob.finish();
    FAIL() << "unknown key accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "cfg.yaml:3: dob.cutof_hz: unknown key; did you mean 'cutoff_hz'?");
  }
}

TEST(ConfigNode, wrong_type_and_range_are_errors_with_line) {
  auto root = ConfigNode::load_string("x: 1\nnode_id: 300\nperiod: abc\n", "c.yaml");
  try {
    root.get_int_in_range("node_id", 1, 127);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 2);
    EXPECT_EQ(e.key_path(), "node_id");
    EXPECT_NE(std::string(e.what()).find("out of range [1, 127]"), std::string::npos);
  }
  try {
    root.get<double>("period");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("expected a number"), std::string::npos);
  }
  EXPECT_THROW(root.get<double>("absent"), ConfigError);
}

TEST(ConfigNode, syntax_error_reports_line) {
  try {
    ConfigNode::load_string("a: 1\nb: [1, 2\n", "bad.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "bad.yaml");
    EXPECT_GT(e.line(), 0);
  }
}

TEST(ConfigNode, non_finite_numbers_are_refused) {
  auto root = ConfigNode::load_string("a: .nan\nb: .inf\n", "n.yaml");
  EXPECT_THROW(root.get<double>("a"), ConfigError);
  EXPECT_THROW(root.get<double>("b"), ConfigError);
}
