// JsonValue and parse_json: a small reader of JSON text (RFC 8259: objects, arrays, strings with
// escapes, numbers, true/false/null), for clients reading what the daemon renders (`status json`).
// Non-RT, never throws; a syntax error yields a failed Result whose message gives the byte offset.
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace hdtorque::ctl {

class JsonValue {
 public:
  enum class Type { null, boolean, number, string, array, object };

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::null; }
  // The value as that type, or `fallback` when it is of another type (or absent, see get).
  bool as_bool(bool fallback = false) const { return type_ == Type::boolean ? bool_ : fallback; }
  double as_number(double fallback = 0.0) const { return type_ == Type::number ? number_ : fallback; }
  std::string as_string(const std::string& fallback = {}) const { return type_ == Type::string ? string_ : fallback; }
  // Array elements (empty for another type).
  const std::vector<JsonValue>& items() const { return items_; }
  // The member `key` of an object; a null value when absent or not an object.
  const JsonValue& get(const std::string& key) const;

 private:
  friend class JsonParser;
  Type type_ = Type::null;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::vector<JsonValue> items_;
  std::map<std::string, JsonValue> members_;
};

Result<JsonValue> parse_json(std::string_view text);

}  // namespace hdtorque::ctl
