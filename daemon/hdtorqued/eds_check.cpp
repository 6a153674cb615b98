#include "daemon/hdtorqued/eds_check.h"

#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cstdio>
#include <optional>

#include "common/config_node.h"
#include "daemon/hdtorqued/boot_config.h"
#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "drivers/canopen/boot_plan.h"
#include "drivers/canopen/eds.h"

namespace hdtorque::daemon {

namespace {

using canopen::EdsProblem;
using canopen::PdoDirection;
using canopen::PlannedWrite;

std::string hex32(std::uint64_t v) {
  char b[24];
  std::snprintf(b, sizeof b, "0x%08llX", static_cast<unsigned long long>(v));
  return b;
}

std::string bytes_text(std::size_t n) { return std::to_string(n) + (n == 1 ? " byte" : " bytes"); }

// Line of a dotted key path ("axes[0].pdo.torque_sensor_index") in the configuration file; 0 when
// the file cannot be read or the key is not in it.
class KeyLines {
 public:
  explicit KeyLines(const std::string& file) {
    try {
      root_ = ConfigNode::load_file(file).raw();
    } catch (const std::exception&) {
      root_.reset();
    }
  }
  int line(const std::string& path) const {
    if (!root_) return 0;
    // Node::reset() rebinds; operator= would write into the tree.
    YAML::Node cur;
    cur.reset(*root_);
    std::size_t pos = 0;
    while (pos < path.size()) {
      std::size_t end = path.find('.', pos);
      if (end == std::string::npos) end = path.size();
      std::string seg = path.substr(pos, end - pos);
      pos = end + 1;
      std::optional<std::size_t> idx;
      if (const auto br = seg.find('['); br != std::string::npos) {
        idx = static_cast<std::size_t>(std::stoul(seg.substr(br + 1)));
        seg = seg.substr(0, br);
      }
      const YAML::Node& c = cur;
      if (!c.IsMap() || !c[seg]) return 0;
      YAML::Node next;
      next.reset(c[seg]);
      if (idx) {
        if (!next.IsSequence() || *idx >= next.size()) return 0;
        const YAML::Node& seq = next;
        YAML::Node el;
        el.reset(seq[*idx]);
        next.reset(el);
      }
      cur.reset(next);
    }
    return cur.Mark().line + 1;
  }

