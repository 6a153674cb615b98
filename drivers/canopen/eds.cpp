#include "drivers/canopen/eds.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <iterator>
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

namespace {

// One number without $NODEID: decimal, 0x hex, octal (leading 0), optionally negative.
std::optional<std::int64_t> parse_plain_number(std::string t) {
  t = trim(t);
  if (t.empty()) return std::nullopt;
  bool neg = false;
  if (t[0] == '-' || t[0] == '+') {
    neg = t[0] == '-';
    t = trim(t.substr(1));
  }
  if (t.empty()) return std::nullopt;
  if (!std::isxdigit(static_cast<unsigned char>(t[0]))) return std::nullopt;  // stoull skips blanks and signs
  std::uint64_t v = 0;
  try {
    std::size_t used = 0;
    if (t.size() > 2 && t[0] == '0' && t[1] == 'x') {
      if (!std::isxdigit(static_cast<unsigned char>(t[2]))) return std::nullopt;
      v = std::stoull(t.substr(2), &used, 16);
      if (used != t.size() - 2) return std::nullopt;
    } else if (t.size() > 1 && t[0] == '0') {
      v = std::stoull(t.substr(1), &used, 8);
      if (used != t.size() - 1) return std::nullopt;
    } else {
      v = std::stoull(t, &used, 10);
      if (used != t.size()) return std::nullopt;
    }
  } catch (const std::exception&) {
    return std::nullopt;
  }
  const auto s = static_cast<std::int64_t>(v);
  return neg ? static_cast<std::int64_t>(0 - v) : s;
}

}  // namespace

std::optional<std::int64_t> parse_eds_number(const std::string& text, std::uint8_t node_id) {
  std::string t = lower(trim(text));
  const std::string nid = "$nodeid";
  const auto at = t.find(nid);
  if (at == std::string::npos) return parse_plain_number(t);
  if (t.find(nid, at + nid.size()) != std::string::npos) return std::nullopt;
  // "$NODEID", "$NODEID+N", "$NODEID + N", "N+$NODEID".
  std::string before = trim(t.substr(0, at));
  std::string after = trim(t.substr(at + nid.size()));
  std::string rest;
  if (!before.empty() && !after.empty()) return std::nullopt;
  if (!before.empty()) {
    if (before.back() != '+') return std::nullopt;
    rest = trim(before.substr(0, before.size() - 1));
  } else if (!after.empty()) {
    if (after[0] != '+') return std::nullopt;
    rest = trim(after.substr(1));
  } else {
    return node_id;
  }
  if (rest.empty() || rest[0] == '+' || rest[0] == '-') return std::nullopt;
  const auto v = parse_plain_number(rest);
  if (!v) return std::nullopt;
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(*v) + node_id);
}

std::size_t eds_data_type_size(std::uint16_t t) {
  switch (t) {
    case 0x0001: case 0x0002: case 0x0005: return 1;              // BOOLEAN, INTEGER8, UNSIGNED8
    case 0x0003: case 0x0006: return 2;                           // INTEGER16, UNSIGNED16
    case 0x0010: case 0x0016: return 3;                           // INTEGER24, UNSIGNED24
    case 0x0004: case 0x0007: case 0x0008: return 4;              // INTEGER32, UNSIGNED32, REAL32
    case 0x0012: case 0x0018: return 5;                           // INTEGER40, UNSIGNED40
    case 0x000C: case 0x000D: case 0x0013: case 0x0019: return 6; // TIME_OF_DAY, TIME_DIFFERENCE, 48 bit
    case 0x0014: case 0x001A: return 7;                           // INTEGER56, UNSIGNED56
    case 0x0011: case 0x0015: case 0x001B: return 8;              // REAL64, INTEGER64, UNSIGNED64
    default: return 0;                                            // strings, DOMAIN, unknown
  }
}

