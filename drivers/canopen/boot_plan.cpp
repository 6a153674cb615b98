#include "drivers/canopen/boot_plan.h"

#include <algorithm>
#include <cstdio>

namespace hdtorque::canopen {

namespace {

std::string hex32(std::uint64_t v) {
  char b[24];
  std::snprintf(b, sizeof b, "0x%08llX", static_cast<unsigned long long>(v));
  return b;
}

std::string pdo_name(const PdoConfig& p) {
  return std::string(p.direction == PdoDirection::rpdo ? "RPDO" : "TPDO") + std::to_string(p.number);
}

std::string size_text(std::size_t bytes) {
  return std::to_string(bytes) + (bytes == 1 ? " byte" : " bytes");
}

// The number of mapping entry subindexes (1..0x40) an EDS describes for a mapping object.
int mapping_capacity(const EdsFile& eds, std::uint16_t map_index) {
  int n = 0;
  for (unsigned s = 1; s <= 0x40; ++s) {
    if (eds.find(map_index, static_cast<std::uint8_t>(s)) != nullptr) ++n;
  }
  return n;
}

// How many PDOs of one direction the EDS describes (communication objects present, from 1 up).
int pdo_count(const EdsFile& eds, std::uint16_t comm_base) {
  int n = 0;
  for (unsigned i = 0; i < 512; ++i) {
    if (eds.has_index(static_cast<std::uint16_t>(comm_base + i))) ++n;
  }
  return n;
}

const char* fix_for_absent(PlannedWrite::Purpose p) {
  switch (p) {
    case PlannedWrite::Purpose::cycle_period:
      return "the boot leaves 0x1006 out on a drive without it (the cycle period then reaches the drive "
             "through 0x60C2 and the SYNC)";
    case PlannedWrite::Purpose::sync_counter_overflow:
      return "the drive has no SYNC counter: configure SYNC without a counter (0x1019 is written only with a "
             "counter overflow value 2..240)";
    case PlannedWrite::Purpose::heartbeat_producer:
      return "the drive has no heartbeat producer; the boot always writes it";
    case PlannedWrite::Purpose::mode_of_operation:
      return "not a CiA 402 drive with modes of operation";
    case PlannedWrite::Purpose::step_down_torque:
    case PlannedWrite::Purpose::step_down_controlword:
      return "not a CiA 402 drive with torque mode: the boot sets torque 0 and disables the drive before it "
             "touches the mapping";
    case PlannedWrite::Purpose::abort_connection:
    case PlannedWrite::Purpose::heartbeat_consumer:
      return "without it the drive keeps its last torque when the master dies; if the drive supervises the "
             "master another way, set canopen.require_heartbeat_consumer: false";
    case PlannedWrite::Purpose::pdo_inhibit_time:
    case PlannedWrite::Purpose::pdo_event_timer:
    case PlannedWrite::Purpose::interpolation_period:
    case PlannedWrite::Purpose::interpolation_index:
    case PlannedWrite::Purpose::max_torque:
      return "the boot leaves this object out on a drive without it";
    case PlannedWrite::Purpose::configured_sdo:
      return "correct index/subindex or remove the entry";
    case PlannedWrite::Purpose::pdo_cob_id:
    case PlannedWrite::Purpose::pdo_transmission_type:
    case PlannedWrite::Purpose::pdo_mapping_count:
    case PlannedWrite::Purpose::pdo_mapping_entry:
      return "use a PDO the drive has";
  }
  return "";
}

}  // namespace

std::string object_label(std::uint16_t index, std::uint8_t subindex) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X:%02X", static_cast<unsigned>(index), static_cast<unsigned>(subindex));
  return b;
}

bool optional_when_absent(PlannedWrite::Purpose p) {
  using P = PlannedWrite::Purpose;
  return p == P::cycle_period || p == P::pdo_inhibit_time || p == P::pdo_event_timer || p == P::interpolation_period ||
         p == P::interpolation_index || p == P::max_torque;
}

void apply_eds_facts(BootConfig& cfg, const EdsFile& eds, const std::string& eds_name) {
  cfg.eds_known = true;
  cfg.eds_name = eds_name;
  cfg.absent.clear();
  const auto note = [&](std::uint16_t i, std::uint8_t s) {
    if (eds.find(i, s) == nullptr && !cfg.is_absent(i, s)) cfg.absent.push_back({i, s});
  };
  note(0x1006, 0);
  note(0x1019, 0);
  note(0x60C2, 1);
  note(0x60C2, 2);
  note(0x6072, 0);
  for (const PdoConfig& p : cfg.pdos) {
    if (p.direction != PdoDirection::tpdo) continue;
    note(p.comm_index(), 3);
    note(p.comm_index(), 5);
  }
}