 private:
  std::optional<YAML::Node> root_;
};

// The configuration key that makes the boot use the object of a problem.
std::string key_for(const EdsProblem& p, const canopen::BootConfig& bc, const std::string& ax, const CstPdoLayout& l) {
  const auto pdo_key = [&](int k, bool entry_level, int entry) -> std::string {
    if (k < 0 || static_cast<std::size_t>(k) >= bc.pdos.size()) return ax + ".eds";
    const canopen::PdoConfig& pd = bc.pdos[static_cast<std::size_t>(k)];
    if (pd.direction == PdoDirection::rpdo) return ax + ".pdo.rpdo_cob_id";
    // A mapped entry: the key of what the layout put there (the sensor may be in TPDO1 or TPDO2).
    const auto in = [&](std::uint8_t pdo, std::uint8_t at) { return pd.number == pdo && entry == at; };
    if (entry_level && in(l.sensor_pdo, l.sensor_entry)) return ax + ".pdo.torque_sensor_index";
    if (entry_level && pd.number == 2 && l.has_sample_counter() && entry == l.counter_entry)
      return ax + ".pdo.sample_counter_index";
    if (entry_level && l.actual_pdo != 0 && in(l.actual_pdo, l.actual_entry)) return ax + ".pdo.torque_actual";
    if (pd.number == 2) return ax + ".pdo.sample_counter_cob_id";
    return ax + ".pdo.tpdo_cob_id";
  };
  switch (p.kind) {
    case EdsProblem::Kind::write:
      switch (p.write->purpose) {
        case PlannedWrite::Purpose::cycle_period: return "cycle.period_us";
        case PlannedWrite::Purpose::sync_counter_overflow: return "cycle.sync_counter_overflow";
        case PlannedWrite::Purpose::heartbeat_producer: return "canopen.heartbeat_period_ms";
        case PlannedWrite::Purpose::mode_of_operation: return ax + ".eds";
        case PlannedWrite::Purpose::step_down_torque:
        case PlannedWrite::Purpose::step_down_controlword: return ax + ".eds";
        case PlannedWrite::Purpose::abort_connection: return "canopen.abort_connection_option";
        case PlannedWrite::Purpose::heartbeat_consumer: return "canopen.require_heartbeat_consumer";
        case PlannedWrite::Purpose::pdo_mapping_entry: return pdo_key(p.pdo, true, p.entry);
        case PlannedWrite::Purpose::interpolation_period:
        case PlannedWrite::Purpose::interpolation_index: return "cycle.period_us";
        case PlannedWrite::Purpose::max_torque: return ax + ".limits.max_torque_permille";
        case PlannedWrite::Purpose::configured_sdo: return ax + ".sdo[" + std::to_string(p.entry) + "]";
        default: return pdo_key(p.pdo, false, -1);
      }
    case EdsProblem::Kind::pdo_object: return pdo_key(p.pdo, false, -1);
    case EdsProblem::Kind::mapped: {
      const std::string k = pdo_key(p.pdo, true, p.entry);
      // The fixed objects of the CST layout (0x6040, 0x6071, 0x6041, 0x6064) have no key.
      if (k.ends_with(".pdo.rpdo_cob_id") || k.ends_with(".pdo.tpdo_cob_id")) return ax + ".eds";
      return k;
    }
    case EdsProblem::Kind::read:
      if (p.index == 0x1018) {
        static const char* const ids[] = {"", "vendor_id", "product_code", "revision", "serial"};
        return ax + ".identity." + (p.subindex <= 4 ? ids[p.subindex] : "");
      }
      return ax + ".eds";
    case EdsProblem::Kind::device_type: return ax + ".identity.device_type";
  }
  return ax + ".eds";
}

// The sensor node's boot against its own EDS, the keys under axes[i].sensor_node.
void check_sensor_node_eds(const DaemonConfig& cfg, std::size_t i, const KeyLines& klines,
                           std::vector<std::string>& out) {
  const KeyLines* lines = &klines;
  const AxisConfig& axis = cfg.axes[i];
  const SensorNodeConfig& sn = *axis.sensor_node;
  const std::string sk = "axes[" + std::to_string(i) + "].sensor_node";
  const auto at = [&](const std::string& key) {
    const int l = lines->line(key);
    return cfg.file + ":" + std::to_string(l != 0 ? l : lines->line(sk + ".eds")) + ": " + key + ": ";
  };
  try {
    const canopen::EdsFile seds = canopen::parse_eds_file(sn.eds_path);
    const canopen::BootConfig bc = make_sensor_boot_config(cfg, axis, &seds);
    for (const EdsProblem& p : canopen::check_boot_against_eds(bc, seds)) {
      std::string key = sk + ".eds";
      if (p.kind == EdsProblem::Kind::mapped) key = sk + ".object";
      else if (p.kind == EdsProblem::Kind::pdo_object) key = sk + ".tpdo_cob_id";
      else if (p.kind == EdsProblem::Kind::write && p.write &&
               p.write->purpose == PlannedWrite::Purpose::heartbeat_producer)
        key = "canopen.heartbeat_period_ms";
      else if (p.kind == EdsProblem::Kind::write && p.write && p.write->pdo >= 0)
        key = sk + ".tpdo_cob_id";
      std::string name = p.name;
      if (p.line == 0 && p.kind == EdsProblem::Kind::mapped) name = "sensor process value";
      out.push_back(at(key) + canopen::object_label(p.index, p.subindex) + " \"" + name + "\" in " + sn.eds_file +
                    ": " + p.reason + "; " +
                    (p.kind == EdsProblem::Kind::mapped && p.reason.find("absent") != std::string::npos
                         ? "set " + sk + ".object (and bits) to the amplifier's process value"
                         : p.fix));
    }
  } catch (const canopen::EdsError& e) {
    out.push_back(at(sk + ".eds") + "cannot use the EDS: " + e.what());
  }
}

// One axis against its drive's EDS: where each problem's message points (at) and how it reads (emit).
class AxisEdsCheck {
 public:
  AxisEdsCheck(const DaemonConfig& cfg, const AxisConfig& axis, std::size_t i, const KeyLines& lines,
               const canopen::EdsFile& eds, std::vector<std::string>& out)
      : cfg_(cfg), axis_(axis), ax_("axes[" + std::to_string(i) + "]"), lines_(lines), eds_(eds), out_(out),
        eds_line_(lines.line(ax_ + ".eds")) {}

