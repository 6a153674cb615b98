// Request parsing for the control socket (non-RT). See control_protocol.h for the grammar.
#include <charconv>
#include <cstdio>
#include <cmath>
#include <exception>
#include <map>
#include <set>
#include <string>
#include <system_error>

#include "daemon/ctl/control_protocol.h"

namespace hdtorque::ctl {

namespace {

constexpr const char* kErrorNames[] = {"none",    "malformed", "range",  "toolong", "denied",
                                       "timeout", "state",     "failed", "internal"};

struct Tokens {
  std::vector<std::string_view> positional;
  std::map<std::string_view, std::string_view> options;
};

ParseError malformed(std::string msg) { return {ErrorKind::malformed, std::move(msg)}; }
ParseError out_of_range(std::string msg) { return {ErrorKind::range, std::move(msg)}; }

std::string quoted(std::string_view s) {
  std::string out = "'";
  for (char c : s.substr(0, 64)) out += c;
  if (s.size() > 64) out += "...";
  out += "'";
  return out;
}

// Splits on single spaces; rejects control characters and non-ASCII bytes.
std::variant<Tokens, ParseError> tokenize(std::string_view line) {
  Tokens t;
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  for (char c : line) {
    auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u > 0x7e) return malformed("request contains a control or non-ASCII byte");
  }
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && line[i] == ' ') ++i;
    if (i >= line.size()) break;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ') ++j;
    std::string_view tok = line.substr(i, j - i);
    auto eq = tok.find('=');
    if (eq != std::string_view::npos && eq > 0) {
      auto key = tok.substr(0, eq);
      if (t.options.count(key) != 0) return malformed("option " + quoted(key) + " given twice");
      t.options[key] = tok.substr(eq + 1);
    } else {
      if (!t.options.empty()) return malformed("positional argument " + quoted(tok) + " after options");
      t.positional.push_back(tok);
    }
    i = j;
  }
  if (t.positional.empty()) return malformed("empty request");
  return t;
}

std::optional<ParseError> parse_double(std::string_view name, std::string_view text, double lo, double hi,
                                       double& out) {
  if (text.empty()) return malformed(std::string(name) + ": missing number");
  const char* b = text.data();
  const char* e = b + text.size();
  if (*b == '+') ++b;
  double v = 0.0;
  auto [p, ec] = std::from_chars(b, e, v);
  if (ec == std::errc::result_out_of_range) return out_of_range(std::string(name) + ": " + quoted(text) + " is out of range");
  if (ec != std::errc() || p != e) return malformed(std::string(name) + ": " + quoted(text) + " is not a number");
  if (!std::isfinite(v)) return out_of_range(std::string(name) + ": " + quoted(text) + " is not finite");
  if (v < lo || v > hi) {
    char bounds[64];
    std::snprintf(bounds, sizeof bounds, "[%g, %g]", lo, hi);
    return out_of_range(std::string(name) + ": " + std::string(text) + " is outside " + bounds);
  }
  out = v;
  return std::nullopt;
}

std::optional<ParseError> parse_int(std::string_view name, std::string_view text, int lo, int hi, int& out) {
  if (text.empty()) return malformed(std::string(name) + ": missing integer");
  long long v = 0;
  auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec == std::errc::result_out_of_range) return out_of_range(std::string(name) + ": " + quoted(text) + " is out of range");
  if (ec != std::errc() || p != text.data() + text.size()) {
    return malformed(std::string(name) + ": " + quoted(text) + " is not an integer");
  }
  if (v < lo || v > hi) {
    return out_of_range(std::string(name) + ": " + std::string(text) + " is outside [" + std::to_string(lo) + ", " +
                        std::to_string(hi) + "]");
  }
  out = static_cast<int>(v);
  return std::nullopt;
}

// Checks that only `allowed` options are present.
std::optional<ParseError> only_options(const Tokens& t, const std::set<std::string_view>& allowed,
                                       std::string_view command) {
  for (const auto& [k, v] : t.options) {
    if (allowed.count(k) == 0) {
      std::string list;
      for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      return malformed(std::string(command) + ": unknown option " + quoted(k) +
                       (list.empty() ? " (it takes none)" : " (allowed: " + list + ")"));
    }
  }
  return std::nullopt;
}

std::optional<ParseError> positional_count(const Tokens& t, std::size_t lo, std::size_t hi,
                                           std::string_view usage) {
  if (t.positional.size() < lo) return malformed("missing argument; usage: " + std::string(usage));
  if (t.positional.size() > hi) {
    return malformed("unexpected argument " + quoted(t.positional[hi]) + "; usage: " + std::string(usage));
  }
  return std::nullopt;
}