std::string eds_data_type_name(std::uint16_t t) {
  static const char* const kNames[] = {
      nullptr,          "BOOLEAN",    "INTEGER8",   "INTEGER16",  "INTEGER32",      "UNSIGNED8",
      "UNSIGNED16",     "UNSIGNED32", "REAL32",     "VISIBLE_STRING", "OCTET_STRING", "UNICODE_STRING",
      "TIME_OF_DAY",    "TIME_DIFFERENCE", nullptr, "DOMAIN",     "INTEGER24",      "REAL64",
      "INTEGER40",      "INTEGER48",  "INTEGER56",  "INTEGER64",  "UNSIGNED24",     nullptr,
      "UNSIGNED40",     "UNSIGNED48", "UNSIGNED56", "UNSIGNED64"};
  if (t < std::size(kNames) && kNames[t] != nullptr) return kNames[t];
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X", static_cast<unsigned>(t));
  return b;
}

bool EdsFile::has_index(std::uint16_t index) const {
  for (const auto& o : objects) {
    if (o.index == index) return true;
  }
  return false;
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

namespace {

// One section of the file with its keys (lower case) and their values and lines.
struct RawSection {
  std::string section;
  int line;
  std::map<std::string, std::pair<std::string, int>> kv;
};

// The file's sections in order, also into eds.sections.
std::vector<RawSection> read_sections(const std::string& text, const std::string& name, EdsFile& eds) {
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  std::string section;
  int section_line = 0;
  std::vector<RawSection> raws;
  bool have_section = false;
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
      raws.push_back(RawSection{section, section_line, {}});
      have_section = true;
      continue;
    }
    const auto eq = t.find('=');
    if (eq == std::string::npos) {
      throw EdsError(name + ":" + std::to_string(lineno) + ": [" + section + "]: line is not 'key=value'");
    }
    if (!have_section) throw EdsError(name + ":" + std::to_string(lineno) + ": key outside of any section");
    const std::string key = lower(trim(t.substr(0, eq)));
    const std::string value = trim(t.substr(eq + 1));
    eds.sections[section][key] = value;
    raws.back().kv[key] = {value, lineno};
  }
  return raws;
}

// [MandatoryObjects], [OptionalObjects], [ManufacturerObjects]: the listed indices.
void read_object_list(const RawSection& r, const std::string& name, EdsFile& eds) {
  for (const auto& [k, v] : r.kv) {
    if (k == "supportedobjects") continue;
    const auto n = parse_eds_number(v.first);
    if (!n || *n < 0 || *n > 0xFFFF) {
      throw EdsError(name + ":" + std::to_string(v.second) + ": [" + r.section + "] " + k + ": not an object index");
    }
    eds.listed_objects.push_back(static_cast<std::uint16_t>(*n));
  }
}

// An object section XXXX or XXXXsubN into o; false for the other sections.
bool object_from_section(const RawSection& r, const std::string& ls, const std::string& name, EdsObject& o) {
  // Object sections: XXXX or XXXXsubN (hex).
  std::uint32_t idx = 0, sub = 0;
  bool is_sub = false;
  if (r.section.size() == 4 && parse_hex(r.section, idx)) {
  } else if (r.section.size() > 7 && ls.substr(4, 3) == "sub" && parse_hex(r.section.substr(0, 4), idx) &&
             parse_hex(r.section.substr(7), sub) && sub <= 0xFF) {
    is_sub = true;
  } else {
    return false;  // FileInfo, DeviceInfo, Comments, DummyUsage, ...
  }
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
  // ObjectType is optional (VAR); a section with SubNumber and no DataType is a RECORD header.
  const std::uint8_t implied_type = (!is_sub && get("subnumber") != nullptr && get("datatype") == nullptr) ? 0x9 : 0x7;
  o.object_type = static_cast<std::uint8_t>(num("objecttype", 0, 0xFF).value_or(implied_type));
  o.data_type = static_cast<std::uint16_t>(num("datatype", 0, 0xFFFF).value_or(0));
  if (const auto* p = get("accesstype")) o.access = lower(p->first);
  if (const auto* p = get("defaultvalue")) o.default_value = p->first;
  if (const auto* p = get("parametervalue")) o.parameter_value = p->first;
  o.pdo_mapping = num("pdomapping", 0, 1).value_or(0) == 1;
  if (const auto* p = get("lowlimit")) o.low_limit = p->first;
  if (const auto* p = get("highlimit")) o.high_limit = p->first;
  o.sub_number = static_cast<std::uint8_t>(num("subnumber", 0, 0xFF).value_or(0));
  if (!is_sub) o.compact_sub_obj = static_cast<std::uint8_t>(num("compactsubobj", 0, 0xFE).value_or(0));
  if (o.compact_sub_obj != 0) {
    if (o.object_type != 0x8) {
      throw EdsError(where(name, r.line, r.section) + ": CompactSubObj on an object that is not an ARRAY (ObjectType 0x8)");
    }
    if (o.data_type == 0) throw EdsError(where(name, r.line, r.section) + ": DataType missing (needed by CompactSubObj)");
  }
  if (o.object_type == 0x7 || is_sub || o.compact_sub_obj != 0) {
    if (o.data_type == 0) throw EdsError(where(name, r.line, r.section) + ": DataType missing");
    static const char* kAccess[] = {"ro", "wo", "rw", "rwr", "rww", "const"};
    if (std::find(std::begin(kAccess), std::end(kAccess), o.access) == std::end(kAccess)) {
      throw EdsError(where(name, r.line, r.section) + ": AccessType '" + o.access + "' is not one of ro, wo, rw, rwr, rww, const");
    }
  }
  return true;
}

