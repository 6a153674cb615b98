// hd-vdrive's drive profile (--profile): the parser's values and its located errors, the checks of a
// profile against the EDS it comes with, and the program's exit status 2 on a bad profile.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/config_node.h"
#include "vcan_sim/vdrive/drive_profile.h"
#include "vcan_sim/vdrive/virtual_drive.h"

namespace hdtorque::vdrive {
namespace {

const std::string kSrc = HDT_SOURCE_DIR;

DriveProfile parse(const std::string& text) {
  ConfigNode root = ConfigNode::load_string(text, "p.yaml");
  return load_drive_profile(root);
}

std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(DriveProfile, shipped_profiles_give_the_contract_values) {
  const DriveProfile e = load_drive_profile(kSrc + "/config/drives/epos4-vdrive.yaml");
  EXPECT_EQ(e.rated_base, RatedBase::torque);
  EXPECT_EQ(e.rated_object.index, 0x6076);
  EXPECT_DOUBLE_EQ(e.rated_unit, 1e-6);  // uNm
  EXPECT_EQ(e.device_type.value_or(0), 0x00020192u);
  ASSERT_TRUE(e.sensor_object.has_value());
  EXPECT_EQ(e.sensor_object->index, 0x3160);
  EXPECT_EQ(e.sensor_object->subindex, 1);
  const DriveProfile c = load_drive_profile(kSrc + "/config/drives/c5e-vdrive.yaml");
  EXPECT_EQ(c.rated_base, RatedBase::current);
  EXPECT_EQ(c.rated_object.index, 0x203B);
  EXPECT_EQ(c.rated_object.subindex, 1);
  EXPECT_DOUBLE_EQ(c.rated_unit, 1e-3);  // mA
  EXPECT_DOUBLE_EQ(c.torque_constant_nm_per_a, 0.25);
  EXPECT_EQ(c.position_side, PositionSide::output);
  EXPECT_FALSE(c.device_type.has_value());  // the EDS has it
}

TEST(DriveProfile, bad_keys_name_file_line_and_key) {
  struct Case {
    const char* yaml;
    const char* expect;  // start of what()
  };
  const Case cases[] = {
      {"gear: {ratio: 2}\ngearing: 1\n", "p.yaml:2: gearing: "},
      {"rated_torque: {object: 0x60761:00}\n", "p.yaml:1: rated_torque.object: '0x60761:00' is not an object"},
      {"rated_torque: {object: 0x6076:00}\nrated_current: {object: 0x203B:01, torque_constant_nm_per_a: 1}\n",
       "p.yaml:2: rated_current: give one of rated_torque and rated_current"},
      {"rated_current:\n  object: 0x203B:01\n  unit: mA\n",
       "p.yaml:2: rated_current.torque_constant_nm_per_a: required"},
      {"rated_torque: {object: 0x6076:00, unit: Nm}\n", "p.yaml:1: rated_torque.unit: "},
      {"gear:\n  ratio: 50\n  efficiency: 1.5\n", "p.yaml:3: gear.efficiency: "},
      {"sensor: {object: 0x3160:01, mv_per_nm: 100, v_per_nm: 0.1}\n",
       "p.yaml:1: sensor: give exactly one of mv_per_nm and v_per_nm"},
      {"position:\n  side: load\n", "p.yaml:2: position.side: "},
      {"device_type: -1\n", "p.yaml:1: device_type: "},
      {"- 1\n", "p.yaml:1: (top level): "},
  };
  for (const Case& c : cases) {
    const std::string what = error_of(c.yaml);
    EXPECT_EQ(what.rfind(c.expect, 0), 0u) << c.yaml << "\n -> " << what;
  }
}

TEST(DriveProfile, object_references_are_hexadecimal_index_and_subindex) {
  ObjectRef r;
  ASSERT_TRUE(parse_object_ref("0x203B:01", r));
  EXPECT_EQ(r.index, 0x203B);
  EXPECT_EQ(r.subindex, 1);
  ASSERT_TRUE(parse_object_ref("6064", r));
  EXPECT_EQ(r.index, 0x6064);
  EXPECT_EQ(r.subindex, 0);
  ASSERT_TRUE(parse_object_ref("0x3160:0A", r));
  EXPECT_EQ(r.subindex, 10);
  EXPECT_FALSE(parse_object_ref("0x3160:100", r));
  EXPECT_FALSE(parse_object_ref("0x6076:", r));
  EXPECT_FALSE(parse_object_ref("rated", r));
  EXPECT_EQ(object_ref_text(ObjectRef{0x203B, 1, 0}), "0x203B:01");
}

TEST(DriveProfile, an_object_the_eds_lacks_is_refused_at_the_profile_line) {
  VdriveConfig cfg;
  cfg.eds_path = kSrc + "/tests/data/eds/c5e_cst.eds";
  cfg.profile = parse("gear: {ratio: 50}\nrated_torque: {object: 0x6076:00, unit: mNm}\n");
  try {
    VirtualDrive d(cfg);
    FAIL() << "accepted a rated torque object the C5-E does not have";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("p.yaml:2: rated_torque.object: 0x6076:00 is not in ", 0), 0u) << e.what();
  }
  cfg.profile = parse("rated_current: {object: 0x203B:01, torque_constant_nm_per_a: 0.25}\n"
                      "sensor: {object: 0x1008:00, mv_per_nm: 10}\n");
  try {
    VirtualDrive d(cfg);
    FAIL() << "accepted a sensor object that is not in the file";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("p.yaml:2: sensor.object: 0x1008:00 is not in ", 0), 0u) << e.what();
  }
}

TEST(DriveProfile, rated_current_gear_and_efficiency_set_the_output_torque_per_permille) {
  VdriveConfig cfg;
  cfg.eds_path = kSrc + "/tests/data/eds/c5e_cst.eds";
  cfg.profile = load_drive_profile(kSrc + "/config/drives/c5e-vdrive.yaml");
  VirtualDrive d(cfg);
  // 1000 mA (0x203B:01 default) x 0.25 Nm/A x 50 x 0.8 / 1000.
  EXPECT_NEAR(d.output_nm_per_permille(), 0.01, 1e-12);
  VdriveConfig builtin;
  VirtualDrive b(builtin);
  EXPECT_NEAR(b.output_nm_per_permille(), 0.035, 1e-12);  // 35000 mNm / 1000, as before
}

TEST(VdriveProgram, a_bad_profile_exits_2_with_the_located_error) {
  const auto dir = std::filesystem::temp_directory_path() / ("vdrive-profile-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string prof = (dir / "bad.yaml").string();
  std::ofstream(prof) << "gear:\n  ratio: 0\n";
  const std::string cmd = std::string(HDT_BIN_DIR) + "/hd-vdrive --config " + kSrc + "/config/vdrive.yaml --eds " +
                          kSrc + "/tests/data/eds/c5e_cst.eds --profile " + prof + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
  const int status = ::pclose(p);
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(WIFEXITED(status)) << out;
  EXPECT_EQ(WEXITSTATUS(status), 2) << out;
  EXPECT_NE(out.find(prof + ":2: gear.ratio: "), std::string::npos) << out;
}

}  // namespace
}  // namespace hdtorque::vdrive