std::vector<PlannedWrite> planned_sdo_writes(const BootConfig& cfg) {
  std::vector<PlannedWrite> out;
  const auto add = [&](std::uint16_t i, std::uint8_t s, DataType t, PlannedWrite::Purpose p, std::string what,
                       int pdo = -1, int entry = -1) {
    for (const auto& w : out) {
      if (w.index == i && w.subindex == s) return;
    }
    out.push_back(PlannedWrite{i, s, t, p, pdo, entry, std::move(what)});
  };
  using P = PlannedWrite::Purpose;
  const auto absent = [&](std::uint16_t i, std::uint8_t s) { return cfg.eds_known && cfg.is_absent(i, s); };
  if (cfg.step_down) {
    add(0x6071, 0, DataType::integer16, P::step_down_torque, "target torque (0 before the mapping)");
    add(0x6040, 0, DataType::unsigned16, P::step_down_controlword, "controlword (disable voltage before the mapping)");
  }
  for (std::size_t k = 0; k < cfg.pdos.size(); ++k) {
    const PdoConfig& p = cfg.pdos[k];
    const int pk = static_cast<int>(k);
    const std::string name = pdo_name(p);
    add(p.comm_index(), 1, DataType::unsigned32, P::pdo_cob_id, name + " COB-ID", pk);
    const bool sync_tpdo = p.direction == PdoDirection::tpdo && p.transmission_type >= 1 && p.transmission_type <= 240;
    if (sync_tpdo && cfg.zero_sync_tpdo_timers) {
      if (!absent(p.comm_index(), 3))
        add(p.comm_index(), 3, DataType::unsigned16, P::pdo_inhibit_time, name + " inhibit time", pk);
      if (!absent(p.comm_index(), 5))
        add(p.comm_index(), 5, DataType::unsigned16, P::pdo_event_timer, name + " event timer", pk);
    }
    add(p.mapping_index(), 0, DataType::unsigned8, P::pdo_mapping_count, name + " number of mapped objects", pk);
    for (std::uint8_t i = 0; i < p.mapping.count; ++i) {
      add(p.mapping_index(), static_cast<std::uint8_t>(i + 1), DataType::unsigned32, P::pdo_mapping_entry,
          name + " mapping entry " + std::to_string(i + 1), pk, i);
    }
    add(p.comm_index(), 2, DataType::unsigned8, P::pdo_transmission_type, name + " transmission type", pk);
  }
  for (std::size_t k = 0; k < cfg.sdo_writes.size(); ++k) {
    const BootSdoWrite& w = cfg.sdo_writes[k];
    const std::size_t n = w.value.size();
    const DataType t = n == 1 ? DataType::unsigned8 : n == 2 ? DataType::unsigned16 : DataType::unsigned32;
    add(w.index, w.subindex, t, P::configured_sdo, w.label, -1, static_cast<int>(k));
  }
  if (cfg.sync_counter_overflow >= 2 && !absent(0x1019, 0)) {
    if (!absent(0x1006, 0)) add(0x1006, 0, DataType::unsigned32, P::cycle_period, "communication cycle period");
    add(0x1019, 0, DataType::unsigned8, P::sync_counter_overflow, "synchronous counter overflow value");
  }
  if (cfg.cycle_period_us != 0 && !absent(0x1006, 0))
    add(0x1006, 0, DataType::unsigned32, P::cycle_period, "communication cycle period");
  if (cfg.write_interpolation_period && interpolation_period_of_us(cfg.cycle_period_us)) {
    if (!absent(0x60C2, 1))
      add(0x60C2, 1, DataType::unsigned8, P::interpolation_period, "interpolation time period value");
    if (!absent(0x60C2, 2)) add(0x60C2, 2, DataType::integer8, P::interpolation_index, "interpolation time index");
  }
  add(0x1017, 0, DataType::unsigned16, P::heartbeat_producer, "producer heartbeat time");
  // Skipped by the boot on a drive without them only when require_heartbeat_consumer is false; the
  // EDS check reports their absence only when they are required.
  if (cfg.master_node_id != 0) {
    add(0x6007, 0, DataType::integer16, P::abort_connection, "abort connection option code");
    add(0x1016, 1, DataType::unsigned32, P::heartbeat_consumer, "consumer heartbeat time (the master)");
  }
  if (cfg.max_torque_permille && !absent(0x6072, 0))
    add(0x6072, 0, DataType::unsigned16, P::max_torque, "max torque");
  if (cfg.set_mode) add(0x6060, 0, DataType::integer8, P::mode_of_operation, "modes of operation");
  return out;
}

