// `axes[].eds`: the axis checked against its drive's EDS before the first boot (eds_check.h), one
// test per defect class on hd-vdrive's own EDS with that defect put in, and the shipped
// configurations pointed at the fixture EDS files of two vendor drives (tests/data/eds/).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/config/daemon_config.h"
#include "daemon/hdtorqued/eds_check.h"

namespace hdtorque::daemon {
namespace {

std::string src(const std::string& rel) { return std::string(HDT_SOURCE_DIR) + "/" + rel; }

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

// A fresh folder for one test.
std::string folder(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/hdt-eds-" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// A shipped configuration with `eds: drive.eds` added to every axis, written to `dir`, the EDS text
// next to it. Returns the configuration's path.
std::string setup(const std::string& dir, const std::string& shipped, const std::string& eds_text) {
  std::istringstream in(read_file(src("config/" + shipped)));
  std::string out, line;
  while (std::getline(in, line)) {
    out += line + "\n";
    if (line.rfind("  - name: ", 0) == 0) out += "    eds: drive.eds\n";
  }
  write_file(dir + "/" + shipped, out);
  write_file(dir + "/drive.eds", eds_text);
  return dir + "/" + shipped;
}

// EDS text edits: set `key` in `[section]` (added when absent), or remove sections.
std::string set_key(const std::string& eds, const std::string& section, const std::string& key,
                    const std::string& value) {
  std::istringstream in(eds);
  std::string out, line;
  bool inside = false, done = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '[') {
      if (inside && !done) {
        out += key + "=" + value + "\n";
        done = true;
      }
      inside = line == "[" + section + "]";
    } else if (inside && line.rfind(key + "=", 0) == 0) {
      out += key + "=" + value + "\n";
      done = true;
      continue;
    }
    out += line + "\n";
  }
  return out;
}

std::string remove_sections(const std::string& eds, const std::vector<std::string>& sections) {
  std::istringstream in(eds);
  std::string out, line;
  bool skip = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '[') {
      skip = false;
      for (const auto& s : sections) skip = skip || line == "[" + s + "]";
    }
    if (!skip) out += line + "\n";
  }
  return out;
}

std::string vdrive_eds() { return read_file(src("config/hd-vdrive.eds")); }

std::vector<std::string> check(const std::string& cfg_path) {
  return check_axes_against_eds_non_rt(load_daemon_config(cfg_path));
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& l : v) s += l + "\n";
  return s;
}

// The one line naming `object` ("0x1017:00"), or "" when there is none.
std::string line_for(const std::vector<std::string>& v, const std::string& object) {
  for (const auto& l : v) {
    if (l.find(": " + object + " \"") != std::string::npos) return l;
  }
  return "";
}

int run_check_config(const std::string& file, std::string& out) {
  const std::string cmd = std::string(HDT_BIN_DIR) + "/hdtorqued --check-config " + file + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return -1;
  char buf[1024];
  out.clear();
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int st = pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace

TEST(EdsCheck, shipped_configs_pass_against_hd_vdrive_eds) {
  const std::string dir = folder("vdrive");
  for (const char* f : {"hdtorqued.yaml", "hdtorqued-2axes.yaml", "hdtorqued-demo.yaml"}) {
    const auto p = check(setup(dir, f, vdrive_eds()));
    EXPECT_TRUE(p.empty()) << f << ":\n" << joined(p);
  }
}

TEST(EdsCheck, eds_path_is_relative_to_the_config_folder_and_must_not_be_empty) {
  const std::string dir = folder("path");
  const DaemonConfig c = load_daemon_config(setup(dir, "hdtorqued.yaml", vdrive_eds()));
  EXPECT_EQ(c.axes[0].eds_file, "drive.eds");
  EXPECT_EQ(std::filesystem::path(c.axes[0].eds_path), std::filesystem::path(dir) / "drive.eds");
  std::string text = read_file(dir + "/hdtorqued.yaml");
  text.replace(text.find("eds: drive.eds"), 14, "eds: \"\"");
  write_file(dir + "/empty.yaml", text);
  try {
    (void)load_daemon_config(dir + "/empty.yaml");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key_path(), "axes[0].eds");
    EXPECT_NE(e.reason().find("empty path"), std::string::npos) << e.what();
  }
  // An EDS that is not there is one located line.
  std::filesystem::remove(dir + "/drive.eds");
  const auto p = check(dir + "/hdtorqued.yaml");
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find(": axes[0].eds: cannot use the EDS: "), std::string::npos) << p[0];
  EXPECT_NE(p[0].find("cannot open EDS file"), std::string::npos) << p[0];
}

