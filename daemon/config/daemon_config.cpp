#include "daemon/config/daemon_config.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "daemon/ctl/control_server.h"
#include "hdtorque/exchange.h"
#include "daemon/config/law_binding.h"
#include "drivers/canopen/interpolation.h"
#include "daemon/config/tare_store.h"

namespace hdtorque::daemon {
namespace {

std::uint32_t u32(ConfigNode& n, const std::string& key, std::int64_t lo, std::int64_t hi,
                  std::int64_t fallback) {
  return static_cast<std::uint32_t>(n.get_int_in_range(key, lo, hi, fallback));
}

std::string hex(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%03X", v);
  return b;
}

FaultAction fault_action(ConfigNode& n, const std::string& key) {
  return n.get_enum(key, {"reset", "stop"}, "reset") == "stop" ? FaultAction::stop
                                                               : FaultAction::reset;
}

// "0x81xx" / "0x8130" / "0x2xxx": 4 hex digits after 0x, trailing ones may be x (free).
bool parse_code_class(const std::string& text, FaultPolicyConfig::CodeClass& out) {
  if (text.size() != 6 || text[0] != '0' || (text[1] != 'x' && text[1] != 'X')) return false;
  std::uint16_t value = 0, mask = 0;
  bool free = false;
  for (std::size_t i = 2; i < 6; ++i) {
    const char ch = text[i];
    int d = -1;
    if (ch >= '0' && ch <= '9') d = ch - '0';
    else if (ch >= 'a' && ch <= 'f') d = ch - 'a' + 10;
    else if (ch >= 'A' && ch <= 'F') d = ch - 'A' + 10;
    else if (ch == 'x' || ch == 'X') free = true;
    else return false;
    if (d >= 0 && free) return false;  // a digit after a free one
    value = static_cast<std::uint16_t>((value << 4) | (d >= 0 ? d : 0));
    mask = static_cast<std::uint16_t>((mask << 4) | (d >= 0 ? 0xF : 0));
  }
  if (mask == 0) return false;  // "0xxxxx": every code; list them by class instead
  out.value = value;
  out.mask = mask;
  return true;
}

// "0xIIII" or "0xIIII:SS" (index and subindex in hex, as CANopen writes them); false otherwise.
bool parse_object_ref(const std::string& text, std::uint16_t& index, std::uint8_t& sub) {
  auto hexval = [](const std::string& t, unsigned long max, unsigned long& out, bool prefix) {
    std::string h = t;
    if (h.size() > 2 && h[0] == '0' && (h[1] == 'x' || h[1] == 'X')) h = h.substr(2);
    else if (prefix) return false;
    if (h.empty() || h.size() > 4) return false;
    for (char ch : h)
      if (!std::isxdigit(static_cast<unsigned char>(ch))) return false;
    out = std::stoul(h, nullptr, 16);
    return out <= max;
  };
  const auto colon = text.find(':');
  unsigned long i = 0, s = 0;
  if (!hexval(text.substr(0, colon), 0xFFFF, i, true) || i < 0x1000) return false;
  if (colon != std::string::npos && !hexval(text.substr(colon + 1), 0xFF, s, false)) return false;
  index = static_cast<std::uint16_t>(i);
  sub = static_cast<std::uint8_t>(s);
  return true;
}

void object_ref(ConfigNode& n, const std::string& key, std::uint16_t& index, std::uint8_t& sub) {
  const std::string text = n.get<std::string>(key);
  if (!parse_object_ref(text, index, sub))
    n.fail(key, "'" + text + "' is not an object: write index and subindex in hex, e.g. 0x203B:01");
}

// The axis' own keys; its controller: and reference: sections are handed back (for the binding,
// after the checks across axes) in controller / reference.
// `sensor_node:` (SensorNodeConfig). Non-RT.
void load_sensor_node(ConfigNode& a, AxisConfig& ax, const CanopenConfig& co) {
  auto sn = a.optional_child("sensor_node");
  if (!sn) return;
  SensorNodeConfig s;
  s.line = sn->line();
  s.node_id = static_cast<std::uint8_t>(sn->get_int_in_range("node_id", 1, 127));
  if (s.node_id == ax.node_id)
    sn->fail("node_id", "node id " + std::to_string(s.node_id) + " is the drive's (axes[].node_id): the sensor "
                        "amplifier needs a node id of its own");
  const auto bits = sn->get_int_in_range("bits", 16, 32, 32);
  if (bits != 16 && bits != 32) sn->fail("bits", "process value size " + std::to_string(bits) + " bits: 16 or 32");
  s.bits = static_cast<std::uint8_t>(bits);
  // CiA 404 analog input process value, channel 1: INTEGER32 at 0x9130, INTEGER16 at 0x7130.
  s.index = s.bits == 32 ? 0x9130 : 0x7130;
  s.subindex = 1;
  if (sn->has("object")) object_ref(*sn, "object", s.index, s.subindex);
  if (s.index == 0x6130)
    sn->fail("object", "0x6130 is the REAL32 process value; hdtorqued maps an integer one: 0x9130 (INTEGER32, "
                       "bits: 32) or 0x7130 (INTEGER16, bits: 16)");
  s.is_signed = sn->get<bool>("signed", true);
  const bool scale = sn->has("scale_nm_per_count");
  const bool mv = sn->has("mv_per_count") || sn->has("mv_per_nm");
  if (scale && mv)
    sn->fail("scale_nm_per_count", "give either scale_nm_per_count or the pair mv_per_count / mv_per_nm, not both");
  if (!scale && !mv)
    sn->fail("the sensor's scale is missing: give scale_nm_per_count (output Nm per count) or mv_per_count and "
             "mv_per_nm");
  if (scale) {
    s.nm_per_count = sn->get_in_range("scale_nm_per_count", 1e-12, 1e3);
  } else {
    const double mv_per_count = sn->get_in_range("mv_per_count", 1e-9, 1e6);
    const double mv_per_nm = sn->get_in_range("mv_per_nm", 1e-9, 1e6);
    s.nm_per_count = mv_per_count / mv_per_nm;
  }
  s.offset_nm = sn->get_in_range("offset_nm", -1e6, 1e6, 0.0);
  s.tpdo_cob_id = u32(*sn, "tpdo_cob_id", 0, 0x7FF, 0);
  s.heartbeat_consumer_ms = u32(*sn, "heartbeat_consumer_ms", 1, 600000, co.heartbeat_timeout_ms);
  if (s.heartbeat_consumer_ms <= co.heartbeat_period_ms)
    sn->fail("heartbeat_consumer_ms", "consumer timeout " + std::to_string(s.heartbeat_consumer_ms) +
                                          " ms must be longer than the node's heartbeat period "
                                          "canopen.heartbeat_period_ms = " +
                                          std::to_string(co.heartbeat_period_ms) + " ms");
  s.eds_file = sn->get<std::string>("eds", "");
  if (sn->has("eds")) {
    if (s.eds_file.empty()) sn->fail("eds", "empty path: give the amplifier's EDS or DCF file, or remove the key");
    const std::filesystem::path p(s.eds_file);
    s.eds_path = p.is_absolute() ? p.string() : (std::filesystem::path(a.file()).parent_path() / p).string();
  }
  sn->finish();
  ax.sensor_node = s;
}

// axes[].identity: the identity (0x1018) the drive must report.
void load_identity(ConfigNode& a, AxisConfig& ax) {
  if (auto id = a.optional_child("identity")) {
    if (id->has("device_type")) {
      ax.identity.device_type = u32(*id, "device_type", 0, 0xFFFFFFFF, 0);
      if ((*ax.identity.device_type & 0xFFFFu) != 0x0192u)
        id->fail("device_type", hex(*ax.identity.device_type) +
                                    ": low 16 bits must be 402 (0x0192, a CiA 402 drive)");
    } else {
      id->get_int_in_range("device_type", 0, 0xFFFFFFFF, 0);
    }
    if (id->has("vendor_id")) ax.identity.vendor_id = u32(*id, "vendor_id", 0, 0xFFFFFFFF, 0);
    else id->get_int_in_range("vendor_id", 0, 0xFFFFFFFF, 0);
    if (id->has("product_code")) ax.identity.product_code = u32(*id, "product_code", 0, 0xFFFFFFFF, 0);
    else id->get_int_in_range("product_code", 0, 0xFFFFFFFF, 0);
    if (id->has("revision")) ax.identity.revision = u32(*id, "revision", 0, 0xFFFFFFFF, 0);
    else id->get_int_in_range("revision", 0, 0xFFFFFFFF, 0);
    id->finish();
  }
}

// axes[].pdo: where the drive's process data live and how they are mapped.
void load_pdo(ConfigNode& a, AxisConfig& ax, std::uint8_t sync_counter_overflow) {
  if (auto p = a.optional_child("pdo"); p && ax.sensor_on_node()) {
    for (const char* k : {"torque_sensor_index", "torque_sensor_subindex", "torque_sensor_bits", "torque_sensor_signed"})
      if (p->has(k))
        p->fail(k, "the torque sensor is axes[].sensor_node (its own node): remove this key, or sensor_node to "
                   "map a drive object");
  }
  if (auto p = a.optional_child("pdo")) {
    ax.pdo.tpdo_cob_id = u32(*p, "tpdo_cob_id", 0, 0x7FF, 0);
    ax.pdo.rpdo_cob_id = u32(*p, "rpdo_cob_id", 0, 0x7FF, 0);
    ax.pdo.torque_sensor_index =
        static_cast<std::uint16_t>(p->get_int_in_range("torque_sensor_index", 0x2000, 0x5FFF, 0x2001));
    ax.pdo.torque_sensor_subindex =
        static_cast<std::uint8_t>(p->get_int_in_range("torque_sensor_subindex", 0, 255, 0));
    const auto sci = p->get_int_in_range("sample_counter_index", 0, 0xFFFF, 0);
    if (sci != 0 && sci < 0x2000)
      p->fail("sample_counter_index", "sample counter object " + hex(static_cast<std::uint32_t>(sci)) +
                                          " is not a manufacturer or profile object (0 = not mapped, else 0x2000..0xFFFF)");
    ax.pdo.sample_counter_index = static_cast<std::uint16_t>(sci);
    ax.pdo.sample_counter_subindex =
        static_cast<std::uint8_t>(p->get_int_in_range("sample_counter_subindex", 0, 255, 0));
    ax.pdo.sample_counter_cob_id = u32(*p, "sample_counter_cob_id", 0, 0x7FF, 0);
    {
      const auto tb = p->get_int_in_range("torque_sensor_bits", 16, 32, 16);
      if (tb != 16 && tb != 32) p->fail("torque_sensor_bits", "sensor object size " + std::to_string(tb) + " bits: 16 or 32");
      ax.pdo.torque_sensor_bits = static_cast<std::uint8_t>(tb);
      ax.pdo.torque_sensor_signed = p->get<bool>("torque_sensor_signed", true);
      ax.pdo.position_index =
          static_cast<std::uint16_t>(p->get_int_in_range("position_index", 0x2000, 0x6FFF, 0x6064));
      ax.pdo.position_subindex = static_cast<std::uint8_t>(p->get_int_in_range("position_subindex", 0, 255, 0));
      const auto pb = p->get_int_in_range("position_bits", 16, 32, 32);
      if (pb != 16 && pb != 32) p->fail("position_bits", "position object size " + std::to_string(pb) + " bits: 16 or 32");
      ax.pdo.position_bits = static_cast<std::uint8_t>(pb);
      ax.pdo.position_side = p->get_enum("position_side", {"motor", "output"}, "motor") == "output"
                                 ? AxisPdoConfig::Side::output
                                 : AxisPdoConfig::Side::motor;
      ax.pdo.torque_actual = p->get<bool>("torque_actual", false);
    }
    if (ax.pdo.sample_counter_index != 0 && sync_counter_overflow == 0)
      p->fail("sample_counter_index",
              "the TPDO sample counter is mapped but cycle.sync_counter_overflow is 0 (SYNC without "
              "counter): set cycle.sync_counter_overflow to 2..240 or remove this key");
    p->finish();
  }
}

// axes[].sensors, or sensor_node's scale and offset when the sensor is its own node.
void load_sensor_scaling(ConfigNode& a, AxisConfig& ax) {
  if (ax.sensor_on_node()) {
    // One sensor source: its scale and offset are sensor_node's.
    if (auto sens = a.optional_child("sensors")) {
      for (const char* k : {"torque_nm_per_lsb", "offset_nm"})
        if (sens->has(k))
          sens->fail(k, std::string("the torque sensor is axes[].sensor_node: give its scale and offset there "
                                    "(sensor_node.scale_nm_per_count, sensor_node.offset_nm)"));
      sens->finish();
    }
    ax.scaling.sensor_nm_per_lsb = ax.sensor_node->nm_per_count;
    ax.scaling.sensor_offset_nm = ax.sensor_node->offset_nm;
  } else {
  auto sens = a.child("sensors");
  ax.scaling.sensor_nm_per_lsb = sens.get_in_range("torque_nm_per_lsb", 1e-9, 1e3);
  ax.scaling.sensor_offset_nm = sens.get_in_range("offset_nm", -1e6, 1e6, 0.0);
  sens.finish();
  }
}

// axes[].gear and axes[].torque_scaling: from permille to output Nm.
void load_gear_and_torque_scaling(ConfigNode& a, AxisConfig& ax) {
  if (auto g = a.optional_child("gear")) {
    ax.scaling.gear_ratio = g->get_in_range("ratio", 1e-3, 1e5, 1.0);
    ax.scaling.gear_efficiency = g->get_in_range("efficiency", 0.01, 1.0, 1.0);
    g->finish();
  }
  if (auto ts = a.optional_child("torque_scaling")) {
    const std::string from = ts->get_enum("rated_from", {"object", "current", "config"}, "object");
    AxisScaling& sc = ax.scaling;
    sc.rated_from = from == "current" ? AxisScaling::RatedFrom::current
                    : from == "config" ? AxisScaling::RatedFrom::config
                                       : AxisScaling::RatedFrom::object;
    const char* only = from == "object" ? "" : "only with rated_from: object";
    if (ts->has("object")) {
      if (*only) ts->fail("object", only);
      object_ref(*ts, "object", sc.rated_object_index, sc.rated_object_subindex);
    }
    if (ts->has("unit")) {
      if (*only) ts->fail("unit", only);
      sc.rated_object_unit_nm = ts->get_enum("unit", {"mNm", "uNm"}) == "uNm" ? 1e-6 : 1e-3;
    }
    const bool cur = sc.rated_from == AxisScaling::RatedFrom::current;
    for (const char* k : {"current_object", "current_unit", "torque_constant_nm_per_a"})
      if (!cur && ts->has(k)) ts->fail(k, "only with rated_from: current");
    if (cur) {
      object_ref(*ts, "current_object", sc.rated_current_index, sc.rated_current_subindex);
      sc.rated_current_unit_a = ts->get_enum("current_unit", {"mA", "A"}, "mA") == "A" ? 1.0 : 1e-3;
      sc.torque_constant_nm_per_a = ts->get_in_range("torque_constant_nm_per_a", 1e-6, 1e4);
    }
    if (ts->has("max_step_nm")) sc.max_step_nm = ts->get_in_range("max_step_nm", 1e-9, 1e4);
    ts->finish();
  }
}

// axes[].eds and axes[].sdo: the drive's EDS file and the extra SDO writes at boot.
void load_eds_and_sdo(ConfigNode& a, AxisConfig& ax) {
  ax.eds_file = a.get<std::string>("eds", "");
  if (a.has("eds")) {
    if (ax.eds_file.empty()) a.fail("eds", "empty path: give the drive's EDS or DCF file, or remove the key");
    const std::filesystem::path p(ax.eds_file);
    ax.eds_path = p.is_absolute() ? p.string() : (std::filesystem::path(a.file()).parent_path() / p).string();
  }
  if (a.has("sdo")) {
    for (auto& e : a.elements("sdo")) {
      if (!e.is_map()) e.fail("expected {index, subindex, type, value}");
      SdoWriteConfig w;
      w.index = static_cast<std::uint16_t>(e.get_int_in_range("index", 0x1000, 0xFFFF));
      w.subindex = static_cast<std::uint8_t>(e.get_int_in_range("subindex", 0, 255));
      w.type = e.get_enum("type", {"u8", "u16", "u32", "i8", "i16", "i32"});
      w.bytes = static_cast<std::uint8_t>(w.type == "u8" || w.type == "i8" ? 1 : w.type == "u16" || w.type == "i16" ? 2 : 4);
      const bool sgn = w.type[0] == 'i';
      const std::int64_t bits = 8 * w.bytes;
      const std::int64_t lo = sgn ? -(std::int64_t{1} << (bits - 1)) : 0;
      const std::int64_t hi = sgn ? (std::int64_t{1} << (bits - 1)) - 1 : (std::int64_t{1} << bits) - 1;
      w.value = e.get_int_in_range("value", lo, hi);
      w.line = e.line();
      e.finish();
      ax.sdo.push_back(w);
    }
  }
}

void load_axis(ConfigNode& a, AxisConfig& ax, std::size_t index, std::uint8_t sync_counter_overflow,
               const CanopenConfig& co, std::optional<ConfigNode>& controller, std::optional<ConfigNode>& reference) {
  ax.name = a.get<std::string>("name", "axis" + std::to_string(index));
  ax.node_id = static_cast<std::uint8_t>(a.get_int_in_range("node_id", 1, 127));
  load_sensor_node(a, ax, co);
  load_identity(a, ax);
  load_pdo(a, ax, sync_counter_overflow);
  auto lim = a.child("limits");
  ax.scaling.rated_given = lim.has("rated_torque_nm");
  if (ax.scaling.rated_given) ax.scaling.rated_torque_nm = lim.get_in_range("rated_torque_nm", 1e-3, 1e5);
  ax.scaling.max_torque_permille =
      static_cast<std::uint16_t>(lim.get_int_in_range("max_torque_permille", 1, 32767, 1000));
  load_sensor_scaling(a, ax);
  load_gear_and_torque_scaling(a, ax);
  if (ax.scaling.rated_from == AxisScaling::RatedFrom::config && !ax.scaling.rated_given)
    lim.fail("rated_torque_nm", "torque_scaling.rated_from is config: give the motor's rated torque (Nm) here");
  if (ax.scaling.rated_from == AxisScaling::RatedFrom::current && ax.scaling.rated_given)
    lim.fail("rated_torque_nm", "torque_scaling.rated_from is current: the rated torque is the drive's rated "
                                "current x torque_constant_nm_per_a; remove this key");
  if (ax.scaling.rated_given) {  // (the torque limit against it: the controller binding)
    const std::string why = torque_step_problem(ax.scaling, ax.scaling.rated_torque_nm);
    if (!why.empty()) lim.fail("rated_torque_nm", why);
  }
  lim.finish();

  load_eds_and_sdo(a, ax);

  controller = a.child("controller");
  reference = a.optional_child("reference");
  a.finish();
}

void load_bus(ConfigNode& root, DaemonConfig& c) {
  auto bus = root.child("bus");
  c.bus.interface = bus.get<std::string>("interface");
  if (c.bus.interface.empty() || c.bus.interface.size() >= 16)
    bus.fail("interface", "interface name must be 1..15 characters");
  c.bus.bitrate = u32(bus, "bitrate", 10000, 1000000, 1000000);
  c.bus.max_load_percent = bus.get_in_range("max_load_percent", 1, 100, 60.0);
  bus.finish();
}

void load_cycle(ConfigNode& cyc, DaemonConfig& c) {
  c.cycle.period_us = u32(cyc, "period_us", 100, 100000, 1000);
  if (!canopen::interpolation_period_of_us(c.cycle.period_us))
    cyc.fail("period_us", std::to_string(c.cycle.period_us) +
                              " us has no exact 0x60C2 interpolation time period (a value 1..255 times 1 ms, "
                              "100 us, 10 us or 1 us): use whole milliseconds, a multiple of 100 us up to "
                              "25500 us, of 10 us up to 2550 us, or at most 255 us");
  c.cycle.tpdo_deadline_us = u32(cyc, "tpdo_deadline_us", 10, 100000, c.cycle.period_us * 7 / 10);
  c.cycle.max_missed_tpdos = u32(cyc, "max_missed_tpdos", 1, 1000, 3);
  c.cycle.lockstep = cyc.get<bool>("lockstep", false);
  c.cycle.lockstep_tpdo_timeout_ms = u32(cyc, "lockstep_tpdo_timeout_ms", 1, 60000, 200);
  {
    const auto ovf = cyc.get_int_in_range("sync_counter_overflow", 0, 240, 0);
    if (ovf == 1)
      cyc.fail("sync_counter_overflow",
               "1 is reserved (CiA 301 0x1019): 0 = SYNC without counter, 2..240 = counter overflow value");
    c.cycle.sync_counter_overflow = static_cast<std::uint8_t>(ovf);
  }
  if (c.cycle.tpdo_deadline_us >= c.cycle.period_us)
    cyc.fail("tpdo_deadline_us", "deadline " + std::to_string(c.cycle.tpdo_deadline_us) +
                                     " us must be shorter than the period " +
                                     std::to_string(c.cycle.period_us) + " us");
  cyc.finish();
}

void load_rt(ConfigNode& root, DaemonConfig& c) {
  if (auto rt = root.optional_child("rt")) {
    c.rt.priority = static_cast<int>(rt->get_int_in_range("priority", 0, 99, 80));
    c.rt.cpu = static_cast<int>(rt->get_int_in_range("cpu", -1, 4095, -1));
    c.rt.lock_memory = rt->get<bool>("lock_memory", true);
    c.rt.stack_kib = u32(*rt, "stack_kib", 128, 1048576, 512);
    c.rt.prefault_stack_kib = u32(*rt, "prefault_stack_kib", 0, 65536, 256);
    if (c.rt.prefault_stack_kib + kStackReserveKib > c.rt.stack_kib)
      rt->fail("prefault_stack_kib",
               "pre-faulting " + std::to_string(c.rt.prefault_stack_kib) +
                   " KiB does not fit the RT thread's stack: rt.stack_kib = " +
                   std::to_string(c.rt.stack_kib) + " KiB, of which " + std::to_string(kStackReserveKib) +
                   " KiB stay for the frames above it (at most " +
                   std::to_string(c.rt.stack_kib - kStackReserveKib) + " KiB, or raise rt.stack_kib)");
    c.rt.require_realtime = rt->get<bool>("require_realtime", false);
    if (c.rt.require_realtime && c.rt.priority == 0)
      rt->fail("require_realtime", "require_realtime is true but priority is 0 (no SCHED_FIFO)");
    rt->finish();
  }
}

void load_canopen(ConfigNode& root, DaemonConfig& c) {
  if (auto co = root.optional_child("canopen")) {
    c.canopen.sdo_timeout_ms = u32(*co, "sdo_timeout_ms", 1, 60000, 100);
    c.canopen.boot_timeout_ms = u32(*co, "boot_timeout_ms", 10, 600000, 3000);
    c.canopen.heartbeat_period_ms = u32(*co, "heartbeat_period_ms", 1, 65535, 100);
    c.canopen.heartbeat_timeout_ms = u32(*co, "heartbeat_timeout_ms", 1, 600000, 350);
    c.canopen.enable_timeout_ms = u32(*co, "enable_timeout_ms", 10, 600000, 2000);
    if (c.canopen.heartbeat_timeout_ms <= c.canopen.heartbeat_period_ms)
      co->fail("heartbeat_timeout_ms",
               "heartbeat timeout " + std::to_string(c.canopen.heartbeat_timeout_ms) +
                   " ms must be longer than the drive's heartbeat period " +
                   std::to_string(c.canopen.heartbeat_period_ms) + " ms");
    c.canopen.master_node_id = static_cast<std::uint8_t>(co->get_int_in_range("master_node_id", 1, 127, 127));
    c.canopen.require_heartbeat_consumer = co->get<bool>("require_heartbeat_consumer", true);
    c.canopen.master_heartbeat_ms = u32(*co, "master_heartbeat_ms", 0, 65535, 100);
    if (c.canopen.master_heartbeat_ms == 0 && c.canopen.require_heartbeat_consumer)
      co->fail("master_heartbeat_ms",
               "0 sends no master heartbeat, so no drive can notice that the master died; set "
               "canopen.require_heartbeat_consumer: false to run so");
    c.canopen.drive_consumer_ms = u32(*co, "drive_consumer_ms", 1, 65535,
                                      std::min<std::uint32_t>(65535, 3 * c.canopen.master_heartbeat_ms));
    if (c.canopen.master_heartbeat_ms != 0 && c.canopen.drive_consumer_ms <= c.canopen.master_heartbeat_ms)
      co->fail("drive_consumer_ms", "consumer time " + std::to_string(c.canopen.drive_consumer_ms) +
                                        " ms must be longer than the master heartbeat period " +
                                        std::to_string(c.canopen.master_heartbeat_ms) + " ms");
    {
      const std::string o =
          co->get_enum("abort_connection_option", {"fault", "disable_voltage", "quick_stop"}, "quick_stop");
      c.canopen.abort_connection_option = o == "fault" ? 1 : o == "disable_voltage" ? 2 : 3;
    }
    co->finish();
  }
}

void load_fault_policy(ConfigNode& root, DaemonConfig& c) {
  if (auto f = root.optional_child("fault_policy")) {
    c.faults.on_fault = fault_action(*f, "on_fault");
    c.faults.max_resets = u32(*f, "max_resets", 0, 1000, 3);
    c.faults.fault_window_s = f->get_in_range("fault_window_s", 0.1, 86400, 60.0);
    c.faults.reset_delay_ms = u32(*f, "reset_delay_ms", 0, 60000, 500);
    c.faults.on_heartbeat_loss = fault_action(*f, "on_heartbeat_loss");
    c.faults.on_heartbeat_return = f->get_enum("on_heartbeat_return", {"wait", "resume"}, "wait") == "resume"
                                       ? FaultPolicyConfig::OnReturn::resume
                                       : FaultPolicyConfig::OnReturn::wait;
    if (f->has("auto_reset_codes")) {
      c.faults.auto_reset_codes.clear();
      for (auto& e : f->elements("auto_reset_codes")) {
        const std::string text = e.as<std::string>();
        FaultPolicyConfig::CodeClass cc;
        if (!parse_code_class(text, cc))
          e.fail("'" + text + "' is not an error code class: 0x and 4 hex digits, trailing ones may be x "
                 "(0x81xx = 0x8100..0x81FF, 0x8130 = that code only); not all four free");
        c.faults.auto_reset_codes.push_back(cc);
      }
    }
    f->finish();
  }
}

// safety, shutdown and telemetry.
void load_safety_shutdown_telemetry(ConfigNode& root, DaemonConfig& c) {
  if (auto s = root.optional_child("safety")) {
    c.safety.off_cycles = u32(*s, "off_cycles", 1, 1000, 10);
    const std::string cw = s->get_enum("off_controlword", {"quick_stop", "disable_voltage", "shutdown"}, "quick_stop");
    c.safety.off_controlword = cw == "disable_voltage" ? OffControlword::disable_voltage
                               : cw == "shutdown"      ? OffControlword::shutdown
                                                       : OffControlword::quick_stop;
    s->finish();
  }
  if (auto s = root.optional_child("shutdown")) {
    c.shutdown.ramp_ms = u32(*s, "ramp_ms", 0, 10000, 200);
    s->finish();
  }
  if (auto t = root.optional_child("telemetry")) {
    c.telemetry.file = t->get<std::string>("file", "");
    c.telemetry.decimation = u32(*t, "decimation", 1, 100000, 1);
    t->finish();
  }
}

// identification and control_socket.
void load_identification_and_control_socket(ConfigNode& root, DaemonConfig& c) {
  if (auto id = root.optional_child("identification")) {
    c.identification.max_saturation_share = id->get_in_range("max_saturation_share", 0.0, 1.0, 0.01);
    if (id->has("max_output_nm")) c.identification.max_output_nm = id->get_in_range("max_output_nm", 1e-3, 1e5);
    c.identification.ramp_ms = u32(*id, "ramp_ms", 0, 10000, 200);
    c.identification.max_missed_tpdos = u32(*id, "max_missed_tpdos", 0, 100, 3);
    c.identification.locked_max_speed_rad_s = id->get_in_range("locked_max_speed_rad_s", 1e-3, 1e4, 10.0);
    c.identification.locked_max_travel_rad = id->get_in_range("locked_max_travel_rad", 1e-4, 1e4, 0.5);
    c.identification.max_samples = u32(*id, "max_samples", 1000, 100000000, 1000000);
    id->finish();
  }
  if (auto cs = root.optional_child("control_socket")) {
    c.control_socket.enabled = cs->get<bool>("enabled", true);
    // Read once, by the control server's own loader (unknown keys, mode, path length, ...).
    ConfigNode copy = *cs;
    c.control_socket.server = ctl::load_control_server_config(copy);
    c.control_socket.path_given = cs->has("path");
  } else {
    c.control_socket.enabled = false;
  }
}

// axes: every axis, its node ids and PDO COB-IDs unique on the bus, its controller bound.
void load_axes(ConfigNode& root, DaemonConfig& c) {
  auto axes = root.elements("axes");
  if (axes.empty()) root.fail("axes", "at least one axis is required");
  std::map<std::uint32_t, std::string> cobs;
  std::map<int, std::string> nodes;
  for (std::size_t i = 0; i < axes.size(); ++i) {
    AxisConfig ax;
    std::optional<ConfigNode> ctl_node, ref_node;
    load_axis(axes[i], ax, i, c.cycle.sync_counter_overflow, c.canopen, ctl_node, ref_node);
    if (auto it = nodes.find(ax.node_id); it != nodes.end())
      axes[i].fail("node_id", "node id " + std::to_string(ax.node_id) + " is already used by " +
                                  it->second);
    if (c.canopen.master_heartbeat_ms != 0 && ax.node_id == c.canopen.master_node_id)
      axes[i].fail("node_id", "node id " + std::to_string(ax.node_id) +
                                  " is the master's (canopen.master_node_id): both heartbeats would be " +
                                  hex(0x700u + ax.node_id));
    nodes[ax.node_id] = axes[i].path();
    if (ax.sensor_node) {
      const std::uint8_t sid = ax.sensor_node->node_id;
      if (auto it = nodes.find(sid); it != nodes.end())
        axes[i].fail("sensor_node", "sensor node id " + std::to_string(sid) + " is already used by " + it->second);
      if (c.canopen.master_heartbeat_ms != 0 && sid == c.canopen.master_node_id)
        axes[i].fail("sensor_node", "sensor node id " + std::to_string(sid) + " is the master's (canopen.master_node_id)");
      nodes[sid] = axes[i].path() + ".sensor_node";
    }
    std::vector<std::uint32_t> own = {ax.tpdo_cob(), ax.rpdo_cob()};
    if (ax.uses_tpdo2()) own.push_back(ax.tpdo2_cob());
    if (ax.sensor_node) own.push_back(ax.sensor_node->tpdo_cob());
    for (std::uint32_t cob : own) {
      if (cob == 0x080 || cob == 0x000 || (cob >= 0x581 && cob <= 0x67F) || cob >= 0x700)
        axes[i].fail("pdo", "PDO COB-ID " + hex(cob) + " collides with NMT/SYNC/SDO/heartbeat");
      if (auto it = cobs.find(cob); it != cobs.end())
        axes[i].fail("pdo", "PDO COB-ID " + hex(cob) + " is already used by " + it->second);
      cobs[cob] = axes[i].path();
    }
    // The controller binding loads controller/reference into ax.controller / ax.reference.
    bind_axis_config_non_rt(ax, *ctl_node, ref_node ? &*ref_node : nullptr, c.period_s());
    if ((ax.pdo.position_bits != 32 || ax.pdo.position_side == AxisPdoConfig::Side::output) &&
        ax.controller.estimator.modulo_counts != 0) {
      ConfigNode ctl = *ctl_node;
      ctl.fail("estimator", "modulo_counts is for a 32-bit motor-side position: with pdo.position_bits 16 or "
                            "pdo.position_side output hdtorqued unwraps the position itself and hands the "
                            "estimator motor counts; set modulo_counts to 0");
    }
    const double nyquist = 0.5 / c.period_s();
    if (ax.controller.dob.cutoff_hz >= nyquist) {
      ConfigNode ctl = *ctl_node;
      ctl.fail("Q_do cut-off " + std::to_string(ax.controller.dob.cutoff_hz) +
               " Hz is not below the Nyquist frequency " + std::to_string(nyquist) +
               " Hz of cycle.period_us = " + std::to_string(c.cycle.period_us));
    }
    c.axes.push_back(std::move(ax));
  }
}

void check_rpdo_deadline(ConfigNode& cyc, const DaemonConfig& c) {
  // The RPDOs go out after the TPDO deadline (at the latest) and must be on the wire before the next
  // SYNC. In lockstep the deadline is not used (cycle.lockstep_tpdo_timeout_ms is).
  if (!c.cycle.lockstep) {
    const double left_us = static_cast<double>(c.cycle.period_us - c.cycle.tpdo_deadline_us);
    const double need_us = rpdo_wire_time_us(c) + kRpdoMarginUs;
    if (left_us < need_us) {
      char b[320];
      std::snprintf(b, sizeof b,
                    "deadline %u us leaves %.0f us before the next SYNC, less than the %.0f us the "
                    "RPDOs need (%zu x %u bits worst case at %u bit/s = %.0f us, + %u us margin)",
                    c.cycle.tpdo_deadline_us, left_us, need_us, c.axes.size(), worst_case_frame_bits(4),
                    c.bus.bitrate, rpdo_wire_time_us(c), kRpdoMarginUs);
      cyc.fail("tpdo_deadline_us", b);
    }
  }
}

void check_bus_load(ConfigNode& root, const DaemonConfig& c) {
  const double load = bus_load_percent(c);
  if (load > c.bus.max_load_percent) {
    char b[256];
    std::snprintf(b, sizeof b,
                  "bus load %.1f %% (%zu axes, SYNC%s + TPDO 8 B + RPDO 4 B%s every %u us at %u bit/s, "
                  "worst-case stuffing) exceeds bus.max_load_percent = %.1f",
                  load, c.axes.size(), c.cycle.sync_counter_overflow ? " 1 B" : "",
                  [&] {
                    for (const auto& ax : c.axes)
                      if (ax.sample_counter_mapped()) return " + sample-counter TPDO 1 B";
                    return "";
                  }(),
                  c.cycle.period_us, c.bus.bitrate, c.bus.max_load_percent);
    root.fail("axes", b);
  }
}

DaemonConfig load(ConfigNode root) {
  DaemonConfig c;
  c.file = root.file();
  if (!root.is_map()) root.fail("expected a map at the top level");

  c.instance = root.get<std::string>("instance", "default");
  if (exchange::segment_name(c.instance, "axis").empty())
    root.fail("instance", "instance name '" + c.instance + "' must be 1..31 characters of A-Z a-z 0-9 _ -");

  c.state_directory = root.get<std::string>("state_directory", "");
  if (root.has("state_directory") && (c.state_directory.empty() || c.state_directory[0] != '/'))
    root.fail("state_directory", "'" + c.state_directory + "' is not an absolute directory path");
  if (c.state_directory.empty()) c.state_directory = default_state_directory_non_rt();

  load_bus(root, c);
  auto cyc = root.child("cycle");
  load_cycle(cyc, c);
  load_rt(root, c);
  load_canopen(root, c);
  load_fault_policy(root, c);
  load_safety_shutdown_telemetry(root, c);
  load_identification_and_control_socket(root, c);
  load_axes(root, c);
  check_rpdo_deadline(cyc, c);
  check_bus_load(root, c);
  root.finish();
  return c;
}

}  // namespace

std::string torque_step_problem(const AxisScaling& sc, double motor_rated_nm) {
  const double step = sc.output_nm_per_permille(motor_rated_nm);
  if (!sc.max_step_nm || step <= *sc.max_step_nm * (1.0 + 1e-9)) return "";
  char b[512];
  std::snprintf(b, sizeof b,
                "one 0x6071 step is %.6g Nm at the output (rated %.6g Nm x gear %.6g x efficiency %.6g / 1000), "
                "coarser than torque_scaling.max_step_nm = %.6g Nm",
                step, motor_rated_nm, sc.gear_ratio, sc.gear_efficiency, *sc.max_step_nm);
  return b;
}

std::string torque_limit_problem(const AxisScaling& sc, double motor_rated_nm) {
  const double drive_max = sc.output_nm_per_permille(motor_rated_nm) * sc.max_torque_permille;
  if (sc.torque_limit_nm <= drive_max + 1e-9) return "";
  char b[512];
  std::snprintf(b, sizeof b,
                "controller torque limit %.6g Nm exceeds the drive's max torque at the output (rated %.6g Nm x "
                "gear %.6g x efficiency %.6g x limits.max_torque_permille %u / 1000 = %.6g Nm)",
                sc.torque_limit_nm, motor_rated_nm, sc.gear_ratio, sc.gear_efficiency,
                static_cast<unsigned>(sc.max_torque_permille), drive_max);
  return b;
}

std::string torque_scaling_problem(const AxisConfig& axis, double motor_rated_nm) {
  std::string why = torque_step_problem(axis.scaling, motor_rated_nm);
  return why.empty() ? torque_limit_problem(axis.scaling, motor_rated_nm) : why;
}

double bus_load_percent(const DaemonConfig& cfg) {
  double bits_per_cycle = worst_case_frame_bits(cfg.cycle.sync_counter_overflow >= 2 ? 1 : 0);
  for (const auto& ax : cfg.axes)
    bits_per_cycle += worst_case_frame_bits((ax.tpdo1_bits() + 7) / 8) + worst_case_frame_bits(4) +
                      (ax.uses_tpdo2() ? worst_case_frame_bits((ax.tpdo2_bits() + 7) / 8) : 0) +
                      (ax.sensor_node ? worst_case_frame_bits(ax.sensor_node->bits / 8u) : 0);
  return 100.0 * bits_per_cycle / (cfg.period_s() * static_cast<double>(cfg.bus.bitrate));
}

double rpdo_wire_time_us(const DaemonConfig& cfg) {
  return 1e6 * static_cast<double>(cfg.axes.size() * worst_case_frame_bits(4)) /
         static_cast<double>(cfg.bus.bitrate);
}

DaemonConfig load_daemon_config(const std::string& path) {
  return load(ConfigNode::load_file(path));
}

DaemonConfig load_daemon_config_string(const std::string& text, const std::string& name) {
  return load(ConfigNode::load_string(text, name));
}

}  // namespace hdtorque::daemon
