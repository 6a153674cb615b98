// Fuzz target control_request: the control-socket request parser and server-side request handling
// (daemon/ctl: parse_request, serve_request_line, the text and JSON renderers), as a local user of
// hdtorquectl — or anything that can write to the socket — could exercise them.
//
// Input: byte 0 = flags for the fake daemon's answers (bit 0: handler throws, bit 1: messages carry
// the fuzzed text, bit 2: reports carry non-finite numbers); the rest is one request line (newlines
// inside it are fed as they are; the server strips only the final one) and, after a 0x00 byte, the
// text the fake daemon puts into its reports and messages (names, fault texts, paths).
// Properties besides "no crash, no UB, no exception":
//   - a request that parse_request refuses never reaches the handler, and is answered with exactly
//     one line "ERR malformed|range ..." ;
//   - a request it accepts reaches the handler at most once, with every value in its documented
//     range (finite numbers, axis 0..127, harmonic 1..64, gain 0..1e6, absolute record path);
//   - every response is payload lines starting with '|' followed by exactly one status line
//     "OK..." or "ERR <kind> ...", whatever the daemon's strings contain;
//   - JSON reports are valid RFC 8259 JSON whatever the strings and numbers in them.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>

#include "daemon/ctl/control_render.h"
#include "daemon/ctl/control_server.h"
#include "tests/fuzz/fuzz_input.h"
#include "tests/fuzz/json_check.h"

namespace ctl = hdtorque::ctl;

namespace {

bool finite_in(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }
bool axis_ok(const std::optional<int>& a) { return !a || (*a >= 0 && *a <= ctl::kMaxAxis); }

class FakeDaemon : public ctl::ControlHandler {
 public:
  bool throws = false;
  bool odd_numbers = false;
  std::string text;
  int calls = 0;

  ctl::StatusReport status_non_rt() override {
    enter();
    ctl::StatusReport r;
    r.daemon_state = text;
    r.version = text;
    r.interface = text;
    r.uptime_s = num(12.5);
    ctl::AxisStatus a;
    a.name = text;
    a.nmt_state = text;
    a.cia402_state = text;
    a.fault_text = text;
    a.afc_kind = text;
    a.afc_state = text;
    a.reference_kind = text;
    a.torque_nm = num(-3.25);
    a.reference_nm = num(1e300);
    a.harmonics.push_back({2, num(100.0), num(0.5), num(0.3), num(-0.4), true});
    r.axes.push_back(a);
    r.axes.push_back(ctl::AxisStatus{});
    r.record_path = text;
    r.cycle.wakeup.max_us = num(7.0);
    r.recent_faults.push_back({num(1.0), 0, text, 0x2310, text});
    return r;
  }
  ctl::StatsReport stats_non_rt() override {
    enter();
    ctl::StatsReport s;
    s.cycle.period_us = num(1000.0);
    s.histograms.push_back({text, text, {num(1.0), 2.0, num(4.0)}, {1, 2, 3, 4}});
    s.histograms.push_back({"empty", "us", {}, {}});
    s.counters.push_back({text, 42});
    return s;
  }
  ctl::CommandResult afc_non_rt(const ctl::AfcCommand& c) override {
    enter();
    FUZZ_CHECK(axis_ok(c.axis));
    return answer();
  }
  ctl::CommandResult reference_non_rt(const ctl::ReferenceCommand& c) override {
    enter();
    FUZZ_CHECK(axis_ok(c.axis));
    FUZZ_CHECK(std::isfinite(c.value_nm) && std::isfinite(c.at_s) && std::isfinite(c.amplitude_nm) &&
               std::isfinite(c.frequency_hz) && std::isfinite(c.offset_nm) && std::isfinite(c.ratio));
    FUZZ_CHECK(!c.from_nm || std::isfinite(*c.from_nm));
    FUZZ_CHECK(std::fabs(c.value_nm) <= ctl::kMaxTorqueNm && std::fabs(c.amplitude_nm) <= ctl::kMaxTorqueNm);
    FUZZ_CHECK(c.at_s >= 0.0 && c.at_s <= ctl::kMaxDelayS);
    FUZZ_CHECK(c.frequency_hz >= 0.0 && c.frequency_hz <= ctl::kMaxFrequencyHz);
    if (c.kind == ctl::ReferenceKind::gravity) FUZZ_CHECK(c.ratio != 0.0);
    return answer();
  }
  ctl::CommandResult gain_non_rt(const ctl::GainCommand& c) override {
    enter();
    FUZZ_CHECK(axis_ok(c.axis));
    FUZZ_CHECK(c.harmonic >= 1 && c.harmonic <= ctl::kMaxHarmonic);
    FUZZ_CHECK(finite_in(c.gain, 0.0, ctl::kMaxGain));
    return answer();
  }
  ctl::CommandResult record_non_rt(const ctl::RecordCommand& c) override {
    enter();
    if (c.start) {
      FUZZ_CHECK(!c.path.empty() && c.path.front() == '/' && c.path.back() != '/');
      FUZZ_CHECK(c.path.size() <= ctl::kMaxPathBytes);
    }
    return answer();
  }
  ctl::CommandResult fault_reset_non_rt(const ctl::FaultResetCommand& c) override {
    enter();
    FUZZ_CHECK(axis_ok(c.axis));
    return answer();
  }

