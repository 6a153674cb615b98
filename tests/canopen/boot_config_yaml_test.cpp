#include <gtest/gtest.h>

#include "drivers/canopen/boot_config_yaml.h"

namespace hdtorque::canopen {

TEST(BootConfigYaml, full_file_is_read_with_hex_and_pdo_list) {
  auto n = ConfigNode::load_string(R"(node_id: 7
device_type: 0x00020192
identity: {vendor_id: 0x12345678, product_code: 0x402}
cycle_period_us: 2000
heartbeat_producer_ms: 50
bootup_timeout_ms: 3000
sdo: {timeout_ms: 20, retries: 4}
pdos:
  - {direction: rpdo, number: 1, mapping: [[0x6040, 0, 16], [0x6071, 0, 16]]}
  - {direction: tpdo, number: 1, cob_id: 0x190, transmission_type: 1,
     mapping: [[0x6041, 0, 16], [0x6077, 0, 16], [0x6064, 0, 32]]}
)", "drive.yaml");
  const BootConfig c = load_boot_config(n);
  EXPECT_EQ(c.node_id, 7);
  EXPECT_EQ(c.expected_device_type.value(), 0x00020192u);
  EXPECT_EQ(c.identity.vendor_id.value(), 0x12345678u);
  EXPECT_FALSE(c.identity.revision);
  EXPECT_EQ(c.cycle_period_us, 2000u);
  EXPECT_EQ(c.heartbeat_producer_ms, 50);
  EXPECT_EQ(c.bootup_timeout_ns, 3'000'000'000);
  EXPECT_EQ(c.sdo.timeout_ns, 20'000'000);
  EXPECT_EQ(c.sdo.retries, 4);
  ASSERT_EQ(c.pdos.size(), 2u);
  EXPECT_EQ(c.pdos[0].effective_cob_id(7), 0x207u);
  EXPECT_EQ(c.pdos[1].effective_cob_id(7), 0x190u);
  EXPECT_EQ(c.pdos[1].mapping.total_bits(), 64u);
}

TEST(BootConfigYaml, defaults_are_the_cst_layout) {
  auto n = ConfigNode::load_string("node_id: 3\n", "drive.yaml");
  const BootConfig c = load_boot_config(n);
  EXPECT_EQ(c.pdos.size(), 2u);
  EXPECT_EQ(c.mode_of_operation, 10);
}

TEST(BootConfigYaml, mistakes_are_reported_with_file_line_and_key) {
  const std::pair<const char*, const char*> bad[] = {
      {"node_id: 0\n", "drive.yaml:1: node_id:"},
      {"node_id: 3\nheartbeat_producer_msec: 10\n", "did you mean 'heartbeat_producer_ms'?"},
      {"node_id: 3\ndevice_type: 0x00020191\n", "drive.yaml:2: device_type: low 16 bits must be 402"},
      {"node_id: 3\npdos:\n  - {direction: rpdo, number: 1, mapping: [[0x6040, 0, 16], [0x6071, 0, 64]]}\n",
       "pdos[0].mapping: mapped objects exceed 64 bits (80)"},
      {"node_id: 3\npdos:\n  - {direction: rpdo, number: 1, mapping: [[0x6040, 0]]}\n",
       "expected [index, subindex, bits]"},
      {"node_id: 3\npdos:\n  - {direction: rpdo, number: 5, mapping: []}\n", "PDOs above 4 have no default COB-ID"},
      {"node_id: 3\npdos:\n  - {direction: sideways, number: 1, mapping: []}\n", "pdos[0].direction"},
  };
  for (const auto& [text, want] : bad) {
    try {
      auto n = ConfigNode::load_string(text, "drive.yaml");
      (void)load_boot_config(n);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  }
}

}  // namespace hdtorque::canopen