TEST(EdsCheck, an_object_the_boot_writes_absent_from_the_eds_is_named_with_its_config_key) {
  const std::string dir = folder("absent");
  const std::string cfg = setup(dir, "hdtorqued.yaml", remove_sections(vdrive_eds(), {"1017"}));
  const auto p = check(cfg);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  const int line = ConfigNode::load_file(cfg).child("canopen").line_of("heartbeat_period_ms");
  EXPECT_EQ(p[0], cfg + ":" + std::to_string(line) +
                      ": canopen.heartbeat_period_ms: 0x1017:00 \"producer heartbeat time\" in drive.eds: absent "
                      "from the EDS; the boot writes it; the drive has no heartbeat producer; the boot always writes it");
}

TEST(EdsCheck, a_drive_without_master_supervision_is_refused_unless_the_config_accepts_it) {
  // No 0x6007 and no 0x1016: the drive would keep its last torque when the master dies.
  const std::string dir = folder("nosupervision");
  const std::string eds = remove_sections(vdrive_eds(), {"6007", "1016", "1016sub0", "1016sub1"});
  const std::string cfg = setup(dir, "hdtorqued.yaml", eds);
  const auto p = check(cfg);
  ASSERT_EQ(p.size(), 2u) << joined(p);
  const std::string all = joined(p);
  EXPECT_NE(all.find("canopen.abort_connection_option: 0x6007:00"), std::string::npos) << all;
  EXPECT_NE(all.find("canopen.require_heartbeat_consumer: 0x1016:01"), std::string::npos) << all;
  EXPECT_NE(all.find("keeps its last torque when the master dies"), std::string::npos) << all;
  // Accepted when the configuration says the drive supervises the master another way.
  std::string text = read_file(cfg);
  const auto at = text.find("require_heartbeat_consumer: true");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, std::string("require_heartbeat_consumer: true").size(), "require_heartbeat_consumer: false");
  write_file(cfg, text);
  EXPECT_TRUE(check(cfg).empty()) << joined(check(cfg));
}

TEST(EdsCheck, an_object_of_another_size_than_the_boot_writes_is_refused) {
  const std::string dir = folder("type");
  const auto p = check(setup(dir, "hdtorqued.yaml", set_key(vdrive_eds(), "1017", "DataType", "0x0007")));
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find(": canopen.heartbeat_period_ms: 0x1017:00 \"Producer heartbeat time (ms)\" in drive.eds: "
                      "data type UNSIGNED32 (4 bytes), the boot writes UNSIGNED16 (2 bytes); "),
            std::string::npos)
      << p[0];
}

TEST(EdsCheck, a_read_only_object_the_boot_writes_is_refused) {
  const std::string dir = folder("ro");
  const auto p = check(setup(dir, "hdtorqued.yaml", set_key(vdrive_eds(), "1006", "AccessType", "ro")));
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find(": cycle.period_us: 0x1006:00 "), std::string::npos) << p[0];
  EXPECT_NE(p[0].find("not writable (AccessType ro); the boot writes it; "), std::string::npos) << p[0];
}

TEST(EdsCheck, a_mapped_object_that_is_not_mappable_in_that_direction_is_refused) {
  const std::string dir = folder("mappable");
  std::string eds = set_key(vdrive_eds(), "6064", "PDOMapping", "0");
  eds = set_key(eds, "6071", "AccessType", "rwr");  // mappable, but into TPDOs only
  const auto p = check(setup(dir, "hdtorqued.yaml", eds));
  EXPECT_EQ(p.size(), 2u) << joined(p);
  const std::string pos = line_for(p, "0x6064:00");
  EXPECT_NE(pos.find(": axes[0].eds: 0x6064:00 "), std::string::npos) << joined(p);
  EXPECT_NE(pos.find("not mappable (PDOMapping=0); mapped into TPDO1; "), std::string::npos) << pos;
  const std::string tgt = line_for(p, "0x6071:00");
  EXPECT_NE(tgt.find("cannot be received in an RPDO (AccessType rwr, mappable into TPDOs only); mapped into RPDO1"),
            std::string::npos)
      << joined(p);
}

TEST(EdsCheck, a_mapping_with_fewer_entries_than_the_pdo_maps_and_a_missing_pdo_are_refused) {
  const std::string dir = folder("capacity");
  std::string eds = remove_sections(vdrive_eds(), {"1A00sub3", "1A00sub4", "1A00sub5", "1A00sub6", "1A00sub7",
                                                   "1A00sub8", "1801", "1801sub0", "1801sub1", "1801sub2",
                                                   "1A01", "1A01sub0", "1A01sub1"});
  const auto p = check(setup(dir, "hdtorqued-demo.yaml", eds));
  const std::string cap = line_for(p, "0x1A00:00");
  EXPECT_NE(cap.find(": axes[0].pdo.tpdo_cob_id: 0x1A00:00 "), std::string::npos) << joined(p);
  EXPECT_NE(cap.find("mapping capacity 2 entries, TPDO1 maps 3; map at most 2 objects into TPDO1"),
            std::string::npos)
      << cap;
  const std::string missing = line_for(p, "0x1801:01");
  EXPECT_NE(missing.find(": axes[0].pdo.sample_counter_cob_id: 0x1801:01 "), std::string::npos) << joined(p);
  EXPECT_NE(missing.find("absent from the EDS: the drive has 1 TPDOs, not TPDO2"), std::string::npos) << missing;
}

