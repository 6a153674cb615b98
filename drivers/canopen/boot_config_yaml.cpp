#include "drivers/canopen/boot_config_yaml.h"

#include "drivers/canopen/cob_id.h"

namespace hdtorque::canopen {

namespace {

std::optional<std::uint32_t> opt_u32(ConfigNode& n, const std::string& key) {
  if (!n.has(key)) {
    (void)n.get<std::int64_t>(key, 0);  // mark as known
    return std::nullopt;
  }
  return static_cast<std::uint32_t>(n.get_int_in_range(key, 0, 0xFFFFFFFFll));
}

PdoConfig load_pdo(ConfigNode& p, std::uint8_t node) {
  PdoConfig c;
  c.direction = p.get_enum("direction", {"rpdo", "tpdo"}) == "rpdo" ? PdoDirection::rpdo : PdoDirection::tpdo;
  c.number = static_cast<std::uint16_t>(p.get_int_in_range("number", 1, 512));
  c.cob_id = static_cast<std::uint32_t>(p.get_int_in_range("cob_id", 0, 0x7FF, 0));
  if (c.cob_id != 0 && c.cob_id < 0x081) p.fail("cob_id", "COB-ID below 0x081 is reserved (NMT, SYNC)");
  if (c.cob_id == 0 && c.number > 4) p.fail("cob_id", "PDOs above 4 have no default COB-ID; set cob_id");
  c.transmission_type = static_cast<std::uint8_t>(p.get_int_in_range("transmission_type", 0, 255, 1));
  if (c.transmission_type > 240 && c.transmission_type < 254) {
    p.fail("transmission_type", "241..253 are reserved or RTR-only; use 0..240, 254 or 255");
  }
  auto entries = p.elements("mapping");
  if (entries.size() > kPdoMaxEntries) p.fail("mapping", "at most 8 entries");
  for (auto& e : entries) {
    if (!e.is_sequence() || e.size() != 3) e.fail("expected [index, subindex, bits]");
    auto parts = e.elements();
    const auto idx = parts[0].as<std::int64_t>();
    const auto sub = parts[1].as<std::int64_t>();
    const auto bits = parts[2].as<std::int64_t>();
    if (idx < 1 || idx > 0xFFFF) parts[0].fail("index must be 0x0001..0xFFFF");
    if (sub < 0 || sub > 255) parts[1].fail("subindex must be 0..255");
    if (bits < 1 || bits > 64) parts[2].fail("bit length must be 1..64");
    c.mapping.add(static_cast<std::uint16_t>(idx), static_cast<std::uint8_t>(sub), static_cast<std::uint8_t>(bits));
  }
  if (c.mapping.total_bits() > 64) p.fail("mapping", "mapped objects exceed 64 bits (" +
                                             std::to_string(c.mapping.total_bits()) + ")");
  (void)node;
  p.finish();
  return c;
}

}  // namespace

BootConfig load_boot_config(ConfigNode& node) {
  const auto id = static_cast<std::uint8_t>(node.get_int_in_range("node_id", 1, 127));
  BootConfig c = BootConfig::default_cst(id);
  c.expected_device_type = opt_u32(node, "device_type");
  if (c.expected_device_type && (*c.expected_device_type & 0xFFFFu) != kDeviceProfile402) {
    node.fail("device_type", "low 16 bits must be 402 (0x0192, CiA 402 drive)");
  }
  if (auto idn = node.optional_child("identity")) {
    c.identity.vendor_id = opt_u32(*idn, "vendor_id");
    c.identity.product_code = opt_u32(*idn, "product_code");
    c.identity.revision = opt_u32(*idn, "revision");
    c.identity.serial = opt_u32(*idn, "serial");
    idn->finish();
  }
  c.cycle_period_us = static_cast<std::uint32_t>(node.get_int_in_range("cycle_period_us", 0, 1'000'000, 1000));
  c.heartbeat_producer_ms = static_cast<std::uint16_t>(node.get_int_in_range("heartbeat_producer_ms", 0, 65535, 100));
  c.mode_of_operation = static_cast<std::int8_t>(node.get_int_in_range("mode_of_operation", -128, 127, 10));
  c.bootup_timeout_ns = node.get_int_in_range("bootup_timeout_ms", 1, 600'000, 2000) * 1'000'000;
  c.reset_communication = node.get<bool>("reset_communication", true);
  c.start_node = node.get<bool>("start_node", true);
  if (auto sdo = node.optional_child("sdo")) {
    c.sdo.timeout_ns = sdo->get_int_in_range("timeout_ms", 1, 60'000, 100) * 1'000'000;
    c.sdo.retries = static_cast<int>(sdo->get_int_in_range("retries", 0, 100, 2));
    sdo->finish();
  }
  if (node.has("pdos")) {
    c.pdos.clear();
    for (auto& p : node.elements("pdos")) c.pdos.push_back(load_pdo(p, id));
  }
  node.finish();
  return c;
}

}  // namespace hdtorque::canopen