 private:
  void enter() {
    ++calls;
    if (throws) throw std::runtime_error(text);
  }
  double num(double v) const { return odd_numbers ? std::numeric_limits<double>::quiet_NaN() : v; }
  ctl::CommandResult answer() const {
    return text.size() % 2 ? ctl::CommandResult::success(text) : ctl::CommandResult::fail(ctl::ErrorKind::state, text);
  }
};

// Payload lines "|..." then one status line; returns the status line.
std::string_view check_response(std::string_view resp) {
  FUZZ_CHECK(!resp.empty() && resp.back() == '\n');
  std::string_view status;
  std::size_t start = 0;
  while (start < resp.size()) {
    const std::size_t nl = resp.find('\n', start);
    FUZZ_CHECK(nl != std::string_view::npos);
    const std::string_view line = resp.substr(start, nl - start);
    start = nl + 1;
    if (start < resp.size()) {
      FUZZ_CHECK(!line.empty() && line.front() == '|');
    } else {
      status = line;
    }
  }
  const bool ok = status == "OK" || status.substr(0, 3) == "OK ";
  bool err = false;
  if (status.substr(0, 4) == "ERR ") {
    std::string_view rest = status.substr(4);
    const auto sp = rest.find(' ');
    err = ctl::error_kind_from_string(rest.substr(0, sp)).has_value();
  }
  FUZZ_CHECK(ok || err);
  return status;
}

std::string payload_text(std::string_view resp) {
  std::string out;
  std::size_t start = 0;
  while (start < resp.size()) {
    const std::size_t nl = resp.find('\n', start);
    const std::string_view line = resp.substr(start, nl - start);
    start = nl + 1;
    if (!line.empty() && line.front() == '|') {
      out += line.substr(1);
      out += '\n';
    }
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  const std::uint8_t flags = in.u8();
  const std::string_view rest = in.rest_as_text();
  const std::size_t split = rest.find('\0');
  const std::string_view line = rest.substr(0, split);
  FakeDaemon daemon;
  daemon.throws = (flags & 1u) != 0;
  daemon.odd_numbers = (flags & 4u) != 0;
  if ((flags & 2u) != 0 && split != std::string_view::npos) daemon.text = std::string(rest.substr(split + 1));

  const auto parsed = ctl::parse_request(line);
  const std::string resp = ctl::serve_request_line(line, daemon);
  const std::string_view status = check_response(resp);
  if (const auto* e = std::get_if<ctl::ParseError>(&parsed)) {
    FUZZ_CHECK(daemon.calls == 0);
    FUZZ_CHECK(e->kind == ctl::ErrorKind::malformed || e->kind == ctl::ErrorKind::range);
    FUZZ_CHECK(status.substr(0, 4) == "ERR ");
    FUZZ_CHECK(resp.find('|') != 0);
  } else {
    FUZZ_CHECK(daemon.calls <= 1);
    const auto& req = std::get<ctl::Request>(parsed);
    const bool json = (std::holds_alternative<ctl::StatusRequest>(req) && std::get<ctl::StatusRequest>(req).json) ||
                      (std::holds_alternative<ctl::StatsRequest>(req) && std::get<ctl::StatsRequest>(req).json);
    if (json && !daemon.throws) FUZZ_CHECK(hdtorque::fuzz::json_valid(payload_text(resp)));
  }
  // The quoting used in every JSON report, on its own.
  FUZZ_CHECK(hdtorque::fuzz::json_valid(ctl::json_quote(daemon.text)));
  FUZZ_CHECK(hdtorque::fuzz::json_valid(ctl::json_quote(line)));
  return 0;
}
