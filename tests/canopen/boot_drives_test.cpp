// The boot against the object dictionaries of two real drives, built from their vendor EDS
// (tests/data/eds): it must boot to the end, and its SDO traffic must equal, request for request,
// the listing docs/drives.md shows for that drive ("Booting an EPOS4 / a C5-E", between the
// marker comments), so the documentation cannot drift from what the boot does.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/canopen/boot.h"
#include "drivers/canopen/boot_plan.h"
#include "drivers/canopen/eds.h"
#include "drivers/canopen/eds_dictionary.h"
#include "fake_drive.h"

namespace hdtorque::canopen {

namespace {

std::string source(const std::string& rel) { return std::string(HDT_SOURCE_DIR) + "/" + rel; }

// A drive whose dictionary is its EDS; what an EDS cannot state is added by the test: the mode
// display follows the mode (as CiA 402 requires), and values the file leaves out.
struct EdsDrive {
  std::uint8_t node;
  ObjectDictionary od;
  SdoServer sdo;
  NmtSlave nmt;
  EdsDrive(const std::string& eds, std::uint8_t node_id)
      : node(node_id), od(dictionary_from_eds_non_rt(parse_eds_file(eds), node_id).od), sdo(od, node_id), nmt(node_id) {
    OdEntry* mode = od.find(0x6060, 0);
    if (mode != nullptr) {
      mode->after_write = [this](OdEntry& e) {
        if (OdEntry* d = od.find(0x6061, 0)) d->raw = e.raw;
      };
    }
    nmt.boot(0);
    can::CanFrame f;
    while (nmt.pop_tx(f)) {
    }
  }
  std::vector<can::CanFrame> handle(const can::CanFrame& f, std::int64_t now) {
    std::vector<can::CanFrame> out;
    const auto a = nmt.on_frame(f, now);
    if (a == NmtSlave::Action::reset_communication || a == NmtSlave::Action::reset_node) {
      sdo.reset();
      od.reset_to_defaults(0x1000, 0x1FFF);
      nmt.boot(now);
    }
    if (f.id == 0x600u + node) {
      if (auto r = sdo.on_frame(f, now)) out.push_back(*r);
    }
    can::CanFrame t;
    while (nmt.pop_tx(t)) out.push_back(t);
    return out;
  }
};

struct EdsBusIo : FrameIo {
  EdsDrive& drive;
  std::deque<can::CanFrame> rx;
  std::vector<can::CanFrame> sent;
  std::int64_t t = 0;
  explicit EdsBusIo(EdsDrive& d) : drive(d) {}
  bool send(const can::CanFrame& f) override {
    sent.push_back(f);
    for (auto& r : drive.handle(f, t)) rx.push_back(r);
    return true;
  }
  bool receive(can::CanFrame& out, std::int64_t deadline) override {
    if (rx.empty()) {
      if (deadline > t) t = deadline;
      return false;
    }
    t += 100'000;
    out = rx.front();
    rx.pop_front();
    return true;
  }
  std::int64_t now_ns() override { return t; }
};

// "upload   0x1000:00" / "download 0x1400:01 = 0x80000201" (the value's digits give its size),
// one per SDO request of the master.
std::vector<std::string> sdo_requests(const std::vector<can::CanFrame>& sent, std::uint8_t node) {
  std::vector<std::string> out;
  for (const auto& f : sent) {
    if (f.id != 0x600u + node || f.len != 8) continue;
    const unsigned idx = f.data[1] | (unsigned{f.data[2]} << 8);
    char b[64];
    const unsigned ccs = f.data[0] >> 5;
    if (ccs == 2) {
      std::snprintf(b, sizeof b, "upload   0x%04X:%02X", idx, unsigned{f.data[3]});
    } else if (ccs == 1 && (f.data[0] & 0x03) == 0x03) {
      const unsigned n = 4u - ((f.data[0] >> 2) & 3u);
      std::uint32_t v = 0;
      for (unsigned i = 0; i < n; ++i) v |= std::uint32_t{f.data[4 + i]} << (8 * i);
      std::snprintf(b, sizeof b, "download 0x%04X:%02X = 0x%0*X", idx, unsigned{f.data[3]}, static_cast<int>(2 * n),
                    static_cast<unsigned>(v));
    } else {
      std::snprintf(b, sizeof b, "other    0x%02X", unsigned{f.data[0]});
    }
    out.emplace_back(b);
  }
  return out;
}

// The listing between "<!-- boot-listing NAME -->" and "<!-- /boot-listing NAME -->" in
// docs/drives.md: the request part of each line (what follows is the reason, after two spaces).
std::vector<std::string> documented(const std::string& name) {
  std::ifstream in(source("docs/drives.md"));
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const std::string open = "<!-- boot-listing " + name + " -->";
  const std::string close = "<!-- /boot-listing " + name + " -->";
  const auto a = text.find(open);
  const auto b = text.find(close);
  std::vector<std::string> out;
  if (a == std::string::npos || b == std::string::npos || b < a) return out;
  std::istringstream lines(text.substr(a + open.size(), b - a - open.size()));
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.starts_with("upload ") && !line.starts_with("download ")) continue;
    // "download 0x6071:00 = 0x0000   why": the request is the first 4 tokens, an upload's 2.
    std::istringstream t(line);
    std::string kind, obj, eq, value;
    t >> kind >> obj;
    if (kind == "download") {
      t >> eq >> value;
      out.push_back("download " + obj + " = " + value);
    } else {
      out.push_back("upload   " + obj);
    }
  }
  return out;
}