std::vector<PlannedRead> planned_sdo_reads(const BootConfig& cfg) {
  std::vector<PlannedRead> out;
  out.push_back({0x1000, 0, DataType::unsigned32, "device type"});
  const ExpectedIdentity& id = cfg.identity;
  const std::optional<std::uint32_t>* ids[4] = {&id.vendor_id, &id.product_code, &id.revision, &id.serial};
  const char* names[4] = {"vendor id", "product code", "revision number", "serial number"};
  for (std::uint8_t s = 1; s <= 4; ++s) {
    if (s > 1 && !ids[s - 1]->has_value()) continue;
    out.push_back({0x1018, s, DataType::unsigned32, names[s - 1]});
  }
  if (cfg.keep_cob_id_reserved_bits) {
    for (std::size_t k = 0; k < cfg.pdos.size(); ++k) {
      const PdoConfig& p = cfg.pdos[k];
      out.push_back(
          {p.comm_index(), 1, DataType::unsigned32, pdo_name(p) + " COB-ID (bit 30 kept)", static_cast<int>(k)});
    }
  }
  if (cfg.master_node_id != 0) {
    out.push_back({0x6007, 0, DataType::integer16, "abort connection option code (read back)"});
    out.push_back({0x1016, 1, DataType::unsigned32, "consumer heartbeat time (read back)"});
  }
  if (cfg.max_torque_permille && !(cfg.eds_known && cfg.is_absent(0x6072, 0)))
    out.push_back({0x6072, 0, DataType::unsigned16, "max torque (read back)"});
  if (cfg.set_mode) out.push_back({0x6061, 0, DataType::integer8, "modes of operation display"});
  return out;
}