TEST(EdsCheck, a_device_that_is_not_a_cia_402_drive_is_refused) {
  const std::string dir = folder("devtype");
  const auto p = check(setup(dir, "hdtorqued.yaml", set_key(vdrive_eds(), "1000", "DefaultValue", "0x00020191")));
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find(": axes[0].identity.device_type: 0x1000:00 "), std::string::npos) << p[0];
  EXPECT_NE(p[0].find("device type 0x00020191: device profile 401, not 402; "), std::string::npos) << p[0];
}

TEST(EdsCheck, dcf_parameter_value_wins_over_the_default) {
  const std::string dir = folder("dcf");
  // The EDS default is fine; the value configured on this device (DCF) is not.
  const auto p = check(setup(dir, "hdtorqued.yaml", set_key(vdrive_eds(), "1000", "ParameterValue", "0x00040192")));
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find("device type 0x00040192, the boot expects 0x00020192; if this is the drive, set "
                      "axes[0].identity.device_type: 0x00040192"),
            std::string::npos)
      << p[0];
}

TEST(EdsCheck, identity_given_in_the_config_must_match_the_device_info_of_the_eds) {
  const std::string dir = folder("identity");
  const std::string cfg = setup(dir, "hdtorqued.yaml", vdrive_eds());
  std::string text = read_file(cfg);
  const std::string dt = "      device_type: 0x00020192\n";
  text.replace(text.find(dt), dt.size(), dt + "      vendor_id: 0x000000FB\n      product_code: 0x48440402\n");
  write_file(cfg, text);
  const auto p = check(cfg);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  const int line = ConfigNode::load_file(cfg).elements("axes")[0].child("identity").line_of("vendor_id");
  EXPECT_EQ(p[0].rfind(cfg + ":" + std::to_string(line) + ": axes[0].identity.vendor_id: 0x1018:01 ", 0), 0u) << p[0];
  EXPECT_NE(p[0].find("[DeviceInfo] VendorNumber is 0x00000000, the configuration expects 0x000000FB"),
            std::string::npos)
      << p[0];
}

TEST(EdsCheck, sdo_entries_are_parsed_with_ranges_and_checked_for_existence_access_and_type) {
  const std::string dir = folder("sdo");
  const std::string cfg = setup(dir, "hdtorqued.yaml", read_file(src("tests/data/eds/c5e_cst.eds")));
  std::string text = read_file(cfg);
  const std::string at = "    eds: drive.eds\n";
  const std::string entries =
      "    sdo:\n"
      "      - {index: 0x6072, subindex: 0, type: u16, value: 1000}\n"   // fine
      "      - {index: 0x6073, subindex: 0, type: u16, value: 1000}\n"   // absent
      "      - {index: 0x1000, subindex: 0, type: u32, value: 1}\n"      // read-only
      "      - {index: 0x6060, subindex: 0, type: u16, value: 10}\n";    // INTEGER8
  text.replace(text.find(at), at.size(), at + entries);
  write_file(cfg, text);
  const DaemonConfig c = load_daemon_config(cfg);
  ASSERT_EQ(c.axes[0].sdo.size(), 4u);
  EXPECT_EQ(c.axes[0].sdo[0].index, 0x6072);
  EXPECT_EQ(c.axes[0].sdo[0].bytes, 2);
  EXPECT_EQ(c.axes[0].sdo[0].value, 1000);
  const auto p = check_axes_against_eds_non_rt(c);
  const std::string all = joined(p);
  const auto lines = ConfigNode::load_file(cfg).elements("axes")[0].elements("sdo");
  const auto has = [&](int k, const std::string& what) {
    return all.find(cfg + ":" + std::to_string(lines[std::size_t(k)].line()) + ": axes[0].sdo[" + std::to_string(k) +
                    "]: " + what) != std::string::npos;
  };
  EXPECT_FALSE(all.find("axes[0].sdo[0]") != std::string::npos) << all;
  EXPECT_TRUE(has(1, "0x6073:00 \"sdo entry 1\" in drive.eds: absent from the EDS")) << all;
  EXPECT_TRUE(has(2, "0x1000:00 \"Device Type\" in drive.eds: not writable (AccessType ro)")) << all;
  EXPECT_TRUE(has(3, "0x6060:00 \"Modes of operation\" in drive.eds: data type INTEGER8 (1 byte), the entry is u16 (2 bytes)"))
      << all;
  // Ranges of the loader.
  for (const auto& [bad, reason] : std::vector<std::pair<std::string, std::string>>{
           {"{index: 0x0FFF, subindex: 0, type: u8, value: 1}", "index"},
           {"{index: 0x6072, subindex: 0, type: u8, value: 256}", "value"},
           {"{index: 0x6072, subindex: 0, type: i8, value: -129}", "value"},
           {"{index: 0x6072, subindex: 0, type: f32, value: 1}", "type"},
           {"{index: 0x6072, subindex: 0, type: u8}", "value"}}) {
    std::string t = read_file(cfg);
    t.replace(t.find("{index: 0x6072, subindex: 0, type: u16, value: 1000}"), 52, bad);
    write_file(dir + "/bad.yaml", t);
    try {
      (void)load_daemon_config(dir + "/bad.yaml");
      ADD_FAILURE() << bad << ": no error";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key_path(), "axes[0].sdo[0]." + reason) << e.what();
    }
  }
}

