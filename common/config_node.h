// ConfigNode: strict, line-aware access to a YAML configuration (non-RT only).
//
// Every value read names its place: errors are ConfigError with what() ==
// "FILE:LINE: key.path: reason", the format `hdtorqued --check-config` prints.
// Keys that were never read are reported by finish() as unknown, with the closest
// known key as a suggestion ("did you mean 'cutoff_hz'?").
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace hdtorque {

class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, std::string key_path, std::string reason);
  const std::string& file() const { return file_; }
  int line() const { return line_; }  // 1-based; 0 when unknown
  const std::string& key_path() const { return key_path_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_;
  int line_;
  std::string key_path_;
  std::string reason_;
};

class ConfigNode {
 public:
  // Parses a file; a syntax error or a missing file is a ConfigError.
  static ConfigNode load_file(const std::string& path);
  // Parses text (tests, fuzzing); `name` stands for the file in messages.
  static ConfigNode load_string(const std::string& text, const std::string& name = "<string>");

  ConfigNode(YAML::Node node, std::string file, std::string path);

  bool has(const std::string& key) const;
  bool is_map() const { return node_.IsMap(); }
  bool is_sequence() const { return node_.IsSequence(); }
  bool is_scalar() const { return node_.IsScalar(); }
  std::size_t size() const { return node_.size(); }

  // Child map/sequence node; required() throws when absent.
  ConfigNode child(const std::string& key);
  std::optional<ConfigNode> optional_child(const std::string& key);
  // Elements of a sequence under `key` (or of this node when key is empty).
  std::vector<ConfigNode> elements(const std::string& key = "");

  template <typename T>
  T get(const std::string& key);                 // required
  template <typename T>
  T get(const std::string& key, T fallback);     // optional with default
  double get_in_range(const std::string& key, double lo, double hi);
  double get_in_range(const std::string& key, double lo, double hi, double fallback);
  std::int64_t get_int_in_range(const std::string& key, std::int64_t lo, std::int64_t hi);
  std::int64_t get_int_in_range(const std::string& key, std::int64_t lo, std::int64_t hi,
                                std::int64_t fallback);
  std::string get_enum(const std::string& key, const std::vector<std::string>& allowed);
  std::string get_enum(const std::string& key, const std::vector<std::string>& allowed,
                       const std::string& fallback);
  std::vector<double> get_doubles(const std::string& key);
  std::vector<double> get_doubles(const std::string& key, std::vector<double> fallback);

  // Value of this (scalar) node itself.
  template <typename T>
  T as() const;

  // Throws ConfigError for the first key of this map that was never read.
  // Call after reading a map; children are checked when their own finish() runs.
  void finish() const;

  // An error located at this node (or at `key` under it when present).
  [[noreturn]] void fail(const std::string& reason) const;
  [[noreturn]] void fail(const std::string& key, const std::string& reason) const;

  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  int line() const;
  int line_of(const std::string& key) const;
  const YAML::Node& raw() const { return node_; }

 private:
  std::string key_path(const std::string& key) const;
  YAML::Node value(const std::string& key) const;
  void mark_used(const std::string& key) { used_.insert(key); }

  YAML::Node node_;
  std::string file_;
  std::string path_;
  std::set<std::string> used_;
};

// Levenshtein distance, for "did you mean" suggestions.
std::size_t edit_distance(const std::string& a, const std::string& b);

}  // namespace hdtorque
