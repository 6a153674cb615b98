// The boot's plan of SDO writes/reads against what the real boot sequence sends to an in-process
// drive, and the check of a BootConfig against an EDS.
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "drivers/canopen/boot.h"
#include "drivers/canopen/boot_plan.h"
#include "drivers/canopen/eds.h"
#include "fake_drive.h"

namespace hdtorque::canopen {

namespace {

using Access3 = std::tuple<unsigned, unsigned, unsigned>;  // index, subindex, bytes

// Expedited SDO requests of the master to `node` in `sent`: downloads (ccs 1) with their size,
// uploads (ccs 2) with size 0.
void record(const std::vector<can::CanFrame>& sent, std::uint8_t node, std::set<Access3>& downloads,
            std::set<std::pair<unsigned, unsigned>>& uploads) {
  for (const auto& f : sent) {
    if (f.id != 0x600u + node || f.len != 8) continue;
    const unsigned idx = f.data[1] | (unsigned{f.data[2]} << 8);
    const unsigned sub = f.data[3];
    const unsigned ccs = f.data[0] >> 5;
    if (ccs == 1) {
      ASSERT_EQ(f.data[0] & 0x03, 0x03) << "expected an expedited download with size";
      downloads.insert({idx, sub, 4u - ((f.data[0] >> 2) & 3u)});
    } else if (ccs == 2) {
      uploads.insert({idx, sub});
    }
  }
}

std::set<Access3> plan_set(const BootConfig& cfg) {
  std::set<Access3> s;
  for (const auto& w : planned_sdo_writes(cfg)) s.insert({w.index, w.subindex, unsigned(data_type_size(w.type))});
  return s;
}

std::set<std::pair<unsigned, unsigned>> read_set(const BootConfig& cfg) {
  std::set<std::pair<unsigned, unsigned>> s;
  for (const auto& r : planned_sdo_reads(cfg)) s.insert({r.index, r.subindex});
  return s;
}

std::string show(const std::set<Access3>& s) {
  std::string o;
  for (const auto& [i, sub, n] : s) o += object_label(std::uint16_t(i), std::uint8_t(sub)) + "/" + std::to_string(n) + " ";
  return o;
}

// Runs the real boot against the fake drive and compares with the plan.
void expect_plan_matches_boot(test::FakeDrive& d, const BootConfig& cfg) {
  test::FakeBusIo io(d);
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_TRUE(r.ok) << r.message(cfg.node_id);
  std::set<Access3> downloads;
  std::set<std::pair<unsigned, unsigned>> uploads;
  record(io.sent, cfg.node_id, downloads, uploads);
  EXPECT_EQ(downloads, plan_set(cfg)) << "boot: " << show(downloads) << "\nplan: " << show(plan_set(cfg));
  EXPECT_EQ(uploads, read_set(cfg));
}

}  // namespace

TEST(BootPlan, planned_writes_and_reads_are_exactly_what_the_default_boot_sends) {
  test::FakeDrive d;
  expect_plan_matches_boot(d, BootConfig::default_cst(5));
}

TEST(BootPlan, planned_writes_follow_the_sync_counter_a_third_pdo_and_the_identity_checks) {
  test::FakeDrive d;
  d.od.add_var(0x1019, 0, "Synchronous counter overflow value", DataType::unsigned8, Access::read_write, 0);
  d.od.add_var(0x2111, 0, "Sample counter", DataType::unsigned8, Access::read_only, 0, true);
  PdoConfig t2;
  t2.direction = PdoDirection::tpdo;
  t2.number = 2;
  d.pdos.add(t2);
  BootConfig cfg = BootConfig::default_cst(5);
  cfg.sync_counter_overflow = 200;
  cfg.cycle_period_us = 2000;
  cfg.heartbeat_producer_ms = 0;
  cfg.identity.vendor_id = 0x12345678;
  cfg.identity.product_code = 0x402;
  PdoConfig p2;
  p2.direction = PdoDirection::tpdo;
  p2.number = 2;
  p2.mapping.add(0x2111, 0, 8);
  cfg.pdos.push_back(p2);
  expect_plan_matches_boot(d, cfg);
  bool has_1019 = false;
  for (const auto& w : planned_sdo_writes(cfg))
    has_1019 = has_1019 || (w.index == 0x1019 && w.type == DataType::unsigned8);
  EXPECT_TRUE(has_1019);
}

TEST(BootPlan, planned_writes_follow_the_tpdo_timers_0x60c2_0x6072_and_the_configured_sdo_list) {
  test::FakeDrive d;
  d.od.add_var(0x1800, 3, "Inhibit time", DataType::unsigned16, Access::read_write, 10);
  d.od.add_var(0x1800, 5, "Event timer", DataType::unsigned16, Access::read_write, 0);
  d.od.add_var(0x60C2, 1, "Interpolation time period value", DataType::unsigned8, Access::read_write, 0);
  d.od.add_var(0x60C2, 2, "Interpolation time index", DataType::integer8, Access::read_write, 0);
  d.od.add_var(0x6072, 0, "Max torque", DataType::unsigned16, Access::read_write, 100);
  d.od.add_var(0x2000, 1, "Vendor parameter", DataType::unsigned32, Access::read_write, 0);
  BootConfig cfg = BootConfig::default_cst(5);
  cfg.max_torque_permille = 2800;
  cfg.sdo_writes.push_back({0x2000, 1, {1, 0, 0, 0}, 1, "axes[0].sdo[0] (x.yaml:1)"});
  expect_plan_matches_boot(d, cfg);
  const auto plan = plan_set(cfg);
  for (const Access3& a : {Access3{0x1800, 3, 2}, Access3{0x1800, 5, 2}, Access3{0x60C2, 1, 1}, Access3{0x60C2, 2, 1},
                           Access3{0x6072, 0, 2}, Access3{0x2000, 1, 4}})
    EXPECT_EQ(plan.count(a), 1u) << object_label(std::uint16_t(std::get<0>(a)), std::uint8_t(std::get<1>(a)));
  // A drive without the optional objects: the boot still sends each write once (and skips it on
  // the abort); only the read-back of the skipped 0x6072 is left out.
  test::FakeDrive bare;
  bare.od.add_var(0x2000, 1, "Vendor parameter", DataType::unsigned32, Access::read_write, 0);
  test::FakeBusIo io(bare);
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_TRUE(r.ok) << r.message(cfg.node_id);
  std::set<Access3> downloads;
  std::set<std::pair<unsigned, unsigned>> uploads;
  record(io.sent, cfg.node_id, downloads, uploads);
  EXPECT_EQ(downloads, plan) << "boot: " << show(downloads) << "\nplan: " << show(plan);
  auto reads = read_set(cfg);
  reads.erase({0x6072u, 0u});
  EXPECT_EQ(uploads, reads);
}

TEST(BootPlan, planned_writes_leave_out_what_the_eds_lacks_and_the_check_does_not_report_it) {
  const EdsFile eds = parse_eds_string(
      "[1000]\nParameterName=Device type\nObjectType=0x7\nDataType=0x0007\nAccessType=ro\nDefaultValue=0x00020192\n");
  BootConfig cfg = BootConfig::default_cst(5);
  cfg.max_torque_permille = 1000;
  apply_eds_facts(cfg, eds, "tiny.eds");
  EXPECT_TRUE(cfg.eds_known);
  for (const auto& o : {ObjectRef{0x1006, 0}, ObjectRef{0x1019, 0}, ObjectRef{0x60C2, 1}, ObjectRef{0x60C2, 2},
                        ObjectRef{0x6072, 0}, ObjectRef{0x1800, 3}, ObjectRef{0x1800, 5}})
    EXPECT_TRUE(cfg.is_absent(o.index, o.subindex)) << object_label(o.index, o.subindex);
  EXPECT_FALSE(cfg.is_absent(0x1400, 3)) << "an RPDO has no timers the boot writes";
  test::FakeDrive d;  // has 0x1006, lacks the others
  expect_plan_matches_boot(d, cfg);
  for (const auto& w : planned_sdo_writes(cfg)) {
    EXPECT_NE(w.index, 0x1006) << w.what;
    EXPECT_NE(w.index, 0x6072) << w.what;
    EXPECT_NE(w.index, 0x60C2) << w.what;
  }
  // The check against this EDS reports what is missing, but none of the objects the boot leaves
  // out — except 0x1019 with a SYNC counter: a drive without it cannot follow the counter.
  const auto reported = [](const std::vector<EdsProblem>& ps, std::uint16_t i) {
    for (const auto& p : ps)
      if (p.index == i) return true;
    return false;
  };
  const auto ps = check_boot_against_eds(cfg, eds);
  EXPECT_TRUE(reported(ps, 0x6060));
  for (const std::uint16_t i : {std::uint16_t{0x1006}, std::uint16_t{0x1019}, std::uint16_t{0x60C2}, std::uint16_t{0x6072}}) EXPECT_FALSE(reported(ps, i)) << object_label(i, 0);
  cfg.sync_counter_overflow = 240;
  EXPECT_TRUE(reported(check_boot_against_eds(cfg, eds), 0x1019));
}

// An EDS object without a ParameterName (the reader accepts it): the problem names the object by
// what the boot writes there, never by an empty name.
TEST(BootPlan, a_problem_with_an_unnamed_eds_object_is_named_after_what_the_boot_writes) {
  const EdsFile eds = parse_eds_string(
      "[1017]\nParameterName=\nObjectType=7\nDataType=7\nAccessType=ro\nDefaultValue=0\n", "unnamed.eds");
  const auto ps = check_boot_against_eds(BootConfig::default_cst(1), eds);
  bool found = false;
  for (const auto& p : ps) {
    EXPECT_FALSE(p.name.empty()) << object_label(p.index, p.subindex) << ": " << p.reason;
    if (p.index == 0x1017) {
      found = true;
      EXPECT_NE(p.name.find("heartbeat"), std::string::npos) << p.name;
    }
  }
  EXPECT_TRUE(found) << "0x1017 read-only is not reported";
}

}  // namespace hdtorque::canopen