  void run() {
    const AxisBootConfig boot = make_boot_config(cfg_, axis_, &eds_);
    check_boot_sequence(boot);
    check_rated_torque(boot);
    check_sdo_entries();
    check_device_info();
  }

 private:
  std::string at(const std::string& key) const {
    const int l = lines_.line(key);
    return cfg_.file + ":" + std::to_string(l != 0 ? l : eds_line_) + ": " + key + ": ";
  }
  void emit(const std::string& key, std::uint16_t index, std::uint8_t sub, const std::string& name,
            const std::string& reason, const std::string& fix) {
    out_.push_back(at(key) + canopen::object_label(index, sub) + " \"" + name + "\" in " + axis_.eds_file + ": " +
                   reason + "; " + fix);
  }

  void check_boot_sequence(const AxisBootConfig& boot) {
    const AxisConfig& axis = axis_;
    const std::string& ax = ax_;
    const canopen::EdsFile& eds = eds_;
    const CstPdoLayout layout = make_cst_pdo_layout(axis);
    for (const EdsProblem& p : canopen::check_boot_against_eds(boot.sequence, eds)) {
      const std::string key = key_for(p, boot.sequence, ax, layout);
      std::string fix = p.fix;
      if (p.kind == EdsProblem::Kind::device_type && p.reason.find("expects") != std::string::npos) {
        const auto* o = eds.find(0x1000, 0);
        fix = "if this is the drive, set " + ax + ".identity.device_type: " +
              hex32(static_cast<std::uint64_t>(canopen::parse_eds_number(o->value(), axis.node_id).value_or(0)));
      } else if (key.ends_with(".pdo.torque_sensor_index") && p.kind != EdsProblem::Kind::pdo_object) {
        fix = "set " + ax + ".pdo.torque_sensor_index/torque_sensor_subindex to the drive's " +
              std::to_string(axis.pdo.torque_sensor_bits) + "-bit object that carries the sensor torque";
      } else if (key.ends_with(".pdo.sample_counter_index") && p.kind != EdsProblem::Kind::pdo_object) {
        fix = "set " + ax + ".pdo.sample_counter_index: 0 (no sample counter) or the drive's object for it";
      }
      std::string name = p.name;
      if (p.line == 0 && key.ends_with(".pdo.torque_sensor_index")) name = "sensor torque";
      if (p.line == 0 && key.ends_with(".pdo.sample_counter_index")) name = "sample counter";
      emit(key, p.index, p.subindex, name, p.reason, fix);
    }
  }

  // Read after the boot: the rated torque, which 0x6071 is a per mille of (U32, mNm).
  void check_rated_torque(const AxisBootConfig& boot) {
    const AxisConfig& axis = axis_;
    const std::string& ax = ax_;
    const canopen::EdsFile& eds = eds_;
    const std::string rated_key =
        ax + (axis.scaling.rated_from == AxisScaling::RatedFrom::current ? ".torque_scaling.current_object"
              : axis.scaling.rated_from == AxisScaling::RatedFrom::object && axis.scaling.rated_object_index != 0x6076
                  ? ".torque_scaling.object"
                  : ".limits.rated_torque_nm");
    if (!boot.upload_rated) {
      // torque_scaling.rated_from: config: nothing read.
    } else if (const canopen::EdsObject* o = eds.find(boot.rated_torque_index, boot.rated_torque_subindex)) {
      if (!o->readable())
        emit(rated_key, o->index, o->subindex, o->name, "not readable (AccessType " + o->access +
             "); read after the boot as the rated torque", "hdtorqued scales 0x6071 by it: the drive must let it be read");
      else if (canopen::eds_data_type_size(o->data_type) != 4)
        emit(rated_key, o->index, o->subindex, o->name, "data type " + canopen::eds_data_type_name(o->data_type) +
             ", read after the boot as the rated torque (UNSIGNED32, mNm)", "hdtorqued reads it as 32 bits");
    } else {
      emit(rated_key, boot.rated_torque_index, boot.rated_torque_subindex, "Motor rated torque",
           "absent from the EDS; read after the boot as the rated torque that 0x6071 is a per mille of",
           "set torque_scaling.rated_from (object, current or config) to where the drive's rated torque is");
    }
  }

