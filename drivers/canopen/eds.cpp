#include "drivers/canopen/eds.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace hdtorque::canopen {

namespace {

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool parse_hex(const std::string& s, std::uint32_t& out) {
  if (s.empty() || s.size() > 8) return false;
  std::uint32_t v = 0;
  for (char c : s) {
    int d = -1;
    if (c >= '0' && c <= '9') d = c - '0';
    else if (c >= 'a' && c <= 'f') d = c - 'a' + 10;
    else if (c >= 'A' && c <= 'F') d = c - 'A' + 10;
    if (d < 0) return false;
    v = v * 16 + static_cast<std::uint32_t>(d);
  }
  out = v;
  return true;
}

std::string where(const std::string& file, int line, const std::string& section) {
  return file + ":" + std::to_string(line) + ": [" + section + "]";
}

std::string hex4(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof b, "%04X", v);
  return b;
}

}  // namespace

std::optional<std::int64_t> parse_eds_number(const std::string& text, std::uint8_t node_id) {
  std::string t = lower(trim(text));
  std::int64_t base = 0;
  const std::string nid = "$nodeid";
  if (t.rfind(nid, 0) == 0) {
    base = node_id;
    t = trim(t.substr(nid.size()));
    if (t.empty()) return base;
    if (t[0] != '+') return std::nullopt;
    t = trim(t.substr(1));
  }
  if (t.empty()) return std::nullopt;
  bool neg = false;
  if (t[0] == '-') {
    neg = true;
    t = t.substr(1);
  }
  if (t.empty()) return std::nullopt;
  std::int64_t v = 0;
  try {
    std::size_t used = 0;
    if (t.size() > 2 && t[0] == '0' && t[1] == 'x') {
      v = static_cast<std::int64_t>(std::stoull(t.substr(2), &used, 16));
      if (used != t.size() - 2) return std::nullopt;
    } else if (t.size() > 1 && t[0] == '0') {
      v = static_cast<std::int64_t>(std::stoull(t.substr(1), &used, 8));
      if (used != t.size() - 1) return std::nullopt;
    } else {
      v = static_cast<std::int64_t>(std::stoull(t, &used, 10));
      if (used != t.size()) return std::nullopt;
    }
  } catch (const std::exception&) {
    return std::nullopt;
  }
  return base + (neg ? -v : v);
}

const EdsObject* EdsFile::find(std::uint16_t index, std::uint8_t sub) const {
  for (const auto& o : objects) {
    if (o.index == index && o.subindex == sub && (o.is_sub || o.object_type == 0x7)) return &o;
  }
  return nullptr;
}

EdsFile parse_eds_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw EdsError(path + ":0: cannot open EDS file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_eds_string(ss.str(), path);
}

EdsFile parse_eds_string(const std::string& text, const std::string& name) {
  EdsFile eds;
  eds.path = name;
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  std::string section;
  int section_line = 0;
  // Collected per object section before conversion.
  struct Raw {
    std::string section;
    int line;
    std::map<std::string, std::pair<std::string, int>> kv;
  };
  std::vector<Raw> raws;
  Raw* cur = nullptr;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string t = trim(line);
    if (t.empty() || t[0] == ';' || t[0] == '#') continue;
    if (t[0] == '[') {
      if (t.back() != ']') throw EdsError(name + ":" + std::to_string(lineno) + ": section header without ']'");
      section = trim(t.substr(1, t.size() - 2));
      section_line = lineno;
      eds.sections[section];
      raws.push_back(Raw{section, section_line, {}});
      cur = &raws.back();
      continue;
    }
    const auto eq = t.find('=');
    if (eq == std::string::npos) {
      throw EdsError(name + ":" + std::to_string(lineno) + ": [" + section + "]: line is not 'key=value'");
    }
    if (cur == nullptr) throw EdsError(name + ":" + std::to_string(lineno) + ": key outside of any section");
    const std::string key = lower(trim(t.substr(0, eq)));
    const std::string value = trim(t.substr(eq + 1));
    eds.sections[section][key] = value;
    cur->kv[key] = {value, lineno};
  }

  for (const Raw& r : raws) {
    const std::string ls = lower(r.section);
    if (ls == "mandatoryobjects" || ls == "optionalobjects" || ls == "manufacturerobjects") {
      for (const auto& [k, v] : r.kv) {
        if (k == "supportedobjects") continue;
        const auto n = parse_eds_number(v.first);
        if (!n || *n < 0 || *n > 0xFFFF) {
          throw EdsError(name + ":" + std::to_string(v.second) + ": [" + r.section + "] " + k + ": not an object index");
        }
        eds.listed_objects.push_back(static_cast<std::uint16_t>(*n));
      }
      continue;
    }
    // Object sections: XXXX or XXXXsubN (hex).
    std::uint32_t idx = 0, sub = 0;
    bool is_sub = false;
    if (r.section.size() == 4 && parse_hex(r.section, idx)) {
    } else if (r.section.size() > 7 && ls.substr(4, 3) == "sub" && parse_hex(r.section.substr(0, 4), idx) &&
               parse_hex(r.section.substr(7), sub) && sub <= 0xFF) {
      is_sub = true;
    } else {
      continue;  // FileInfo, DeviceInfo, Comments, DummyUsage, ...
    }
    EdsObject o;
    o.index = static_cast<std::uint16_t>(idx);
    o.subindex = static_cast<std::uint8_t>(sub);
    o.is_sub = is_sub;
    o.line = r.line;
    const auto get = [&](const char* k) -> const std::pair<std::string, int>* {
      auto it = r.kv.find(k);
      return it == r.kv.end() ? nullptr : &it->second;
    };
    const auto num = [&](const char* k, std::int64_t lo, std::int64_t hi) -> std::optional<std::int64_t> {
      const auto* p = get(k);
      if (p == nullptr) return std::nullopt;
      const auto n = parse_eds_number(p->first);
      if (!n || *n < lo || *n > hi) {
        throw EdsError(name + ":" + std::to_string(p->second) + ": [" + r.section + "] " + k + ": '" + p->first +
                       "' is not a number in " + std::to_string(lo) + ".." + std::to_string(hi));
      }
      return n;
    };
    if (const auto* p = get("parametername")) o.name = p->first;
    else throw EdsError(where(name, r.line, r.section) + ": ParameterName missing");
    o.object_type = static_cast<std::uint8_t>(num("objecttype", 0, 0xFF).value_or(0x7));
    o.data_type = static_cast<std::uint16_t>(num("datatype", 0, 0xFFFF).value_or(0));
    if (const auto* p = get("accesstype")) o.access = lower(p->first);
    if (const auto* p = get("defaultvalue")) o.default_value = p->first;
    o.pdo_mapping = num("pdomapping", 0, 1).value_or(0) == 1;
    if (const auto* p = get("lowlimit")) o.low_limit = p->first;
    if (const auto* p = get("highlimit")) o.high_limit = p->first;
    o.sub_number = static_cast<std::uint8_t>(num("subnumber", 0, 0xFF).value_or(0));
    if (o.object_type == 0x7 || is_sub) {
      if (o.data_type == 0) throw EdsError(where(name, r.line, r.section) + ": DataType missing");
      static const char* kAccess[] = {"ro", "wo", "rw", "rwr", "rww", "const"};
      if (std::find(std::begin(kAccess), std::end(kAccess), o.access) == std::end(kAccess)) {
        throw EdsError(where(name, r.line, r.section) + ": AccessType '" + o.access + "' is not one of ro, wo, rw, rwr, rww, const");
      }
    }
    eds.objects.push_back(std::move(o));
  }
  return eds;
}

