#include "daemon/config/afc_map_store.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "common/config_node.h"
#include "daemon/config/state_file.h"

namespace hdtorque::daemon {

namespace {

std::string hex32(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08X", v);
  return b;
}

std::string number(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string list(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number(v[i]);
  return s + "]";
}

bool same(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max({1.0, std::abs(a), std::abs(b)}); }

bool same(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!same(a[i], b[i])) return false;
  return true;
}

std::string ints(const std::vector<int>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

}  // namespace

std::string to_string(const ActuatorIdentity& id) {
  return "vendor " + hex32(id.vendor_id) + ", product " + hex32(id.product_code) + ", revision " +
         hex32(id.revision) + ", serial " + hex32(id.serial);
}

std::string afc_map_file_path(const std::string& state_dir, const std::string& instance, const std::string& axis) {
  return (std::filesystem::path(state_dir) / (instance + "." + axis + ".afcmap")).string();
}

std::string design_hash_non_rt(const control::TorqueController& ctl) {
  std::uint64_t h = 1469598103934665603ull;
  const auto feed = [&](const std::string& s) {
    for (char c : s) {
      h ^= static_cast<std::uint8_t>(c);
      h *= 1099511628211ull;
    }
  };
  const auto num = [&](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.9g;", v);
    feed(b);
  };
  num(ctl.config().period_s);
  num(ctl.config().loop_delay_cycles);
  for (const control::SosCascade* c : {&ctl.model(), &ctl.imc_controller(), &ctl.dob_inverse(), &ctl.dob_filter()}) {
    feed("|" + std::to_string(c->count) + ":");
    for (std::size_t i = 0; i < c->count; ++i) {
      const control::Biquad& q = c->sections[i];
      for (double v : {q.b0, q.b1, q.b2, q.a1, q.a2}) num(v);
    }
  }
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

AfcMapValidity afc_map_validity(const control::AfcMap& map, const ActuatorIdentity& id, const std::string& design_hash,
                                double period_s, double gear_ratio) {
  AfcMapValidity v;
  v.identity = id;
  v.design_hash = design_hash;
  v.period_s = period_s;
  v.gear_ratio = gear_ratio;
  for (std::size_t i = 0; i < map.harmonic_count(); ++i) v.orders.push_back(map.order(i));
  v.speed_edges_rps.assign(map.config().speed_edges_rps.begin(),
                           map.config().speed_edges_rps.begin() + static_cast<std::ptrdiff_t>(map.speed_bins() - 1));
  v.load_edges_nm.assign(map.config().load_edges_nm.begin(),
                         map.config().load_edges_nm.begin() + static_cast<std::ptrdiff_t>(map.load_bins() - 1));
  return v;
}

std::vector<AfcMapFileEntry> afc_map_file_entries(const control::AfcMap& map,
                                                  const std::vector<control::AfcMapEntry>& entries) {
  std::vector<AfcMapFileEntry> out;
  if (entries.size() != map.entry_count()) return out;
  for (std::size_t s = 0; s < map.speed_bins(); ++s)
    for (std::size_t l = 0; l < map.load_bins(); ++l)
      for (std::size_t h = 0; h < map.harmonic_count(); ++h) {
        const control::AfcMapEntry& e = entries[map.index(s, l, h)];
        if (!e.valid || !std::isfinite(e.a_nm) || !std::isfinite(e.b_nm)) continue;
        out.push_back({static_cast<int>(s), static_cast<int>(l), map.order(h), e.a_nm, e.b_nm, e.revolutions});
      }
  return out;
}

std::string write_afc_map_non_rt(const std::string& path, const std::string& axis, const AfcMapValidity& v,
                                 const std::vector<AfcMapFileEntry>& entries) {
  std::string t = "# hdtorque AFC warm-start map of axis " + axis + " (docs/afc-map.md), written by hdtorqued\n";
  t += std::string("format: ") + kAfcMapFormat + "\n";
  t += "version: " + std::to_string(kAfcMapVersion) + "\n";
  t += "identity: {vendor_id: " + std::to_string(v.identity.vendor_id) + ", product_code: " +
       std::to_string(v.identity.product_code) + ", revision: " + std::to_string(v.identity.revision) +
       ", serial: " + std::to_string(v.identity.serial) + "}   # 0x1018: " + to_string(v.identity) + "\n";
  t += "design_hash: \"" + v.design_hash + "\"\n";
  t += "period_s: " + number(v.period_s) + "\n";
  t += "gear_ratio: " + number(v.gear_ratio) + "\n";
  t += "harmonics: " + ints(v.orders) + "\n";
  t += "speed_edges_rps: " + list(v.speed_edges_rps) + "\n";
  t += "load_edges_nm: " + list(v.load_edges_nm) + "\n";
  t += "entry_count: " + std::to_string(entries.size()) + "   # a file cut short has fewer\n";
  t += entries.empty() ? "entries: []\n" : "entries:\n";
  for (const AfcMapFileEntry& e : entries)
    t += "  - {speed_bin: " + std::to_string(e.speed_bin) + ", load_bin: " + std::to_string(e.load_bin) +
         ", order: " + std::to_string(e.order) + ", a_nm: " + number(e.a_nm) + ", b_nm: " + number(e.b_nm) +
         ", revolutions: " + number(e.revolutions) + "}\n";

  return write_state_file_non_rt(path, t, "AFC map file");
}

AfcMapFile read_afc_map_non_rt(const std::string& path) {
  AfcMapFile f;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return f;
  f.found = true;
  try {
    ConfigNode n = ConfigNode::load_file(path);
    if (!n.is_map()) n.fail(std::string("not an AFC map (expected a YAML map of format ") + kAfcMapFormat + ")");
    const std::string format = n.get<std::string>("format");
    if (format != kAfcMapFormat) n.fail("format", "'" + format + "' is not " + kAfcMapFormat);
    const std::int64_t version = n.get_int_in_range("version", 0, 1000000);
    if (version != kAfcMapVersion)
      n.fail("version", "version " + std::to_string(version) + " is not supported (this build reads version " +
                            std::to_string(kAfcMapVersion) + ")");
    AfcMapValidity& v = f.validity;
    {
      ConfigNode id = n.child("identity");
      v.identity.vendor_id = static_cast<std::uint32_t>(id.get_int_in_range("vendor_id", 0, 0xFFFFFFFFll));
      v.identity.product_code = static_cast<std::uint32_t>(id.get_int_in_range("product_code", 0, 0xFFFFFFFFll));
      v.identity.revision = static_cast<std::uint32_t>(id.get_int_in_range("revision", 0, 0xFFFFFFFFll));
      v.identity.serial = static_cast<std::uint32_t>(id.get_int_in_range("serial", 0, 0xFFFFFFFFll));
      id.finish();
    }
    v.design_hash = n.get<std::string>("design_hash");
    v.period_s = n.get_in_range("period_s", 1e-6, 1.0);
    v.gear_ratio = n.get_in_range("gear_ratio", 1e-6, 1e6);
    for (double o : n.get_doubles("harmonics")) {
      if (!(o >= 1.0 && o <= 64.0) || o != std::floor(o)) n.fail("harmonics", "harmonic " + number(o) + " is not an integer 1..64");
      v.orders.push_back(static_cast<int>(o));
    }
    if (v.orders.empty() || v.orders.size() > control::AfcMap::kMaxHarmonics)
      n.fail("harmonics", "1 to " + std::to_string(control::AfcMap::kMaxHarmonics) + " harmonics expected");
    v.speed_edges_rps = n.get_doubles("speed_edges_rps");
    v.load_edges_nm = n.get_doubles("load_edges_nm");
    if (v.speed_edges_rps.size() >= control::AfcMap::kMaxSpeedBins)
      n.fail("speed_edges_rps", "too many edges");
    if (v.load_edges_nm.size() >= control::AfcMap::kMaxLoadBins) n.fail("load_edges_nm", "too many edges");
    const auto n_speed = static_cast<std::int64_t>(v.speed_edges_rps.size());
    const auto n_load = static_cast<std::int64_t>(v.load_edges_nm.size());
    for (ConfigNode& e : n.elements("entries")) {
      AfcMapFileEntry x;
      x.speed_bin = static_cast<int>(e.get_int_in_range("speed_bin", 0, n_speed));
      x.load_bin = static_cast<int>(e.get_int_in_range("load_bin", 0, n_load));
      x.order = static_cast<int>(e.get_int_in_range("order", 1, 64));
      bool known = false;
      for (int o : v.orders) known = known || o == x.order;
      if (!known) e.fail("order", "harmonic " + std::to_string(x.order) + " is not in harmonics " + ints(v.orders));
      x.a_nm = e.get_in_range("a_nm", -1e4, 1e4);
      x.b_nm = e.get_in_range("b_nm", -1e4, 1e4);
      x.revolutions = e.get_in_range("revolutions", 0.0, 1e12);
      e.finish();
      f.entries.push_back(x);
    }
    const std::int64_t count = n.get_int_in_range("entry_count", 0, 1000000);
    if (static_cast<std::size_t>(count) != f.entries.size())
      n.fail("entries", std::to_string(f.entries.size()) + " entries, entry_count says " + std::to_string(count) +
                            " (file cut short?)");
    n.finish();
  } catch (const ConfigError& e) {
    f.error = e.what();
    f.entries.clear();
  }
  return f;
}

std::string afc_map_mismatch(const AfcMapValidity& file, const AfcMapValidity& expected) {
  if (!(file.identity == expected.identity))
    return "actuator identity (0x1018) differs: map " + to_string(file.identity) + ", drive " + to_string(expected.identity);
  if (file.design_hash != expected.design_hash)
    return "plant model or controller design differs: map design hash " + file.design_hash + ", running " +
           expected.design_hash;
  if (!same(file.period_s, expected.period_s))
    return "cycle period differs: map " + number(file.period_s) + " s, running " + number(expected.period_s) + " s";
  if (!same(file.gear_ratio, expected.gear_ratio))
    return "gear ratio differs: map " + number(file.gear_ratio) + ", running " + number(expected.gear_ratio);
  if (file.orders != expected.orders)
    return "harmonics differ: map " + ints(file.orders) + ", running " + ints(expected.orders);
  if (!same(file.speed_edges_rps, expected.speed_edges_rps))
    return "speed bins differ: map " + list(file.speed_edges_rps) + " rps, running " + list(expected.speed_edges_rps) +
           " rps";
  if (!same(file.load_edges_nm, expected.load_edges_nm))
    return "load bins differ: map " + list(file.load_edges_nm) + " Nm, running " + list(expected.load_edges_nm) + " Nm";
  return "";
}

std::size_t load_afc_map_entries_non_rt(const AfcMapFile& f, control::AfcMap& map) {
  auto& entries = map.entries_non_rt();
  for (auto& e : entries) e = control::AfcMapEntry{};
  std::size_t n = 0;
  for (const AfcMapFileEntry& x : f.entries) {
    if (x.speed_bin < 0 || static_cast<std::size_t>(x.speed_bin) >= map.speed_bins() || x.load_bin < 0 ||
        static_cast<std::size_t>(x.load_bin) >= map.load_bins())
      continue;
    for (std::size_t h = 0; h < map.harmonic_count(); ++h) {
      if (map.order(h) != x.order) continue;
      control::AfcMapEntry& e =
          entries[map.index(static_cast<std::size_t>(x.speed_bin), static_cast<std::size_t>(x.load_bin), h)];
      e.a_nm = x.a_nm;
      e.b_nm = x.b_nm;
      e.revolutions = x.revolutions;
      e.valid = true;
      ++n;
    }
  }
  return n;
}

}  // namespace hdtorque::daemon
