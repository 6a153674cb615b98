// The argument parser of hdtorquectl (non-RT). See cli_args.h.
#include "daemon/ctl/hdtorquectl/cli_args.h"

#include <algorithm>

namespace hdtorque::ctl::cli {

namespace {

const OptionSpec* find_option(const ArgSpec& spec, const std::string& name) {
  for (const auto& o : spec.options)
    if (o.name == name) return &o;
  return nullptr;
}

}  // namespace

bool looks_like_negative_number(const std::string& word) {
  if (word.size() < 2 || word[0] != '-') return false;
  return (word[1] >= '0' && word[1] <= '9') || word[1] == '.';
}

std::string ArgError::message() const {
  switch (kind) {
    case Kind::unknown_option: return "unknown option '" + arg + "'";
    case Kind::missing_value: return "option " + arg + " needs a value";
    case Kind::unexpected_argument: return "unexpected argument '" + arg + "'";
    case Kind::invalid_value: return arg + ": " + detail;
  }
  return "bad argument '" + arg + "'";
}

bool ParsedArgs::has(const std::string& name) const {
  for (const auto& o : options)
    if (o.name == name) return true;
  return false;
}

std::optional<std::string> ParsedArgs::value(const std::string& name) const {
  std::optional<std::string> v;
  for (const auto& o : options)
    if (o.name == name) v = o.value;
  return v;
}

std::variant<ParsedArgs, ArgError> parse_args(const std::vector<std::string>& words, const ArgSpec& spec,
                                             std::size_t first) {
  ParsedArgs out;
  std::size_t i = first;
  for (; i < words.size(); ++i) {
    const std::string& w = words[i];
    if (w == "-h" || w == "--help") {
      out.help = true;
      break;
    }
    const bool long_option = w.rfind("--", 0) == 0;
    const bool short_option = !long_option && spec.single_dash && w.size() > 1 && w[0] == '-' &&
                              !looks_like_negative_number(w);
    if (!long_option && !short_option) {
      if (spec.stop_at_positional) break;
      if (out.positional.size() >= spec.max_positional) return ArgError{ArgError::Kind::unexpected_argument, w, {}};
      out.positional.push_back(w);
      continue;
    }
    if (short_option) return ArgError{ArgError::Kind::unknown_option, w, {}};
    std::string name = w.substr(2);
    std::optional<std::string> value;
    if (const auto eq = name.find('='); spec.equals_form && eq != std::string::npos) {
      value = name.substr(eq + 1);
      name.resize(eq);
    }
    const OptionSpec* o = find_option(spec, name);
    if (o == nullptr && !spec.unknown_takes_value) return ArgError{ArgError::Kind::unknown_option, w, {}};
    if (o != nullptr && !o->takes_value && value) return ArgError{ArgError::Kind::unknown_option, "--" + name, {}};
    if ((o == nullptr || o->takes_value) && !value) {
      if (i + 1 >= words.size()) return ArgError{ArgError::Kind::missing_value, "--" + name, {}};
      value = words[++i];
    }
    if (o == nullptr) return ArgError{ArgError::Kind::unknown_option, "--" + name, {}};
    ParsedOption p{name, value.value_or(std::string())};
    if (spec.check) {
      if (auto why = spec.check(p)) return ArgError{ArgError::Kind::invalid_value, "--" + name, *why};
    }
    out.options.push_back(std::move(p));
    if (std::find(spec.stop_after.begin(), spec.stop_after.end(), name) != spec.stop_after.end()) {
      ++i;
      break;
    }
  }
  out.next = i;
  return out;
}

}  // namespace hdtorque::ctl::cli