std::string joined(const std::vector<std::string>& v) {
  std::string o;
  for (const auto& s : v) o += s + "\n";
  return o;
}

// The process data of one CST axis on these drives: RPDO1 controlword + target torque, TPDO1
// statusword + torque actual value (where a real set-up maps its sensor object) + position.
BootConfig cst_config(std::uint8_t node) {
  BootConfig c = BootConfig::default_cst(node);
  c.pdos[1].mapping = PdoMapping{};
  c.pdos[1].mapping.add(0x6041, 0, 16);
  c.pdos[1].mapping.add(0x6077, 0, 16);
  c.pdos[1].mapping.add(0x6064, 0, 32);
  c.cycle_period_us = 1000;
  c.heartbeat_producer_ms = 100;
  c.master_node_id = 127;
  c.heartbeat_consumer_ms = 300;
  c.abort_connection_option = 3;
  c.max_torque_permille = 2800;
  return c;
}

void expect_boot_matches_listing(EdsDrive& d, const BootConfig& cfg, const std::string& listing) {
  EdsBusIo io(d);
  const BootResult r = run_boot_non_rt(io, cfg);
  ASSERT_TRUE(r.ok) << r.message(cfg.node_id) << "\n" << joined(r.log);
  const auto sent = sdo_requests(io.sent, cfg.node_id);
  const auto doc = documented(listing);
  ASSERT_FALSE(doc.empty()) << "no listing '" << listing << "' in docs/drives.md; the boot sends:\n" << joined(sent);
  EXPECT_EQ(sent, doc) << "the boot sends:\n" << joined(sent) << "docs/drives.md shows:\n" << joined(doc);
}

}  // namespace

TEST(BootDrives, an_epos4_boots_from_its_eds_and_its_sdo_traffic_is_the_documented_listing) {
  const std::string eds_path = source("tests/data/eds/epos4_cst.eds");
  EdsDrive d(eds_path, 1);
  // The EDS gives 0x1000 no value; the drive reads 0x00020192.
  d.od.find(0x1000, 0)->raw = d.od.find(0x1000, 0)->default_raw = 0x00020192;
  BootConfig cfg = cst_config(1);
  cfg.expected_device_type = 0x00020192;
  // 0x6076 defaults to 0: the configuration sets it.
  cfg.sdo_writes.push_back({0x6076, 0, {0xB8, 0x88, 0x00, 0x00}, 35000, "axes[0].sdo[0] (epos4.yaml:40)"});
  apply_eds_facts(cfg, parse_eds_file(eds_path), "epos4_cst.eds");
  expect_boot_matches_listing(d, cfg, "epos4");
  // What the boot left in the drive: bit 30 of the TPDO COB-ID kept, inhibit time 0, rated torque set.
  EXPECT_EQ(d.od.find(0x1800, 1)->raw, 0x40000181u);
  EXPECT_EQ(d.od.find(0x1800, 3)->raw, 0u);
  EXPECT_EQ(d.od.find(0x6076, 0)->raw, 35000u);
  EXPECT_EQ(d.od.find(0x60C2, 1)->raw, 1u);
}

TEST(BootDrives, a_c5e_boots_from_its_eds_and_its_sdo_traffic_is_the_documented_listing) {
  const std::string eds_path = source("tests/data/eds/c5e_cst.eds");
  EdsDrive d(eds_path, 1);
  BootConfig cfg = cst_config(1);
  apply_eds_facts(cfg, parse_eds_file(eds_path), "c5e_cst.eds");
  expect_boot_matches_listing(d, cfg, "c5e");
  EXPECT_EQ(d.od.find(0x6072, 0)->raw, 2800u);  // raised from the drive's 100 per mille
  EXPECT_EQ(d.od.find(0x1800, 3)->raw, 0u);     // inhibit time 0 (default 10 ms)
  EXPECT_EQ(d.od.find(0x1006, 0)->raw, 1000u);
}

}  // namespace hdtorque::canopen