// CompactSubObj header k: its sub 0 and subs 1..N (those without an explicit section).
void expand_compact(EdsFile& eds, std::size_t k) {
  const EdsObject head = eds.objects[k];
  const auto extra = [&](const char* suffix) -> const std::map<std::string, std::string>* {
    for (const auto& [sec, kv] : eds.sections) {
      if (sec.size() == 4 + std::strlen(suffix) && lower(sec) == lower(hex4(head.index)) + suffix) return &kv;
    }
    return nullptr;
  };
  const auto* names = extra("name");
  const auto* values = extra("value");
  const auto lookup = [](const std::map<std::string, std::string>* kv, unsigned sub) -> const std::string* {
    if (kv == nullptr) return nullptr;
    for (const auto& [key, v] : *kv) {
      const auto n = parse_eds_number(key);
      if (n && *n == static_cast<std::int64_t>(sub) && key != "nrofentries") return &v;
    }
    return nullptr;
  };
  EdsObject s0;
  s0.index = head.index;
  s0.subindex = 0;
  s0.is_sub = true;
  s0.generated = true;
  s0.line = head.line;
  s0.name = "Number of entries";
  s0.data_type = 0x0005;
  s0.access = "ro";
  s0.default_value = std::to_string(head.compact_sub_obj);
  eds.objects.push_back(s0);
  for (unsigned sub = 1; sub <= head.compact_sub_obj; ++sub) {
    // An explicit [XXXXsubN] wins over the generated one.
    if (eds.find(head.index, static_cast<std::uint8_t>(sub)) != nullptr) continue;
    EdsObject s = head;
    s.object_type = 0x7;
    s.subindex = static_cast<std::uint8_t>(sub);
    s.is_sub = true;
    s.generated = true;
    s.compact_sub_obj = 0;
    s.parameter_value.reset();
    if (const auto* n = lookup(names, sub)) s.name = *n;
    else s.name = head.name + std::to_string(sub);
    if (const auto* v = lookup(values, sub)) s.parameter_value = *v;
    eds.objects.push_back(std::move(s));
  }
}

}  // namespace

EdsFile parse_eds_string(const std::string& text, const std::string& name) {
  EdsFile eds;
  eds.path = name;
  const std::vector<RawSection> raws = read_sections(text, name, eds);
  std::vector<std::size_t> compact;  // objects[] positions of CompactSubObj headers
  for (const RawSection& r : raws) {
    const std::string ls = lower(r.section);
    if (ls == "mandatoryobjects" || ls == "optionalobjects" || ls == "manufacturerobjects") {
      read_object_list(r, name, eds);
      continue;
    }
    EdsObject o;
    if (!object_from_section(r, ls, name, o)) continue;
    if (o.compact_sub_obj != 0) compact.push_back(eds.objects.size());
    eds.objects.push_back(std::move(o));
  }

  // CompactSubObj: sub 0 = number of entries, subs 1..N like the header; names from [XXXXName],
  // DCF values from [XXXXValue] (keys NrOfEntries and the subindex in decimal or hex).
  for (const std::size_t k : compact) expand_compact(eds, k);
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
                            (e.access == Access::read_only || e.access == Access::constant);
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