std::optional<ParseError> parse_axis(const Tokens& t, std::optional<int>& axis) {
  auto it = t.options.find("axis");
  if (it == t.options.end()) return std::nullopt;
  int v = 0;
  if (auto e = parse_int("axis", it->second, 0, kMaxAxis, v)) return e;
  axis = v;
  return std::nullopt;
}

std::optional<ParseError> opt_double(const Tokens& t, std::string_view key, double lo, double hi, double& out) {
  auto it = t.options.find(key);
  if (it == t.options.end()) return std::nullopt;
  return parse_double(key, it->second, lo, hi, out);
}

std::variant<Request, ParseError> parse_afc(const Tokens& t) {
  constexpr std::string_view usage = "afc on|off|reset [kind=conventional|dob] [axis=N] | afc save [FILE] [axis=N]";
  if (t.positional.size() >= 2 && t.positional[1] == "save") {
    if (auto e = positional_count(t, 2, 3, usage)) return *e;
    if (auto e = only_options(t, {"axis"}, "afc save")) return *e;
    AfcCommand c;
    c.action = AfcAction::save;
    if (t.positional.size() == 3) {
      c.file = std::string(t.positional[2]);
      if (c.file.empty() || c.file[0] != '/') return malformed("afc save: FILE must be an absolute path, not " + quoted(c.file));
    }
    if (auto e = parse_axis(t, c.axis)) return *e;
    return Request{c};
  }
  if (auto e = positional_count(t, 2, 2, usage)) return *e;
  AfcCommand c;
  auto a = t.positional[1];
  if (a == "on") c.action = AfcAction::on;
  else if (a == "off") c.action = AfcAction::off;
  else if (a == "reset") c.action = AfcAction::reset;
  else return malformed("afc: unknown action " + quoted(a) + "; usage: " + std::string(usage));
  if (c.action == AfcAction::on) {
    if (auto e = only_options(t, {"axis", "kind"}, "afc on")) return *e;
  } else {
    if (auto e = only_options(t, {"axis"}, "afc " + std::string(a))) return *e;
  }
  if (auto it = t.options.find("kind"); it != t.options.end()) {
    if (it->second == "conventional") c.kind = AfcKindRequest::conventional;
    else if (it->second == "dob") c.kind = AfcKindRequest::dob;
    else return malformed("afc on: kind must be conventional or dob, not " + quoted(it->second));
  }
  if (auto e = parse_axis(t, c.axis)) return *e;
  return Request{c};
}