  // `sdo:` entries: exist, writable, of the entry's size.
  void check_sdo_entries() {
    const AxisConfig& axis = axis_;
    const std::string& ax = ax_;
    const canopen::EdsFile& eds = eds_;
    for (std::size_t k = 0; k < axis.sdo.size(); ++k) {
      const SdoWriteConfig& w = axis.sdo[k];
      const std::string key = ax + ".sdo[" + std::to_string(k) + "]";
      const canopen::EdsObject* o = eds.find(w.index, w.subindex);
      if (o == nullptr) {
        emit(key, w.index, w.subindex, "sdo entry " + std::to_string(k), "absent from the EDS",
             "correct index/subindex or remove the entry");
        continue;
      }
      if (!o->writable())
        emit(key, w.index, w.subindex, o->name, "not writable (AccessType " + o->access + ")",
             "remove the entry: the drive does not accept writes to it");
      if (canopen::eds_data_type_size(o->data_type) != w.bytes)
        emit(key, w.index, w.subindex, o->name,
             "data type " + canopen::eds_data_type_name(o->data_type) + " (" +
                 bytes_text(canopen::eds_data_type_size(o->data_type)) + "), the entry is " + w.type + " (" +
                 bytes_text(w.bytes) + ")",
             "give the entry the object's type");
    }
  }

  // Identity given in the configuration and stated in [DeviceInfo].
  void check_device_info() {
    const AxisConfig& axis = axis_;
    const std::string& ax = ax_;
    const canopen::EdsFile& eds = eds_;
    auto dev = eds.sections.end();
    for (auto it = eds.sections.begin(); it != eds.sections.end(); ++it) {
      std::string n = it->first;
      for (auto& ch : n) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      if (n == "deviceinfo") dev = it;
    }
    const auto id_check = [&](const std::optional<std::uint32_t>& want, const char* info_key, std::uint8_t sub,
                              const char* cfg_key) {
      if (!want || dev == eds.sections.end()) return;
      std::string lk = info_key;
      for (auto& ch : lk) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      const auto it = dev->second.find(lk);
      if (it == dev->second.end()) return;
      const auto have = canopen::parse_eds_number(it->second);
      if (!have || static_cast<std::uint64_t>(*have) == *want) return;
      const canopen::EdsObject* o = eds.find(0x1018, sub);
      emit(ax + ".identity." + cfg_key, 0x1018, sub, o != nullptr ? o->name : cfg_key,
           std::string("[DeviceInfo] ") + info_key + " is " + hex32(static_cast<std::uint64_t>(*have)) +
               ", the configuration expects " + hex32(*want),
           std::string("point ") + ax + ".eds at this drive's EDS or correct " + ax + ".identity." + cfg_key);
    };
    id_check(axis.identity.vendor_id, "VendorNumber", 1, "vendor_id");
    id_check(axis.identity.product_code, "ProductNumber", 2, "product_code");
  }

  const DaemonConfig& cfg_;
  const AxisConfig& axis_;
  const std::string ax_;
  const KeyLines& lines_;
  const canopen::EdsFile& eds_;
  std::vector<std::string>& out_;
  const int eds_line_;
};

}  // namespace

std::vector<std::string> check_axes_against_eds_non_rt(const DaemonConfig& cfg) {
  std::vector<std::string> out;
  std::optional<KeyLines> lines;
  for (std::size_t i = 0; i < cfg.axes.size(); ++i) {
    const AxisConfig& axis = cfg.axes[i];
    if (axis.sensor_node && !axis.sensor_node->eds_path.empty()) {
      if (!lines) lines.emplace(cfg.file);
      check_sensor_node_eds(cfg, i, *lines, out);
    }
    if (axis.eds_path.empty()) continue;
    if (!lines) lines.emplace(cfg.file);
    const std::string ax = "axes[" + std::to_string(i) + "]";
    const int eds_line = lines->line(ax + ".eds");
    const auto at = [&](const std::string& key) {
      const int l = lines->line(key);
      return cfg.file + ":" + std::to_string(l != 0 ? l : eds_line) + ": " + key + ": ";
    };
    canopen::EdsFile eds;
    try {
      eds = canopen::parse_eds_file(axis.eds_path);
    } catch (const canopen::EdsError& e) {
      out.push_back(at(ax + ".eds") + "cannot use the EDS: " + e.what());
      continue;
    }
    AxisEdsCheck(cfg, axis, i, *lines, eds, out).run();
  }
  return out;
}

}  // namespace hdtorque::daemon
