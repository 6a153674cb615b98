// json_valid(text): a strict RFC 8259 syntax check (no extensions: no NaN/Infinity, no trailing
// commas, no raw control characters in strings), for fuzz properties on rendered JSON.
#pragma once

#include <cstddef>
#include <string_view>

namespace hdtorque::fuzz {

class JsonChecker {
 public:
  explicit JsonChecker(std::string_view s) : s_(s) {}
  bool document() {
    ws();
    if (!value(0)) return false;
    ws();
    return i_ == s_.size();
  }

 private:
  bool eof() const { return i_ >= s_.size(); }
  char peek() const { return eof() ? '\0' : s_[i_]; }
  void ws() {
    while (!eof() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\r' || s_[i_] == '\t')) ++i_;
  }
  bool lit(std::string_view w) {
    if (s_.substr(i_, w.size()) != w) return false;
    i_ += w.size();
    return true;
  }
  static bool digit(char c) { return c >= '0' && c <= '9'; }
  bool number() {
    if (peek() == '-') ++i_;
    if (peek() == '0') {
      ++i_;
    } else if (digit(peek())) {
      while (digit(peek())) ++i_;
    } else {
      return false;
    }
    if (peek() == '.') {
      ++i_;
      if (!digit(peek())) return false;
      while (digit(peek())) ++i_;
    }
    if (peek() == 'e' || peek() == 'E') {
      ++i_;
      if (peek() == '+' || peek() == '-') ++i_;
      if (!digit(peek())) return false;
      while (digit(peek())) ++i_;
    }
    return true;
  }
  bool string() {
    if (peek() != '"') return false;
    ++i_;
    while (!eof()) {
      const auto c = static_cast<unsigned char>(s_[i_++]);
      if (c == '"') return true;
      if (c < 0x20) return false;
      if (c == '\\') {
        const char e = peek();
        ++i_;
        if (e == 'u') {
          for (int k = 0; k < 4; ++k) {
            const char h = peek();
            ++i_;
            if (!(digit(h) || (h >= 'a' && h <= 'f') || (h >= 'A' && h <= 'F'))) return false;
          }
        } else if (std::string_view("\"\\/bfnrt").find(e) == std::string_view::npos || e == '\0') {
          return false;
        }
      }
    }
    return false;
  }
  bool value(int depth) {
    if (depth > 64) return false;
    ws();
    const char c = peek();
    if (c == '{') {
      ++i_;
      ws();
      if (peek() == '}') { ++i_; return true; }
      for (;;) {
        ws();
        if (!string()) return false;
        ws();
        if (peek() != ':') return false;
        ++i_;
        if (!value(depth + 1)) return false;
        ws();
        if (peek() == ',') { ++i_; continue; }
        if (peek() == '}') { ++i_; return true; }
        return false;
      }
    }
    if (c == '[') {
      ++i_;
      ws();
      if (peek() == ']') { ++i_; return true; }
      for (;;) {
        if (!value(depth + 1)) return false;
        ws();
        if (peek() == ',') { ++i_; continue; }
        if (peek() == ']') { ++i_; return true; }
        return false;
      }
    }
    if (c == '"') return string();
    if (c == 't') return lit("true");
    if (c == 'f') return lit("false");
    if (c == 'n') return lit("null");
    return number();
  }

  std::string_view s_;
  std::size_t i_ = 0;
};

inline bool json_valid(std::string_view s) { return JsonChecker(s).document(); }

}  // namespace hdtorque::fuzz