std::vector<std::string> check_against_eds(const ObjectDictionary& od, const EdsFile& eds, std::uint8_t node_id) {
  std::vector<std::string> problems;
  const auto label = [&](const EdsObject* o, std::uint16_t index, std::uint8_t sub, const std::string& nm) {
    std::string s = eds.path + ":" + std::to_string(o != nullptr ? o->line : 0) + ": [" + hex4(index);
    if (o == nullptr || o->is_sub) s += "sub" + std::to_string(sub);
    return s + "] '" + nm + "'";
  };
  for (const auto& [k, e] : od.entries()) {
    const EdsObject* o = eds.find(e.index, e.subindex);
    if (o == nullptr && e.subindex == 0) {
      // A VAR written as [XXXX] has subindex 0; also accept [XXXXsub0].
      o = eds.find(e.index, 0);
    }
    if (o == nullptr) {
      problems.push_back(label(nullptr, e.index, e.subindex, e.name) + ": in code, missing from the EDS");
      continue;
    }
    const std::string where_ = label(o, e.index, e.subindex, o->name);
    if (o->data_type != static_cast<std::uint16_t>(e.type)) {
      char b[128];
      std::snprintf(b, sizeof b, ": data type: EDS 0x%04X, code %s (0x%04X)", static_cast<unsigned>(o->data_type),
                    data_type_name(e.type), static_cast<unsigned>(e.type));
      problems.push_back(where_ + b);
    }
    if (o->access != access_name(e.access)) {
      // rw/rww/rwr differ only in PDO direction; accept them as the same access right.
      const bool both_rw = (o->access.rfind("rw", 0) == 0) && (std::string(access_name(e.access)).rfind("rw", 0) == 0);
      const bool ro_const = (o->access == "ro" || o->access == "const") &&
                            (e.access == Access::ReadOnly || e.access == Access::Const);
      if (!both_rw && !ro_const) {
        problems.push_back(where_ + ": access: EDS " + o->access + ", code " + access_name(e.access));
      }
    }
    if (o->pdo_mapping != e.pdo_mappable) {
      problems.push_back(where_ + ": PDOMapping: EDS " + (o->pdo_mapping ? "1" : "0") + ", code " +
                         (e.pdo_mappable ? "1" : "0"));
    }
    if (data_type_size(e.type) != 0 && !o->default_value.empty()) {
      const auto n = parse_eds_number(o->default_value, node_id);
      if (n) {
        const std::size_t bytes = data_type_size(e.type);
        const std::uint64_t mask = bytes >= 8 ? ~std::uint64_t{0} : (std::uint64_t{1} << (8 * bytes)) - 1;
        if ((static_cast<std::uint64_t>(*n) & mask) != (e.default_raw & mask)) {
          problems.push_back(where_ + ": default: EDS " + o->default_value + ", code " + std::to_string(e.default_raw));
        }
      }
    }
  }
  for (const EdsObject& o : eds.objects) {
    if (!(o.is_sub || o.object_type == 0x7)) continue;
    if (od.find(o.index, o.subindex) == nullptr) {
      problems.push_back(label(&o, o.index, o.subindex, o.name) + ": in the EDS, missing from the code");
    }
  }
  if (!eds.listed_objects.empty()) {
    std::vector<std::uint16_t> seen;
    for (const auto& [k, e] : od.entries()) {
      if (std::find(seen.begin(), seen.end(), e.index) != seen.end()) continue;
      seen.push_back(e.index);
      if (std::find(eds.listed_objects.begin(), eds.listed_objects.end(), e.index) == eds.listed_objects.end()) {
        problems.push_back(eds.path + ":0: [" + hex4(e.index) + "]: not listed in Mandatory/Optional/ManufacturerObjects");
      }
    }
  }
  return problems;
}

}  // namespace hdtorque::canopen