TEST(EdsCheck, shipped_configs_against_the_epos4_fixture_name_every_missing_object) {
  const std::string eds = read_file(src("tests/data/eds/epos4_cst.eds"));
  const std::string dir = folder("epos4");
  for (const char* f : {"hdtorqued.yaml", "hdtorqued-2axes.yaml", "hdtorqued-demo.yaml"}) {
    const auto p = check(setup(dir, f, eds));
    const std::string all = joined(p);
    // 0x1006 and 0x6072 may be absent: the boot leaves them out.
    EXPECT_EQ(line_for(p, "0x1006:00"), "") << f << ":\n" << all;
    EXPECT_EQ(line_for(p, "0x6072:00"), "") << f << ":\n" << all;
    EXPECT_NE(line_for(p, "0x2110:00").find(".pdo.torque_sensor_index: 0x2110:00 \"sensor torque\" in drive.eds: "
                                            "absent from the EDS; the boot maps it into TPDO1"),
              std::string::npos)
        << f << ":\n" << all;
    const bool demo = std::string(f) == "hdtorqued-demo.yaml";
    EXPECT_EQ(!line_for(p, "0x1019:00").empty(), demo) << f << ":\n" << all;
    EXPECT_EQ(!line_for(p, "0x2111:00").empty(), demo) << f << ":\n" << all;
    // 0x1000 has no value in this EDS: nothing to compare; 0x6076 exists.
    EXPECT_EQ(line_for(p, "0x1000:00"), "") << all;
    EXPECT_EQ(line_for(p, "0x6076:00"), "") << all;
  }
}

TEST(EdsCheck, shipped_configs_against_the_c5e_fixture_name_every_missing_object) {
  const std::string eds = read_file(src("tests/data/eds/c5e_cst.eds"));
  const std::string dir = folder("c5e");
  for (const char* f : {"hdtorqued.yaml", "hdtorqued-2axes.yaml", "hdtorqued-demo.yaml"}) {
    const auto p = check(setup(dir, f, eds));
    const std::string all = joined(p);
    EXPECT_NE(line_for(p, "0x2110:00").find("absent from the EDS"), std::string::npos) << f << ":\n" << all;
    EXPECT_NE(line_for(p, "0x1000:00").find(".identity.device_type: 0x1000:00 \"Device Type\" in drive.eds: device "
                                            "type 0x00060192, the boot expects 0x00020192"),
              std::string::npos)
        << f << ":\n" << all;
    EXPECT_NE(line_for(p, "0x6076:00").find(".limits.rated_torque_nm: 0x6076:00 "), std::string::npos) << all;
    EXPECT_EQ(line_for(p, "0x1006:00"), "") << all;  // the C5-E has it
    EXPECT_EQ(line_for(p, "0x1019:00"), "") << all;
    EXPECT_EQ(!line_for(p, "0x2111:00").empty(), std::string(f) == "hdtorqued-demo.yaml") << all;
  }
}

TEST(EdsCheck, check_config_exits_2_with_one_located_line_per_problem) {
  const std::string dir = folder("cli");
  const std::string cfg = setup(dir, "hdtorqued.yaml", read_file(src("tests/data/eds/epos4_cst.eds")));
  std::string out;
  EXPECT_EQ(run_check_config(cfg, out), 2) << out;
  const auto expected = check(cfg);
  ASSERT_EQ(expected.size(), 1u) << out;
  EXPECT_EQ(out, joined(expected));
  // The same configuration against hd-vdrive's EDS is valid.
  write_file(dir + "/drive.eds", vdrive_eds());
  EXPECT_EQ(run_check_config(cfg, out), 0) << out;
  EXPECT_NE(out.find("valid"), std::string::npos) << out;
}

}  // namespace hdtorque::daemon