namespace {

// The problems found, each with the EDS object's name and line where it has one.
struct ProblemList {
  std::vector<EdsProblem>& out;
  EdsProblem& operator()(EdsProblem::Kind k, std::uint16_t i, std::uint8_t s, const EdsObject* o,
                         const std::string& fallback_name, std::string reason, std::string fix) {
    EdsProblem p;
    p.kind = k;
    p.index = i;
    p.subindex = s;
    p.name = o != nullptr && !o->name.empty() ? o->name : fallback_name;  // a ParameterName may be empty
    p.line = o != nullptr ? o->line : 0;
    p.reason = std::move(reason);
    p.fix = std::move(fix);
    out.push_back(std::move(p));
    return out.back();
  }
};

std::string type_text(std::uint16_t t) { return eds_data_type_name(t) + " (" + size_text(eds_data_type_size(t)) + ")"; }

// Returns which PDOs were reported (their writes and reads are not checked one by one).
std::vector<bool> check_pdo_objects(const BootConfig& cfg, const EdsFile& eds, ProblemList& problem) {
  // PDOs that the drive does not have at all, or whose mapping is too small: one problem each, and
  // their writes are not checked one by one.
  std::vector<bool> pdo_reported(cfg.pdos.size(), false);
  for (std::size_t k = 0; k < cfg.pdos.size(); ++k) {
    const PdoConfig& p = cfg.pdos[k];
    const bool rx = p.direction == PdoDirection::rpdo;
    const std::string name = pdo_name(p);
    const int have = pdo_count(eds, rx ? 0x1400 : 0x1800);
    for (const std::uint16_t idx : {p.comm_index(), p.mapping_index()}) {
      if (eds.has_index(idx)) continue;
      const bool comm = idx == p.comm_index();
      auto& e = problem(EdsProblem::Kind::pdo_object, idx, comm ? 1 : 0, nullptr,
                        name + (comm ? " communication parameter" : " mapping parameter"),
                        "absent from the EDS: the drive has " + std::to_string(have) + (rx ? " RPDOs" : " TPDOs") +
                            ", not " + name,
                        "use a PDO number the drive has (1.." + std::to_string(have) + ")");
      e.pdo = static_cast<int>(k);
      pdo_reported[k] = true;
    }
    if (pdo_reported[k]) continue;
    const int cap = mapping_capacity(eds, p.mapping_index());
    if (cap < p.mapping.count) {
      auto& e = problem(EdsProblem::Kind::pdo_object, p.mapping_index(), 0, eds.find(p.mapping_index(), 0),
                        name + " mapping parameter",
                        "mapping capacity " + std::to_string(cap) + " entries, " + name + " maps " +
                            std::to_string(p.mapping.count),
                        "map at most " + std::to_string(cap) + " objects into " + name +
                            " or spread them over more PDOs");
      e.pdo = static_cast<int>(k);
      pdo_reported[k] = true;
    }
  }
  return pdo_reported;
}

void check_writes(const BootConfig& cfg, const EdsFile& eds, const std::vector<bool>& pdo_reported,
                  ProblemList& problem) {
  // Every write the boot may make, also those it leaves out for this EDS.
  BootConfig full = cfg;
  full.eds_known = false;
  full.absent.clear();
  for (const PlannedWrite& w : planned_sdo_writes(full)) {
    if (w.pdo >= 0 && pdo_reported[static_cast<std::size_t>(w.pdo)]) continue;
    if (w.purpose == PlannedWrite::Purpose::configured_sdo) continue;
    const EdsObject* o = eds.find(w.index, w.subindex);
    if (o == nullptr && optional_when_absent(w.purpose)) continue;  // left out by the boot
    const std::size_t bytes = data_type_size(w.type);
    const bool optional = !cfg.require_heartbeat_consumer &&
                          (w.purpose == PlannedWrite::Purpose::abort_connection ||
                           w.purpose == PlannedWrite::Purpose::heartbeat_consumer);
    if (o == nullptr && optional) continue;  // the boot skips it, with a log line
    if (o == nullptr) {
      auto& e = problem(EdsProblem::Kind::write, w.index, w.subindex, nullptr, w.what,
                        w.purpose == PlannedWrite::Purpose::sync_counter_overflow
                            ? "absent from the EDS; the configured SYNC counter needs it"
                            : "absent from the EDS; the boot writes it",
                        fix_for_absent(w.purpose));
      e.write = w;
      e.pdo = w.pdo;
      e.entry = w.entry;
      continue;
    }
    if (eds_data_type_size(o->data_type) != bytes) {
      auto& e = problem(EdsProblem::Kind::write, w.index, w.subindex, o, w.what,
                        "data type " + type_text(o->data_type) + ", the boot writes " + data_type_name(w.type) +
                            " (" + size_text(bytes) + ")",
                        "the drive would refuse the write (SDO abort 0x06070010, length mismatch): this drive "
                        "cannot be booted by this version without a change of that write");
      e.write = w;
      e.pdo = w.pdo;
      e.entry = w.entry;
    }
    if (!o->writable()) {
      auto& e = problem(EdsProblem::Kind::write, w.index, w.subindex, o, w.what,
                        "not writable (AccessType " + o->access + "); the boot writes it",
                        w.pdo >= 0 ? "the drive's PDO configuration is fixed here: use a PDO whose parameters "
                                     "are writable"
                                   : "this drive cannot be booted by this version without skipping that write");
      e.write = w;
      e.pdo = w.pdo;
      e.entry = w.entry;
    }
  }
}

void check_reads(const BootConfig& cfg, const EdsFile& eds, const std::vector<bool>& pdo_reported,
                 ProblemList& problem) {
  for (const PlannedRead& r : planned_sdo_reads(cfg)) {
    if (r.pdo >= 0 && pdo_reported[static_cast<std::size_t>(r.pdo)]) continue;
    const EdsObject* o = eds.find(r.index, r.subindex);
    // The read-backs of 0x6007 / 0x1016 / 0x6072 and the PDO COB-IDs: an absent object is reported
    // once, at its write (0x6072: left out).
    if (o == nullptr && (r.index == 0x6007 || r.index == 0x1016 || r.index == 0x6072 || r.pdo >= 0)) continue;
    if (o == nullptr) {
      auto& e = problem(EdsProblem::Kind::read, r.index, r.subindex, nullptr, r.what,
                        "absent from the EDS; the boot reads it",
                        "not a CiA 301/402 drive as hdtorqued expects it");
      e.read = r;
    } else if (!o->readable()) {
      auto& e = problem(EdsProblem::Kind::read, r.index, r.subindex, o, r.what,
                        "not readable (AccessType " + o->access + "); the boot reads it",
                        "not a CiA 301/402 drive as hdtorqued expects it");
      e.read = r;
    }
  }
}

// Every mapped object: present, mappable in this direction, of the mapped size.
void check_mapped_objects(const BootConfig& cfg, const EdsFile& eds, ProblemList& problem) {
  for (std::size_t k = 0; k < cfg.pdos.size(); ++k) {
    const PdoConfig& p = cfg.pdos[k];
    const bool rx = p.direction == PdoDirection::rpdo;
    const std::string name = pdo_name(p);
    for (std::uint8_t i = 0; i < p.mapping.count; ++i) {
      const PdoMapEntry& m = p.mapping.entries[i];
      const EdsObject* o = eds.find(m.index, m.subindex);
      const std::string what = name + " mapping entry " + std::to_string(i + 1);
      const auto add = [&](const EdsObject* obj, std::string reason, std::string fix) {
        auto& e = problem(EdsProblem::Kind::mapped, m.index, m.subindex, obj, what, std::move(reason), std::move(fix));
        e.pdo = static_cast<int>(k);
        e.entry = i;
      };
      if (o == nullptr) {
        add(nullptr, "absent from the EDS; the boot maps it into " + name,
            "map an object the drive has");
        continue;
      }
      if (!o->pdo_mapping) {
        add(o, "not mappable (PDOMapping=0); mapped into " + name, "map an object the drive can send or receive in a PDO");
      } else if (rx && !o->rpdo_mappable()) {
        add(o, "cannot be received in an RPDO (AccessType " + o->access + ", mappable into TPDOs only); mapped into " + name,
            "map an object the drive can receive");
      } else if (!rx && !o->tpdo_mappable()) {
        add(o, "cannot be sent in a TPDO (AccessType " + o->access + ", mappable into RPDOs only); mapped into " + name,
            "map an object the drive can send");
      }
      const std::size_t bytes = eds_data_type_size(o->data_type);
      if (bytes * 8 != m.bits) {
        add(o, "data type " + type_text(o->data_type) + ", mapped with " + std::to_string(m.bits) + " bits into " + name,
            "map it with " + std::to_string(bytes * 8) + " bits or choose an object of " + std::to_string(m.bits) +
                " bits");
      }
    }
  }
}

// 0x1000: the device profile, and the device type the boot expects.
void check_device_type(const BootConfig& cfg, const EdsFile& eds, ProblemList& problem) {
  if (const EdsObject* o = eds.find(0x1000, 0)) {
    if (const auto v = parse_eds_number(o->value(), cfg.node_id); v && *v >= 0 && *v <= 0xFFFFFFFFll) {
      const auto dt = static_cast<std::uint32_t>(*v);
      if ((dt & 0xFFFFu) != cfg.device_profile) {
        problem(EdsProblem::Kind::device_type, 0x1000, 0, o, "device type",
                "device type " + hex32(dt) + ": device profile " + std::to_string(dt & 0xFFFFu) + ", not " +
                    std::to_string(cfg.device_profile),
                cfg.device_profile == kDeviceProfile404 ? "a sensor_node must be a CiA 404 measuring device"
                                                        : "hdtorqued drives CiA 402 drives only");
      } else if (cfg.expected_device_type && *cfg.expected_device_type != dt) {
        problem(EdsProblem::Kind::device_type, 0x1000, 0, o, "device type",
                "device type " + hex32(dt) + ", the boot expects " + hex32(*cfg.expected_device_type),
                "if this is the drive, expect its device type " + hex32(dt));
      }
    }
  }
}

}  // namespace

std::vector<EdsProblem> check_boot_against_eds(const BootConfig& cfg, const EdsFile& eds) {
  std::vector<EdsProblem> out;
  ProblemList problem{out};
  const std::vector<bool> pdo_reported = check_pdo_objects(cfg, eds, problem);
  check_writes(cfg, eds, pdo_reported, problem);
  check_reads(cfg, eds, pdo_reported, problem);
  check_mapped_objects(cfg, eds, problem);
  check_device_type(cfg, eds, problem);
  return out;
}

}  // namespace hdtorque::canopen