std::variant<Request, ParseError> parse_reference(const Tokens& t) {
  constexpr std::string_view usage =
      "reference set NM | step to=NM [from=NM] [at_s=S] | sine amplitude_nm=A frequency_hz=F [offset_nm=O] | "
      "gravity [amplitude_nm=A] [ratio=N] | eq14 | config   (each with [axis=N])";
  if (t.positional.size() < 2) return malformed("missing generator; usage: " + std::string(usage));
  ReferenceCommand c;
  auto g = t.positional[1];
  const double tmax = kMaxTorqueNm;
  if (g == "set") {
    if (auto e = positional_count(t, 3, 3, "reference set NM [axis=N]")) return *e;
    if (auto e = only_options(t, {"axis"}, "reference set")) return *e;
    c.kind = ReferenceKind::constant;
    if (auto e = parse_double("reference set NM", t.positional[2], -tmax, tmax, c.value_nm)) return *e;
  } else if (g == "step") {
    if (auto e = positional_count(t, 2, 2, "reference step to=NM [from=NM] [at_s=S] [axis=N]")) return *e;
    if (auto e = only_options(t, {"axis", "to", "from", "at_s"}, "reference step")) return *e;
    c.kind = ReferenceKind::step;
    if (t.options.count("to") == 0) return malformed("reference step: to=NM is required");
    if (auto e = opt_double(t, "to", -tmax, tmax, c.value_nm)) return *e;
    if (t.options.count("from") != 0) {
      double f = 0.0;
      if (auto e = opt_double(t, "from", -tmax, tmax, f)) return *e;
      c.from_nm = f;
    }
    if (auto e = opt_double(t, "at_s", 0.0, kMaxDelayS, c.at_s)) return *e;
  } else if (g == "sine") {
    if (auto e = positional_count(t, 2, 2, "reference sine amplitude_nm=A frequency_hz=F [offset_nm=O] [axis=N]")) return *e;
    if (auto e = only_options(t, {"axis", "amplitude_nm", "frequency_hz", "offset_nm"}, "reference sine")) return *e;
    c.kind = ReferenceKind::sine;
    if (t.options.count("amplitude_nm") == 0 || t.options.count("frequency_hz") == 0) {
      return malformed("reference sine: amplitude_nm=A and frequency_hz=F are required");
    }
    if (auto e = opt_double(t, "amplitude_nm", 0.0, tmax, c.amplitude_nm)) return *e;
    if (auto e = opt_double(t, "frequency_hz", 0.0, kMaxFrequencyHz, c.frequency_hz)) return *e;
    if (auto e = opt_double(t, "offset_nm", -tmax, tmax, c.offset_nm)) return *e;
    if (std::abs(c.offset_nm) + c.amplitude_nm > tmax) return out_of_range("reference sine: |offset| + amplitude exceeds the torque bound");
  } else if (g == "gravity") {
    if (auto e = positional_count(t, 2, 2, "reference gravity [amplitude_nm=A] [ratio=N] [axis=N]")) return *e;
    if (auto e = only_options(t, {"axis", "amplitude_nm", "ratio"}, "reference gravity")) return *e;
    c.kind = ReferenceKind::gravity;
    c.amplitude_nm = 35.4;
    if (auto e = opt_double(t, "amplitude_nm", 0.0, tmax, c.amplitude_nm)) return *e;
    if (auto e = opt_double(t, "ratio", 1.0, 1.0e4, c.ratio)) return *e;
  } else if (g == "eq14" || g == "config") {
    if (auto e = positional_count(t, 2, 2, "reference " + std::string(g) + " [axis=N]")) return *e;
    if (auto e = only_options(t, {"axis"}, "reference " + std::string(g))) return *e;
    c.kind = g == "eq14" ? ReferenceKind::eq14 : ReferenceKind::configured;
  } else {
    return malformed("reference: unknown generator " + quoted(g) + "; usage: " + std::string(usage));
  }
  if (auto e = parse_axis(t, c.axis)) return *e;
  return Request{c};
}

std::variant<Request, ParseError> parse_gain(const Tokens& t) {
  if (auto e = positional_count(t, 3, 3, "gain HARMONIC GAIN [axis=N]")) return *e;
  if (auto e = only_options(t, {"axis"}, "gain")) return *e;
  GainCommand c;
  if (auto e = parse_int("gain HARMONIC", t.positional[1], 1, kMaxHarmonic, c.harmonic)) return *e;
  if (auto e = parse_double("gain GAIN", t.positional[2], 0.0, kMaxGain, c.gain)) return *e;
  if (auto e = parse_axis(t, c.axis)) return *e;
  return Request{c};
}

std::variant<Request, ParseError> parse_record(const Tokens& t) {
  constexpr std::string_view usage = "record start /ABSOLUTE/PATH.csv | record stop";
  if (t.positional.size() < 2) return malformed("missing action; usage: " + std::string(usage));
  if (auto e = only_options(t, {}, "record")) return *e;
  RecordCommand c;
  if (t.positional[1] == "stop") {
    if (auto e = positional_count(t, 2, 2, usage)) return *e;
    c.start = false;
  } else if (t.positional[1] == "start") {
    if (auto e = positional_count(t, 3, 3, usage)) return *e;
    auto p = t.positional[2];
    if (p.front() != '/') return malformed("record start: the path must be absolute, not " + quoted(p));
    if (p.size() > kMaxPathBytes) return out_of_range("record start: path longer than " + std::to_string(kMaxPathBytes) + " bytes");
    if (p.back() == '/') return malformed("record start: " + quoted(p) + " names a directory");
    c.path = std::string(p);
  } else {
    return malformed("record: unknown action " + quoted(t.positional[1]) + "; usage: " + std::string(usage));
  }
  return Request{c};
}

std::variant<Request, ParseError> parse_fault(const Tokens& t) {
  if (auto e = positional_count(t, 2, 2, "fault reset [axis=N]")) return *e;
  if (t.positional[1] != "reset") return malformed("fault: unknown action " + quoted(t.positional[1]) + "; usage: fault reset [axis=N]");
  if (auto e = only_options(t, {"axis"}, "fault reset")) return *e;
  FaultResetCommand c;
  if (auto e = parse_axis(t, c.axis)) return *e;
  return Request{c};
}

