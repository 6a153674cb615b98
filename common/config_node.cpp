#include "common/config_node.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace hdtorque {

namespace {

std::string type_name(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Scalar: return "a scalar";
    case YAML::NodeType::Sequence: return "a sequence";
    case YAML::NodeType::Map: return "a map";
    default: return "undefined";
  }
}

template <typename T>
const char* wanted_name();
template <> const char* wanted_name<double>() { return "a number"; }
template <> const char* wanted_name<int>() { return "an integer"; }
template <> const char* wanted_name<std::int64_t>() { return "an integer"; }
template <> const char* wanted_name<std::uint32_t>() { return "a non-negative integer"; }
template <> const char* wanted_name<bool>() { return "true or false"; }
template <> const char* wanted_name<std::string>() { return "a string"; }

bool parse_scalar(const YAML::Node& n, double& out) {
  if (!n.IsScalar()) return false;
  const std::string s = n.Scalar();
  if (s == ".inf" || s == ".nan" || s == "-.inf") return false;  // not finite: refused
  try {
    std::size_t pos = 0;
    out = std::stod(s, &pos);
    return pos == s.size() && std::isfinite(out);
  } catch (...) {
    return false;
  }
}

bool parse_scalar(const YAML::Node& n, std::int64_t& out) {
  if (!n.IsScalar()) return false;
  const std::string s = n.Scalar();
  try {
    std::size_t pos = 0;
    long long v = std::stoll(s, &pos, 0);  // accepts 0x.. hex
    if (pos != s.size()) return false;
    out = static_cast<std::int64_t>(v);
    return true;
  } catch (...) {
    return false;
  }
}

bool parse_scalar(const YAML::Node& n, int& out) {
  std::int64_t v = 0;
  if (!parse_scalar(n, v)) return false;
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) return false;
  out = static_cast<int>(v);
  return true;
}

bool parse_scalar(const YAML::Node& n, std::uint32_t& out) {
  std::int64_t v = 0;
  if (!parse_scalar(n, v)) return false;
  if (v < 0 || v > std::numeric_limits<std::uint32_t>::max()) return false;
  out = static_cast<std::uint32_t>(v);
  return true;
}

bool parse_scalar(const YAML::Node& n, bool& out) {
  if (!n.IsScalar()) return false;
  const std::string s = n.Scalar();
  if (s == "true" || s == "True" || s == "TRUE" || s == "on" || s == "yes") {
    out = true;
    return true;
  }
  if (s == "false" || s == "False" || s == "FALSE" || s == "off" || s == "no") {
    out = false;
    return true;
  }
  return false;
}

bool parse_scalar(const YAML::Node& n, std::string& out) {
  if (!n.IsScalar()) return false;
  out = n.Scalar();
  return true;
}

}  // namespace

ConfigError::ConfigError(std::string file, int line, std::string key_path, std::string reason)
    : std::runtime_error(file + ":" + std::to_string(line) + ": " +
                         (key_path.empty() ? std::string("(top level)") : key_path) + ": " + reason),
      file_(std::move(file)),
      line_(line),
      key_path_(std::move(key_path)),
      reason_(std::move(reason)) {}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

ConfigNode ConfigNode::load_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return load_string(ss.str(), path);
}

ConfigNode ConfigNode::load_string(const std::string& text, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, e.mark.line >= 0 ? e.mark.line + 1 : 0, "", "YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) throw ConfigError(name, 1, "", "the top level must be a map of keys, found " + type_name(root));
  return ConfigNode(root, name, "");
}

ConfigNode::ConfigNode(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {}

std::string ConfigNode::key_path(const std::string& key) const {
  if (key.empty()) return path_;
  return path_.empty() ? key : path_ + "." + key;
}

int ConfigNode::line() const {
  const auto m = node_.Mark();
  return m.line >= 0 ? m.line + 1 : 0;
}

int ConfigNode::line_of(const std::string& key) const {
  if (node_.IsMap()) {
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      if (it->first.IsScalar() && it->first.Scalar() == key) {
        const auto m = it->first.Mark();
        return m.line >= 0 ? m.line + 1 : line();
      }
    }
  }
  return line();
}

bool ConfigNode::has(const std::string& key) const {
  return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull();
}

YAML::Node ConfigNode::value(const std::string& key) const {
  if (!node_.IsMap()) fail("expected a map with key '" + key + "', found " + type_name(node_));
  return node_[key];
}

void ConfigNode::fail(const std::string& reason) const { throw ConfigError(file_, line(), path_, reason); }

void ConfigNode::fail(const std::string& key, const std::string& reason) const {
  throw ConfigError(file_, line_of(key), key_path(key), reason);
}

ConfigNode ConfigNode::child(const std::string& key) {
  mark_used(key);
  YAML::Node v = value(key);
  if (!v.IsDefined() || v.IsNull()) fail(key, "required section is missing");
  return ConfigNode(v, file_, key_path(key));
}

std::optional<ConfigNode> ConfigNode::optional_child(const std::string& key) {
  mark_used(key);
  if (!has(key)) return std::nullopt;
  return ConfigNode(value(key), file_, key_path(key));
}

