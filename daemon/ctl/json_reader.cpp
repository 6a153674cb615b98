// A small JSON reader (non-RT). See json_reader.h.
#include "daemon/ctl/json_reader.h"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <system_error>

namespace hdtorque::ctl {

const JsonValue& JsonValue::get(const std::string& key) const {
  static const JsonValue kNull;
  const auto it = members_.find(key);
  return it == members_.end() ? kNull : it->second;
}

class JsonParser {
 public:
  explicit JsonParser(std::string_view s) : s_(s) {}

  Result<JsonValue> document() {
    JsonValue v;
    ws();
    if (!value(v, 0)) return Failure{"JSON: " + why_ + " at byte " + std::to_string(i_)};
    ws();
    if (i_ != s_.size()) return Failure{"JSON: trailing text at byte " + std::to_string(i_)};
    return v;
  }

 private:
  bool fail(const char* why) {
    why_ = why;
    return false;
  }
  bool eof() const { return i_ >= s_.size(); }
  char peek() const { return eof() ? '\0' : s_[i_]; }
  void ws() {
    while (!eof() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\r' || s_[i_] == '\t')) ++i_;
  }
  bool literal(std::string_view word) {
    if (s_.substr(i_, word.size()) != word) return fail("unknown literal");
    i_ += word.size();
    return true;
  }
  static void put_utf8(std::string& out, std::uint32_t cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xc0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3f));
    } else {
      out += static_cast<char>(0xe0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
      out += static_cast<char>(0x80 | (cp & 0x3f));
    }
  }
  bool string(std::string& out) {
    ++i_;  // the opening quote
    while (!eof()) {
      const char c = s_[i_++];
      if (c == '"') return true;
      if (static_cast<unsigned char>(c) < 0x20) return fail("control character in a string");
      if (c != '\\') {
        out += c;
        continue;
      }
      const char e = peek();
      ++i_;
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          std::uint32_t cp = 0;
          const auto r = std::from_chars(s_.data() + i_, s_.data() + std::min(i_ + 4, s_.size()), cp, 16);
          if (r.ec != std::errc() || r.ptr != s_.data() + i_ + 4) return fail("bad \\u escape");
          i_ += 4;
          put_utf8(out, cp);
          break;
        }
        default: return fail("bad escape");
      }
    }
    return fail("unterminated string");
  }
  bool number(double& out) {
    const std::size_t start = i_;
    while (!eof() && std::string_view("+-0123456789.eE").find(s_[i_]) != std::string_view::npos) ++i_;
    const auto r = std::from_chars(s_.data() + start, s_.data() + i_, out);
    if (r.ec != std::errc() || r.ptr != s_.data() + i_ || i_ == start) return fail("bad number");
    return true;
  }
  bool array(JsonValue& v, int depth) {
    ++i_;
    v.type_ = JsonValue::Type::array;
    ws();
    if (peek() == ']') return ++i_, true;
    for (;;) {
      v.items_.emplace_back();
      if (!value(v.items_.back(), depth + 1)) return false;
      ws();
      if (peek() == ']') return ++i_, true;
      if (peek() != ',') return fail("expected ',' or ']'");
      ++i_;
    }
  }
  bool object(JsonValue& v, int depth) {
    ++i_;
    v.type_ = JsonValue::Type::object;
    ws();
    if (peek() == '}') return ++i_, true;
    for (;;) {
      ws();
      std::string key;
      if (peek() != '"') return fail("expected a key");
      if (!string(key)) return false;
      ws();
      if (peek() != ':') return fail("expected ':'");
      ++i_;
      if (!value(v.members_[key], depth + 1)) return false;
      ws();
      if (peek() == '}') return ++i_, true;
      if (peek() != ',') return fail("expected ',' or '}'");
      ++i_;
    }
  }
  bool value(JsonValue& v, int depth) {
    if (depth > 64) return fail("nested too deeply");
    ws();
    switch (peek()) {
      case '{': return object(v, depth);
      case '[': return array(v, depth);
      case '"': v.type_ = JsonValue::Type::string; return string(v.string_);
      case 't': v.type_ = JsonValue::Type::boolean; v.bool_ = true; return literal("true");
      case 'f': v.type_ = JsonValue::Type::boolean; v.bool_ = false; return literal("false");
      case 'n': v.type_ = JsonValue::Type::null; return literal("null");
      case '\0': return fail("unexpected end");
      default: v.type_ = JsonValue::Type::number; return number(v.number_);
    }
  }

  std::string_view s_;
  std::size_t i_ = 0;
  std::string why_;
};

Result<JsonValue> parse_json(std::string_view text) { return JsonParser(text).document(); }

}  // namespace hdtorque::ctl