std::variant<Request, ParseError> parse_tare(const Tokens& t) {
  if (auto e = positional_count(t, 1, 1, "tare [axis=N] [cycles=N]")) return *e;
  if (auto e = only_options(t, {"axis", "cycles"}, "tare")) return *e;
  TareCommand c;
  if (auto e = parse_axis(t, c.axis)) return *e;
  if (auto it = t.options.find("cycles"); it != t.options.end())
    if (auto e = parse_int("cycles", it->second, 10, 100000, c.cycles)) return *e;
  return Request{c};
}

std::variant<Request, ParseError> parse_exchange(const Tokens& t) {
  constexpr std::string_view usage = "exchange open|claim axis=NAME | exchange release axis=NAME token=HEX";
  if (auto e = positional_count(t, 2, 2, usage)) return *e;
  ExchangeCommand c;
  const auto a = t.positional[1];
  if (a == "open") {
    c.action = ExchangeAction::open;
  } else if (a == "claim") {
    c.action = ExchangeAction::claim;
  } else if (a == "release") {
    c.action = ExchangeAction::release;
  } else {
    return malformed("exchange: unknown action " + quoted(a) + "; usage: " + std::string(usage));
  }
  if (auto e = only_options(t, c.action == ExchangeAction::release ? std::set<std::string_view>{"axis", "token"}
                                                                   : std::set<std::string_view>{"axis"},
                            "exchange"))
    return *e;
  const auto ax = t.options.find("axis");
  if (ax == t.options.end()) return malformed("exchange: axis=NAME is required; usage: " + std::string(usage));
  const std::string_view name = ax->second;
  bool ok = !name.empty() && name.size() <= 31;
  for (char ch : name)
    ok = ok && ((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-');
  if (!ok) return out_of_range("exchange: axis " + quoted(name) + " is not a name of 1..31 characters A-Z a-z 0-9 _ -");
  c.axis = std::string(name);
  if (c.action == ExchangeAction::release) {
    const auto tk = t.options.find("token");
    if (tk == t.options.end()) return malformed("exchange release: token=HEX is required");
    const std::string_view v = tk->second;
    auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), c.token, 16);
    if (v.empty() || v.size() > 16 || ec != std::errc() || p != v.data() + v.size())
      return malformed("exchange release: token " + quoted(v) + " is not 1..16 hex digits");
  }
  return Request{c};
}

std::variant<Request, ParseError> parse_identify(const Tokens& t) {
  constexpr std::string_view usage =
      "identify start axis=N record=/ABS/PATH.csv [amplitude_nm=A] [bias_nm=B] [band=LO..HI] [periods=P] "
      "[samples=N] [mode=locked|free] [seed=S] [excitation=multisine|odd_multisine|chirp] | identify abort [axis=N]";
  if (t.positional.size() < 2) return malformed("missing action; usage: " + std::string(usage));
  if (auto e = positional_count(t, 2, 2, usage)) return *e;
  IdentifyCommand c;
  const auto a = t.positional[1];
  if (a == "abort") {
    if (auto e = only_options(t, {"axis"}, "identify abort")) return *e;
    c.start = false;
    if (auto e = parse_axis(t, c.axis)) return *e;
    return Request{c};
  }
  if (a != "start") return malformed("identify: unknown action " + quoted(a) + "; usage: " + std::string(usage));
  if (auto e = only_options(t, {"axis", "record", "amplitude_nm", "bias_nm", "band", "periods", "samples", "mode", "seed",
                             "excitation"},
                            "identify start"))
    return *e;
  if (t.options.count("axis") == 0) return malformed("identify start: axis=N is required");
  if (t.options.count("record") == 0) return malformed("identify start: record=/ABS/PATH.csv is required");
  if (auto e = parse_axis(t, c.axis)) return *e;
  const auto p = t.options.at("record");
  if (p.empty() || p.front() != '/') return malformed("identify start: record must be an absolute path, not " + quoted(p));
  if (p.size() > kMaxPathBytes) return out_of_range("identify start: record path longer than " + std::to_string(kMaxPathBytes) + " bytes");
  if (p.back() == '/') return malformed("identify start: record " + quoted(p) + " names a directory");
  c.record_path = std::string(p);
  if (auto e = opt_double(t, "amplitude_nm", 0.0, kMaxTorqueNm, c.amplitude_nm)) return *e;
  if (!(c.amplitude_nm > 0.0)) return out_of_range("identify start: amplitude_nm must be above 0");
  if (auto e = opt_double(t, "bias_nm", -kMaxTorqueNm, kMaxTorqueNm, c.bias_nm)) return *e;
  if (std::abs(c.bias_nm) + c.amplitude_nm > kMaxTorqueNm)
    return out_of_range("identify start: |bias_nm| + amplitude_nm exceeds the torque bound");
  if (auto it = t.options.find("band"); it != t.options.end()) {
    const auto b = it->second;
    const auto dots = b.find("..");
    if (dots == std::string_view::npos) return malformed("identify start: band must be LO..HI (Hz), not " + quoted(b));
    if (auto e = parse_double("band LO", b.substr(0, dots), 0.0, kMaxFrequencyHz, c.f_lo_hz)) return *e;
    if (auto e = parse_double("band HI", b.substr(dots + 2), 0.0, kMaxFrequencyHz, c.f_hi_hz)) return *e;
    if (!(c.f_lo_hz > 0.0) || !(c.f_hi_hz > c.f_lo_hz))
      return out_of_range("identify start: band " + std::string(b) + " needs 0 < LO < HI");
  }
  if (auto it = t.options.find("periods"); it != t.options.end())
    if (auto e = parse_int("periods", it->second, 2, 1000, c.periods)) return *e;
  if (auto it = t.options.find("samples"); it != t.options.end())
    if (auto e = parse_int("samples", it->second, 64, 1000000, c.samples)) return *e;
  if (auto it = t.options.find("seed"); it != t.options.end())
    if (auto e = parse_int("seed", it->second, 0, 2147483647, c.seed)) return *e;
  if (auto it = t.options.find("mode"); it != t.options.end()) {
    if (it->second == "locked") c.locked = true;
    else if (it->second == "free") c.locked = false;
    else return malformed("identify start: mode must be locked or free, not " + quoted(it->second));
  }
  if (auto it = t.options.find("excitation"); it != t.options.end()) {
    if (it->second != "multisine" && it->second != "odd_multisine" && it->second != "chirp")
      return malformed("identify start: excitation must be multisine, odd_multisine or chirp, not " + quoted(it->second));
    c.excitation = std::string(it->second);
  }
  return Request{c};
}

