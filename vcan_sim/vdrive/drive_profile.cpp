#include "vcan_sim/vdrive/drive_profile.h"

#include <cstdio>
#include <cstdlib>

#include "common/config_node.h"

namespace hdtorque::vdrive {

bool parse_object_ref(const std::string& text, ObjectRef& out) {
  // INDEX[:SUB], both hexadecimal with or without 0x.
  auto hex = [](std::string s, unsigned long max, unsigned long& v) {
    if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) s = s.substr(2);
    if (s.empty() || s.size() > 4 || s.find_first_not_of("0123456789ABCDEFabcdef") != std::string::npos) return false;
    v = std::strtoul(s.c_str(), nullptr, 16);
    return v <= max;
  };
  const auto colon = text.find(':');
  unsigned long i = 0, s = 0;
  if (!hex(text.substr(0, colon), 0xFFFF, i)) return false;
  if (colon != std::string::npos && !hex(text.substr(colon + 1), 0xFF, s)) return false;
  out.index = static_cast<std::uint16_t>(i);
  out.subindex = static_cast<std::uint8_t>(s);
  return true;
}

std::string object_ref_text(const ObjectRef& r) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", r.index, r.subindex);
  return buf;
}

namespace {

ObjectRef object_at(ConfigNode& n, const std::string& key) {
  ObjectRef r;
  const std::string text = n.get<std::string>(key);
  if (!parse_object_ref(text, r))
    n.fail(key, "'" + text + "' is not an object INDEX:SUB (e.g. 0x6076:00)");
  r.line = n.line_of(key);
  return r;
}

ConfigNode map_child(ConfigNode& root, const std::string& key) {
  ConfigNode c = root.child(key);
  if (!c.is_map()) c.fail("expected a map");
  return c;
}

}  // namespace

DriveProfile load_drive_profile(ConfigNode& root) {
  DriveProfile p;
  p.file = root.file();
  if (root.raw().IsNull()) return p;
  if (!root.is_map()) root.fail("expected a map of profile keys (rated_torque, gear, position, sensor, ...)");
  if (root.has("device_type")) {
    p.device_type = static_cast<std::uint32_t>(root.get_int_in_range("device_type", 0, UINT32_MAX));
    p.device_type_line = root.line_of("device_type");
  }
  const bool rt = root.has("rated_torque"), rc = root.has("rated_current");
  if (rt && rc) root.fail("rated_current", "give one of rated_torque and rated_current, not both");
  if (rt) {
    ConfigNode n = map_child(root, "rated_torque");
    p.rated_base = RatedBase::torque;
    p.rated_object = object_at(n, "object");
    p.rated_unit = n.get_enum("unit", {"mNm", "uNm"}, "mNm") == "mNm" ? 1e-3 : 1e-6;
    n.finish();
  }
  if (rc) {
    ConfigNode n = map_child(root, "rated_current");
    p.rated_base = RatedBase::current;
    p.rated_object = object_at(n, "object");
    p.rated_unit = n.get_enum("unit", {"mA", "A"}, "mA") == "mA" ? 1e-3 : 1.0;
    p.torque_constant_nm_per_a = n.get_in_range("torque_constant_nm_per_a", 1e-6, 1e4);
    n.finish();
  }
  if (root.has("gear")) {
    ConfigNode n = map_child(root, "gear");
    p.gear_ratio = n.get_in_range("ratio", 1e-3, 1e5, 1.0);
    p.gear_efficiency = n.get_in_range("efficiency", 0.01, 1.0, 1.0);
    n.finish();
  }
  p.max_torque_clip = root.get<bool>("max_torque_clip", true);
  if (root.has("position")) {
    ConfigNode n = map_child(root, "position");
    if (n.has("object")) p.position_object = object_at(n, "object");
    p.position_counts_per_rev = n.get_int_in_range("counts_per_rev", 1, INT32_MAX, 0);
    p.position_side = n.get_enum("side", {"motor", "output"}, "motor") == "motor" ? PositionSide::motor
                                                                                 : PositionSide::output;
    n.finish();
  }
  if (root.has("sensor")) {
    ConfigNode n = map_child(root, "sensor");
    p.sensor_object = object_at(n, "object");
    const bool mv = n.has("mv_per_nm"), v = n.has("v_per_nm");
    if (mv == v) n.fail("give exactly one of mv_per_nm and v_per_nm");
    if (mv) p.sensor_mv_per_nm = n.get_in_range("mv_per_nm", -1e6, 1e6);
    else p.sensor_mv_per_nm = 1000.0 * n.get_in_range("v_per_nm", -1e3, 1e3);
    if (p.sensor_mv_per_nm == 0.0) n.fail(mv ? "mv_per_nm" : "v_per_nm", "must not be 0");
    p.sensor_offset_mv = n.get_in_range("offset_mv", -1e6, 1e6, 0.0);
    p.sensor_noise_mv = n.get_in_range("noise_mv", 0.0, 1e5, 0.0);
    n.finish();
  }
  p.tpdo_inhibit_sync = root.get<bool>("tpdo_inhibit_sync", true);
  root.finish();
  return p;
}

DriveProfile load_drive_profile(const std::string& path) {
  ConfigNode root = ConfigNode::load_file(path);
  return load_drive_profile(root);
}

}  // namespace hdtorque::vdrive