std::vector<ConfigNode> ConfigNode::elements(const std::string& key) {
  YAML::Node seq = node_;
  std::string base = path_;
  if (!key.empty()) {
    mark_used(key);
    const YAML::Node v = value(key);
    // A missing key gives an invalid node, which reset() refuses with YAML::InvalidNode: check first.
    if (!v.IsDefined() || v.IsNull()) fail(key, "required list is missing");
    seq.reset(v);  // rebind; operator= would overwrite this node's content
    base = key_path(key);
  }
  if (!seq.IsSequence()) {
    if (key.empty()) fail("expected a list, found " + type_name(seq));
    fail(key, "expected a list, found " + type_name(seq));
  }
  std::vector<ConfigNode> out;
  out.reserve(seq.size());
  for (std::size_t i = 0; i < seq.size(); ++i) {
    out.emplace_back(seq[i], file_, base + "[" + std::to_string(i) + "]");
  }
  return out;
}

template <typename T>
T ConfigNode::as() const {
  T out{};
  if (!parse_scalar(node_, out)) {
    fail(std::string("expected ") + wanted_name<T>() + ", found " +
         (node_.IsScalar() ? "'" + node_.Scalar() + "'" : type_name(node_)));
  }
  return out;
}

template <typename T>
T ConfigNode::get(const std::string& key) {
  mark_used(key);
  if (!has(key)) fail(key, "required key is missing");
  return ConfigNode(value(key), file_, key_path(key)).as<T>();
}

template <typename T>
T ConfigNode::get(const std::string& key, T fallback) {
  mark_used(key);
  if (!has(key)) return fallback;
  return ConfigNode(value(key), file_, key_path(key)).as<T>();
}

double ConfigNode::get_in_range(const std::string& key, double lo, double hi) {
  const double v = get<double>(key);
  if (v < lo || v > hi) {
    std::ostringstream os;
    os << "value " << v << " is out of range [" << lo << ", " << hi << "]";
    fail(key, os.str());
  }
  return v;
}

double ConfigNode::get_in_range(const std::string& key, double lo, double hi, double fallback) {
  if (!has(key)) {
    mark_used(key);
    return fallback;
  }
  return get_in_range(key, lo, hi);
}

std::int64_t ConfigNode::get_int_in_range(const std::string& key, std::int64_t lo, std::int64_t hi) {
  const std::int64_t v = get<std::int64_t>(key);
  if (v < lo || v > hi) {
    fail(key, "value " + std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
  }
  return v;
}

std::int64_t ConfigNode::get_int_in_range(const std::string& key, std::int64_t lo, std::int64_t hi,
                                          std::int64_t fallback) {
  if (!has(key)) {
    mark_used(key);
    return fallback;
  }
  return get_int_in_range(key, lo, hi);
}

std::string ConfigNode::get_enum(const std::string& key, const std::vector<std::string>& allowed) {
  const std::string v = get<std::string>(key);
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    fail(key, "'" + v + "' is not one of: " + list);
  }
  return v;
}

std::string ConfigNode::get_enum(const std::string& key, const std::vector<std::string>& allowed,
                                 const std::string& fallback) {
  if (!has(key)) {
    mark_used(key);
    return fallback;
  }
  return get_enum(key, allowed);
}

std::vector<double> ConfigNode::get_doubles(const std::string& key) {
  std::vector<double> out;
  for (const auto& e : elements(key)) out.push_back(e.as<double>());
  return out;
}

std::vector<double> ConfigNode::get_doubles(const std::string& key, std::vector<double> fallback) {
  if (!has(key)) {
    mark_used(key);
    return fallback;
  }
  return get_doubles(key);
}

void ConfigNode::finish() const {
  if (!node_.IsMap()) return;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string k = it->first.IsScalar() ? it->first.Scalar() : std::string("?");
    if (used_.count(k) != 0) continue;
    std::string best;
    std::size_t best_d = 1000;
    for (const auto& u : used_) {
      const std::size_t d = edit_distance(k, u);
      if (d < best_d) {
        best_d = d;
        best = u;
      }
    }
    std::string reason = "unknown key";
    if (!best.empty() && best_d <= std::max<std::size_t>(2, k.size() / 3)) {
      reason += "; did you mean '" + best + "'?";
    }
    const auto m = it->first.Mark();
    throw ConfigError(file_, m.line >= 0 ? m.line + 1 : line(), key_path(k), reason);
  }
}

template double ConfigNode::as<double>() const;
template int ConfigNode::as<int>() const;
template std::int64_t ConfigNode::as<std::int64_t>() const;
template std::uint32_t ConfigNode::as<std::uint32_t>() const;
template bool ConfigNode::as<bool>() const;
template std::string ConfigNode::as<std::string>() const;
template double ConfigNode::get<double>(const std::string&);
template int ConfigNode::get<int>(const std::string&);
template std::int64_t ConfigNode::get<std::int64_t>(const std::string&);
template std::uint32_t ConfigNode::get<std::uint32_t>(const std::string&);
template bool ConfigNode::get<bool>(const std::string&);
template std::string ConfigNode::get<std::string>(const std::string&);
template double ConfigNode::get<double>(const std::string&, double);
template int ConfigNode::get<int>(const std::string&, int);
template std::int64_t ConfigNode::get<std::int64_t>(const std::string&, std::int64_t);
template std::uint32_t ConfigNode::get<std::uint32_t>(const std::string&, std::uint32_t);
template bool ConfigNode::get<bool>(const std::string&, bool);
template std::string ConfigNode::get<std::string>(const std::string&, std::string);

}  // namespace hdtorque