std::variant<Request, ParseError> parse_report(const Tokens& t, bool stats) {
  const char* name = stats ? "stats" : "status";
  if (auto e = positional_count(t, 1, 2, std::string(name) + " [json]")) return *e;
  if (auto e = only_options(t, {}, name)) return *e;
  bool json = false;
  if (t.positional.size() == 2) {
    if (t.positional[1] != "json") return malformed(std::string(name) + ": unexpected argument " + quoted(t.positional[1]) + " (only 'json')");
    json = true;
  }
  if (stats) return Request{StatsRequest{json}};
  return Request{StatusRequest{json}};
}

}  // namespace

const char* to_string(ErrorKind kind) {
  auto i = static_cast<std::size_t>(kind);
  return i < std::size(kErrorNames) ? kErrorNames[i] : "internal";
}

std::optional<ErrorKind> error_kind_from_string(std::string_view name) {
  for (std::size_t i = 0; i < std::size(kErrorNames); ++i) {
    if (name == kErrorNames[i]) return static_cast<ErrorKind>(i);
  }
  return std::nullopt;
}

std::variant<Request, ParseError> parse_request(std::string_view line) {
  try {
    auto tv = tokenize(line);
    if (auto* e = std::get_if<ParseError>(&tv)) return *e;
    const Tokens& t = std::get<Tokens>(tv);
    auto cmd = t.positional[0];
    if (cmd == "ping") {
      if (auto e = positional_count(t, 1, 1, "ping")) return *e;
      if (auto e = only_options(t, {}, "ping")) return *e;
      return Request{PingRequest{}};
    }
    if (cmd == "status") return parse_report(t, false);
    if (cmd == "stats") return parse_report(t, true);
    if (cmd == "afc") return parse_afc(t);
    if (cmd == "reference") return parse_reference(t);
    if (cmd == "gain") return parse_gain(t);
    if (cmd == "record") return parse_record(t);
    if (cmd == "fault") return parse_fault(t);
    if (cmd == "identify") return parse_identify(t);
    if (cmd == "exchange") return parse_exchange(t);
    if (cmd == "tare") return parse_tare(t);
    return malformed("unknown command " + quoted(cmd) +
                     " (commands: ping, status, stats, afc, reference, gain, record, fault, identify, exchange, tare)");
  } catch (const std::exception& e) {
    return ParseError{ErrorKind::internal, std::string("parser: ") + e.what()};
  }
}

}  // namespace hdtorque::ctl
