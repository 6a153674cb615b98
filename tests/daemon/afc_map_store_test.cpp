// The AFC warm-start map file (afc_map_store.h, docs/afc-map.md): a round trip keeps what the map
// is valid for and its entries; a wrong version, a file cut short anywhere and a corrupt one are one
// located error each, never a crash; every difference of identity, design, gear, harmonics and bins
// is named; the file's entries land in the table's bins.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "daemon/config/afc_map_store.h"
#include "tests/support/text_util.h"

using namespace hdtorque;
using namespace hdtorque::daemon;
namespace fs = std::filesystem;

namespace {

struct Dir {
  fs::path p = fs::temp_directory_path() / ("hdt-afcmap-" + std::to_string(::getpid()));
  Dir() { fs::create_directories(p); }
  ~Dir() { fs::remove_all(p); }
  std::string file(const std::string& n) const { return (p / n).string(); }
};

control::AfcMapConfig test_config() {
  control::AfcMapConfig c;
  c.enabled = true;
  c.speed_edges_rps = {2.0, 8.0};
  c.load_edges_nm = {0.0};
  return c;
}

AfcMapValidity validity(const control::AfcMap& m) {
  return afc_map_validity(m, ActuatorIdentity{0x0000ABCD, 0x48440402, 0x00010000, 7}, "0123456789abcdef", 1e-3, 50.0);
}

// A map with two valid entries (and one that is not converged yet).
struct Filled : control::AfcMap {
  Filled();
};
Filled::Filled() : control::AfcMap(test_config(), {2, 4}, 1e-3) {
  control::AfcMap& m = *this;
  auto& e = m.entries_non_rt();
  e[m.index(1, 1, 0)] = {0.25, -0.125, 12.5, true};
  e[m.index(2, 0, 1)] = {-0.0625, 0.03125, 3.0, true};
  e[m.index(0, 0, 0)] = {1.0, 1.0, 0.5, false};
}

}  // namespace

TEST(AfcMapStore, a_round_trip_keeps_validity_and_the_valid_entries_in_their_bins) {
  Dir d;
  const Filled m;
  const auto entries = afc_map_file_entries(m, m.entries_non_rt());
  ASSERT_EQ(entries.size(), 2u);
  const std::string path = d.file("i.axis0.afcmap");
  ASSERT_EQ(write_afc_map_non_rt(path, "axis0", validity(m), entries), "");
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const AfcMapFile f = read_afc_map_non_rt(path);
  ASSERT_TRUE(f.found);
  ASSERT_EQ(f.error, "");
  EXPECT_EQ(afc_map_mismatch(f.validity, validity(m)), "");
  EXPECT_EQ(f.validity.identity.serial, 7u);
  EXPECT_EQ(f.validity.orders, (std::vector<int>{2, 4}));
  control::AfcMap back(test_config(), {2, 4}, 1e-3);
  back.entries_non_rt()[0].valid = true;  // cleared by the load
  EXPECT_EQ(load_afc_map_entries_non_rt(f, back), 2u);
  const auto& e = back.entries_non_rt();
  EXPECT_EQ(e[back.index(1, 1, 0)].a_nm, 0.25);
  EXPECT_EQ(e[back.index(1, 1, 0)].b_nm, -0.125);
  EXPECT_EQ(e[back.index(1, 1, 0)].revolutions, 12.5);
  EXPECT_TRUE(e[back.index(2, 0, 1)].valid);
  EXPECT_EQ(e[back.index(2, 0, 1)].a_nm, -0.0625);
  EXPECT_FALSE(e[0].valid);
  std::size_t valid = 0;
  for (const auto& x : e) valid += x.valid ? 1 : 0;
  EXPECT_EQ(valid, 2u);
  EXPECT_EQ(afc_map_file_path("/var/lib/hdtorque", "hdtorque", "joint1"), "/var/lib/hdtorque/hdtorque.joint1.afcmap");
}

