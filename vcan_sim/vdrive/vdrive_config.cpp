#include "vcan_sim/vdrive/vdrive_config.h"

#include "common/config_node.h"
#include "vcan_sim/vdrive/virtual_drive.h"

namespace hdtorque::vdrive {

const char* time_mode_name(TimeMode m) { return m == TimeMode::lockstep ? "lockstep" : "realtime"; }

namespace {

void load_vdrive_section(ConfigNode& v, VdriveConfig& c, bool& min_given) {
  if (v.raw().IsNull()) return;
  if (!v.is_map()) v.fail("expected a map");
  c.iface = v.get<std::string>("iface", c.iface);
  if (c.iface.empty() || c.iface.size() > 15) v.fail("iface", "interface name must be 1 to 15 characters");
  c.node_id = static_cast<std::uint8_t>(v.get_int_in_range("node_id", 1, 127, c.node_id));
  c.time_mode = v.get_enum("time_mode", {"lockstep", "realtime"}, "lockstep") == "lockstep" ? TimeMode::lockstep
                                                                                             : TimeMode::realtime;
  c.plant_start = v.get_enum("plant_start", {"first_sync", "enable"}, "first_sync") == "first_sync"
                      ? PlantStart::first_sync
                      : PlantStart::enable;
  c.period_s = v.get_in_range("period_s", 1e-5, 1.0, c.period_s);
  c.seed = static_cast<std::uint64_t>(v.get_int_in_range("seed", 0, INT64_MAX, static_cast<std::int64_t>(c.seed)));
  c.device_name = v.get<std::string>("device_name", c.device_name);
  c.hardware_version = v.get<std::string>("hardware_version", c.hardware_version);
  c.software_version = v.get<std::string>("software_version", c.software_version);
  if (auto id = v.optional_child("identity")) {
    if (!id->raw().IsNull()) {
      if (!id->is_map()) id->fail("expected a map (vendor_id, product_code, revision, serial)");
      c.vendor_id = static_cast<std::uint32_t>(id->get_int_in_range("vendor_id", 0, UINT32_MAX, c.vendor_id));
      c.product_code = static_cast<std::uint32_t>(id->get_int_in_range("product_code", 0, UINT32_MAX, c.product_code));
      c.revision = static_cast<std::uint32_t>(id->get_int_in_range("revision", 0, UINT32_MAX, c.revision));
      c.serial = static_cast<std::uint32_t>(id->get_int_in_range("serial", 0, UINT32_MAX, c.serial));
      id->finish();
    }
  }
  c.heartbeat_ms = static_cast<std::uint16_t>(v.get_int_in_range("heartbeat_ms", 0, 65535, c.heartbeat_ms));
  c.rated_torque_nm = v.get_in_range("rated_torque_nm", 0.001, 4.0e6, c.rated_torque_nm);
  c.max_torque_permille =
      static_cast<std::uint16_t>(v.get_int_in_range("max_torque_permille", 0, 65535, c.max_torque_permille));
  c.quick_stop_option_code =
      static_cast<std::int16_t>(v.get_int_in_range("quick_stop_option_code", 0, 8, c.quick_stop_option_code));
  c.abort_connection_option =
      static_cast<std::int16_t>(v.get_int_in_range("abort_connection_option", 0, 3, c.abort_connection_option));
  if (auto s = v.optional_child("safety")) {
    if (!s->raw().IsNull()) {
      if (!s->is_map()) s->fail("expected a map");
      c.sync_timeout_cycles = s->get_in_range("sync_timeout_cycles", 0.0, 1e6, c.sync_timeout_cycles);
      min_given = s->has("sync_timeout_min_s");
      c.sync_timeout_min_s = s->get_in_range("sync_timeout_min_s", 0.0, 60.0, c.sync_timeout_min_s);
      c.rpdo_timeout_cycles =
          static_cast<std::uint32_t>(s->get_int_in_range("rpdo_timeout_cycles", 0, 1000000, c.rpdo_timeout_cycles));
      s->finish();
    }
  }
  if (auto j = v.optional_child("tpdo_jitter")) {
    if (!j->raw().IsNull()) {
      if (!j->is_map()) j->fail("expected a map (distribution, mean_s, spread_s, max_s)");
      const std::string d = j->get_enum("distribution", {"none", "uniform", "gaussian"}, "uniform");
      c.tpdo_jitter.distribution = d == "none"      ? JitterDistribution::none
                                   : d == "uniform" ? JitterDistribution::uniform
                                                    : JitterDistribution::gaussian;
      c.tpdo_jitter.mean_s = j->get_in_range("mean_s", 0.0, 0.1, 0.0);
      c.tpdo_jitter.spread_s = j->get_in_range("spread_s", 0.0, 0.1, 0.0);
      c.tpdo_jitter.max_s = j->get_in_range("max_s", 0.0, 0.1, c.tpdo_jitter.mean_s + 3.0 * c.tpdo_jitter.spread_s);
      if (c.tpdo_jitter.max_s >= c.period_s)
        j->fail("max_s", "must be below the cycle period_s (" + std::to_string(c.period_s) +
                             " s): a TPDO arrives before the next SYNC");
      if (c.tpdo_jitter.distribution == JitterDistribution::uniform &&
          c.tpdo_jitter.spread_s > c.tpdo_jitter.mean_s)
        j->fail("spread_s", "must not exceed mean_s for a uniform distribution (delays are >= 0)");
      j->finish();
    }
  }
  if (auto sn = v.optional_child("sensor_node")) {
    if (!sn->is_map()) sn->fail("expected a map (node_id, nm_per_count, offset_nm, noise_nm, device_type)");
    c.sensor_node.node_id = static_cast<std::uint8_t>(sn->get_int_in_range("node_id", 1, 127));
    if (c.sensor_node.node_id == c.node_id) sn->fail("node_id", "the drive's node id: give the amplifier its own");
    c.sensor_node.nm_per_count = sn->get_in_range("nm_per_count", 1e-12, 1e3, c.sensor_node.nm_per_count);
    c.sensor_node.offset_nm = sn->get_in_range("offset_nm", -1e6, 1e6, c.sensor_node.offset_nm);
    c.sensor_node.noise_nm = sn->get_in_range("noise_nm", 0.0, 1e3, c.sensor_node.noise_nm);
    c.sensor_node.device_type =
        static_cast<std::uint32_t>(sn->get_int_in_range("device_type", 0, UINT32_MAX, c.sensor_node.device_type));
    sn->finish();
  }
  c.control_socket = v.get<std::string>("control_socket", c.control_socket);
  if (v.has("faults")) {
    for (auto& f : v.elements("faults")) {
      if (!f.is_map()) f.fail("expected a map (at_s or at_sync, command)");
      ScriptedFault sf;
      sf.line = f.line();
      if (f.has("at_s")) sf.at_s = f.get_in_range("at_s", 0.0, 1e7);
      else f.get_in_range("at_s", 0.0, 1e7, 0.0);  // marks the key as known
      if (f.has("at_sync"))
        sf.at_sync = static_cast<std::uint64_t>(f.get_int_in_range("at_sync", 0, INT64_MAX));
      else
        f.get_int_in_range("at_sync", 0, INT64_MAX, 0);
      if (sf.at_s.has_value() == sf.at_sync.has_value()) f.fail("give exactly one of at_s and at_sync");
      sf.command = f.get<std::string>("command");
      f.finish();
      c.faults.push_back(sf);
    }
  } else {
    v.get<std::string>("faults", "");  // marks the key as known
  }
  v.finish();
}

plant::PlantConfig plant_of(ConfigNode& root) {
  if (auto p = root.optional_child("plant")) return plant::load_plant_config(*p);
  return plant::PlantConfig{};
}

}  // namespace

VdriveConfig load_vdrive_config(ConfigNode& root, ConfigNode* scenario) {
  VdriveConfig c;
  bool min_given = false;
  if (!root.raw().IsNull()) {
    if (!root.is_map()) root.fail("expected a map with sections vdrive and plant");
    if (auto v = root.optional_child("vdrive")) load_vdrive_section(*v, c, min_given);
    c.plant = plant_of(root);
    root.finish();
  }
  if (scenario != nullptr) {
    c.plant = plant_of(*scenario);
    if (scenario->has("period_s")) c.period_s = scenario->get_in_range("period_s", 1e-5, 1.0);
    if (scenario->has("seed"))
      c.seed = static_cast<std::uint64_t>(scenario->get_int_in_range("seed", 0, INT64_MAX));
  }
  if (!min_given) c.sync_timeout_min_s = c.time_mode == TimeMode::lockstep ? 0.5 : 0.02;
  // Scripted fault commands are checked now (on a scratch drive), not when they come due.
  if (!c.faults.empty()) {
    VdriveConfig scratch_cfg = c;
    scratch_cfg.faults.clear();
    VirtualDrive scratch(scratch_cfg);
    scratch.power_on(0);
    for (std::size_t i = 0; i < c.faults.size(); ++i) {
      const std::string err = scratch.command(c.faults[i].command, 0);
      if (!err.empty())
        throw ConfigError(root.file(), c.faults[i].line, "vdrive.faults[" + std::to_string(i) + "].command", err);
    }
  }
  return c;
}

VdriveConfig load_vdrive_config(const std::string& path, const std::string& scenario_path) {
  ConfigNode root = ConfigNode::load_file(path);
  if (scenario_path.empty()) return load_vdrive_config(root, nullptr);
  ConfigNode scen = ConfigNode::load_file(scenario_path);
  return load_vdrive_config(root, &scen);
}

}  // namespace hdtorque::vdrive