TEST(AfcMapStore, a_wrong_version_or_format_is_an_error_naming_it) {
  Dir d;
  const Filled m;
  const std::string path = d.file("m.afcmap");
  ASSERT_EQ(write_afc_map_non_rt(path, "axis0", validity(m), afc_map_file_entries(m, m.entries_non_rt())), "");
  std::string text = hdtorque::test::slurp(path);
  std::string v2 = text;
  hdtorque::test::replace_all(v2, "version: 1", "version: 2");
  ASSERT_TRUE(hdtorque::test::write_file(path, v2));
  AfcMapFile f = read_afc_map_non_rt(path);
  EXPECT_NE(f.error.find("version 2 is not supported"), std::string::npos) << f.error;
  EXPECT_NE(f.error.find(path + ":"), std::string::npos) << f.error;
  EXPECT_TRUE(f.entries.empty());
  std::string other = text;
  hdtorque::test::replace_all(other, "format: hdtorque-afc-map", "format: something-else");
  ASSERT_TRUE(hdtorque::test::write_file(path, other));
  f = read_afc_map_non_rt(path);
  EXPECT_NE(f.error.find("format"), std::string::npos) << f.error;
  EXPECT_FALSE(read_afc_map_non_rt(d.file("absent.afcmap")).found);
}

TEST(AfcMapStore, a_file_cut_short_anywhere_or_corrupt_is_one_error_never_a_crash_or_a_partial_map) {
  Dir d;
  const Filled m;
  const std::string path = d.file("m.afcmap");
  ASSERT_EQ(write_afc_map_non_rt(path, "axis0", validity(m), afc_map_file_entries(m, m.entries_non_rt())), "");
  const std::string text = hdtorque::test::slurp(path);
  for (std::size_t n = 0; n + 1 < text.size(); ++n) {
    ASSERT_TRUE(hdtorque::test::write_file(path, text.substr(0, n)));
    const AfcMapFile f = read_afc_map_non_rt(path);
    // Cut after the last entry's line break the file is whole; anywhere before, an error.
    EXPECT_FALSE(f.error.empty()) << "cut at " << n << " of " << text.size() << " accepted";
    EXPECT_TRUE(f.entries.empty()) << "cut at " << n;
  }
  for (const std::string& bad : {std::string("\x01\x02\xff garbage: [\n"), std::string("- a\n- b\n"),
                                 std::string("format: hdtorque-afc-map\nversion: 1\n")}) {
    ASSERT_TRUE(hdtorque::test::write_file(path, bad));
    const AfcMapFile f = read_afc_map_non_rt(path);
    EXPECT_FALSE(f.error.empty()) << bad;
  }
  std::string nan = text;
  hdtorque::test::replace_all(nan, "a_nm: 0.25", "a_nm: .nan");
  ASSERT_TRUE(hdtorque::test::write_file(path, nan));
  EXPECT_NE(read_afc_map_non_rt(path).error.find("a_nm"), std::string::npos);
}

TEST(AfcMapStore, each_difference_of_what_the_map_is_valid_for_is_named) {
  const Filled m;
  const AfcMapValidity ok = validity(m);
  auto differs = [&](void (*change)(AfcMapValidity&), const std::string& words) {
    AfcMapValidity v = ok;
    change(v);
    const std::string why = afc_map_mismatch(v, ok);
    EXPECT_NE(why.find(words), std::string::npos) << "'" << why << "' lacks '" << words << "'";
  };
  differs([](AfcMapValidity& v) { v.identity.serial = 8; }, "actuator identity (0x1018) differs");
  differs([](AfcMapValidity& v) { v.identity.product_code = 1; }, "actuator identity");
  differs([](AfcMapValidity& v) { v.design_hash = "ffffffffffffffff"; }, "plant model or controller design differs");
  differs([](AfcMapValidity& v) { v.period_s = 5e-4; }, "cycle period differs");
  differs([](AfcMapValidity& v) { v.gear_ratio = 100.0; }, "gear ratio differs");
  differs([](AfcMapValidity& v) { v.orders = {2}; }, "harmonics differ");
  differs([](AfcMapValidity& v) { v.speed_edges_rps = {2.0, 9.0}; }, "speed bins differ");
  differs([](AfcMapValidity& v) { v.load_edges_nm = {}; }, "load bins differ");
}
