// Text and JSON rendering of the control socket's reports (non-RT). JSON is written by hand: objects
// with fixed keys, numbers as %.9g (non-finite -> null), strings escaped per RFC 8259.
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <string>

#include "daemon/ctl/control_render.h"

#include "daemon/ctl/json_reader.h"

namespace hdtorque::ctl {

namespace {

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "nan";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string u64(std::uint64_t v) { return std::to_string(v); }

std::string hex4(std::uint16_t v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%04X", static_cast<unsigned>(v));
  return buf;
}

std::string boolean(bool b) { return b ? "true" : "false"; }

// Small JSON object builder: appends "key":value pairs with commas.
class Obj {
 public:
  Obj& raw(std::string_view key, const std::string& value) {
    out_ += first_ ? "" : ",";
    first_ = false;
    out_ += json_quote(key);
    out_ += ':';
    out_ += value;
    return *this;
  }
  Obj& str(std::string_view key, std::string_view value) { return raw(key, json_quote(value)); }
  Obj& d(std::string_view key, double v) { return raw(key, num(v)); }
  Obj& i(std::string_view key, std::int64_t v) { return raw(key, std::to_string(v)); }
  Obj& u(std::string_view key, std::uint64_t v) { return raw(key, u64(v)); }
  Obj& b(std::string_view key, bool v) { return raw(key, boolean(v)); }
  std::string done() { return "{" + out_ + "}"; }

 private:
  std::string out_;
  bool first_ = true;
};

template <typename T, typename F>
std::string array(const std::vector<T>& items, F&& each) {
  std::string out = "[";
  for (std::size_t k = 0; k < items.size(); ++k) {
    if (k != 0) out += ',';
    out += each(items[k]);
  }
  return out + "]";
}

std::string latency_json(const LatencyReport& l) {
  return Obj().d("min_us", l.min_us).d("avg_us", l.avg_us).d("p99_us", l.p99_us).d("max_us", l.max_us).done();
}

std::string cycle_json(const CycleReport& c) {
  return Obj()
      .d("period_us", c.period_us)
      .u("cycles", c.cycles)
      .u("overruns", c.overruns)
      .u("missed_tpdos", c.missed_tpdos)
      .u("ring_drops", c.ring_drops)
      .u("bus_errors", c.bus_errors)
      .u("tx_dropped", c.tx_dropped)
      .raw("wakeup_lateness", latency_json(c.wakeup))
      .raw("turnaround", latency_json(c.turnaround))
      .done();
}

std::string latency_text(const char* what, const LatencyReport& l) {
  return std::string("  ") + what + " [us]: min " + fixed(l.min_us, 1) + "  avg " + fixed(l.avg_us, 1) + "  p99 " +
         fixed(l.p99_us, 1) + "  max " + fixed(l.max_us, 1) + "\n";
}

std::string cycle_text(const CycleReport& c) {
  std::string s = "cycle: period " + fixed(c.period_us, 0) + " us, " + u64(c.cycles) + " cycles, overruns " +
                  u64(c.overruns) + ", missed TPDOs " + u64(c.missed_tpdos) + ", ring drops " + u64(c.ring_drops) +
                  ", bus errors " + u64(c.bus_errors) + ", tx dropped " + u64(c.tx_dropped) + "\n";
  s += latency_text("wake-up lateness", c.wakeup);
  s += latency_text("SYNC->RPDO turnaround", c.turnaround);
  return s;
}

std::string or_unknown(const std::string& s) { return s.empty() ? "unknown" : s; }

}  // namespace

// "running (locked), period 2 of 4, samples 4100 of 10000, record /x.csv" and the like.
std::string render_ident_text(const IdentStatus& d) {
  std::string s = or_unknown(d.state);
  if (d.state == "idle" || d.state.empty()) return s + (d.hold ? ", holding zero torque (fault reset resumes)" : "");
  if (!d.mode.empty()) s += " (" + d.mode + ")";
  if (d.settling) s += ", settling";
  else s += ", period " + std::to_string(d.period) + " of " + std::to_string(d.periods);
  s += ", samples " + u64(d.samples) + " of " + u64(d.total_samples);
  if (!d.stop_reason.empty()) s += ", stop reason: " + d.stop_reason;
  if (!d.record_path.empty()) s += ", record " + d.record_path;
  if (!d.error.empty()) s += ", error: " + d.error;
  if (d.hold) s += ", holding zero torque (fault reset resumes)";
  return s;
}

std::string json_quote(std::string_view text) {
  std::string out = "\"";
  for (char ch : text) {
    auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += ch;  // UTF-8 passes through unchanged
        }
    }
  }
  return out + "\"";
}

std::string render_status_text(const StatusReport& r) {
  std::string s = "hdtorqued " + (r.version.empty() ? std::string("?") : r.version) + "  state " +
                  or_unknown(r.daemon_state) + "  interface " + or_unknown(r.interface) + "  up " +
                  fixed(r.uptime_s, 1) + " s\n";
  s += cycle_text(r.cycle);
  if (r.axes.empty()) s += "axes: none reported\n";
  for (const auto& a : r.axes) {
    s += "axis " + std::to_string(a.index) + " (node " + std::to_string(a.node_id) +
         (a.name.empty() ? "" : ", " + a.name) + "): NMT " + or_unknown(a.nmt_state) + ", CiA 402 " +
         or_unknown(a.cia402_state) + " (statusword " + hex4(a.statusword) + "), ";
    if (a.fault) {
      s += "FAULT " + hex4(a.fault_code) + (a.fault_text.empty() ? "" : " " + a.fault_text) + "\n";
    } else {
      s += "no fault\n";
    }
    s += "  " + (a.controlling ? std::string("controlling") : "not controlling") +
         (a.phase.empty() ? "" : " (" + a.phase + ")") +
         (a.waiting_for.empty() ? "" : ", waiting for " + a.waiting_for) + "\n";
    s += "  last error: " + (a.last_error.empty() ? std::string("none") : a.last_error) + "\n";
    s += "  reference " + or_unknown(a.reference_kind) + " " + fixed(a.reference_nm, 3) + " Nm   y " +
         fixed(a.torque_nm, 3) + " Nm   u " + fixed(a.command_nm, 3) + " Nm   theta_m " + fixed(a.theta_m_rad, 2) +
         " rad   omega_m " + fixed(a.omega_m_rad_s, 2) + " rad/s\n";
    s += "  torque scaling " + (a.torque_step_nm > 0 ? fixed(a.torque_step_nm, 6) + " Nm" : std::string("unknown")) +
         " per 0x6071 step   tare " + fixed(a.tare_nm, 4) + " Nm" +
         (a.torque_actual_nm ? "   torque actual 0x6077 " + fixed(*a.torque_actual_nm, 3) + " Nm" : std::string()) + "\n";
    s += "  AFC " + or_unknown(a.afc_kind) + (a.afc_state.empty() ? "" : " " + a.afc_state) + ", guard events " +
         u64(a.guard_events) + "\n";
    s += "  identification: " + render_ident_text(a.identification) + "\n";
    if (a.exchange.active) {
      s += "  exchange " + a.exchange.path + ": source " + or_unknown(a.exchange.source) + ", client pid " +
           (a.exchange.client_pid ? std::to_string(a.exchange.client_pid) : std::string("none")) + ", to_held " +
           u64(a.exchange.to_held) + ", to_safe " + u64(a.exchange.to_safe) + ", to_external " +
           u64(a.exchange.to_external) + ", accepted " + u64(a.exchange.accepted) + ", rejected";
      for (const auto& [why, n] : a.exchange.rejected) s += " " + why + " " + u64(n);
      s += "\n";
    }
    for (const auto& h : a.harmonics) {
      s += "    harmonic " + std::to_string(h.harmonic) + ": gain " + fixed(h.gain, 3) + "  amplitude " +
           fixed(h.amplitude_nm, 4) + " Nm  (cos " + fixed(h.cos_nm, 4) + ", sin " + fixed(h.sin_nm, 4) + ")" +
           (h.frozen ? "  FROZEN" : "") + "\n";
    }
  }
  if (r.recording) {
    s += "recording: " + r.record_path + " (" + u64(r.record_rows) + " rows)\n";
  } else {
    s += "recording: off\n";
  }
  s += "faults seen: " + u64(r.faults_total) + "\n";
  for (const auto& f : r.recent_faults) {
    s += "  " + fixed(f.t_s, 3) + " s  " + (f.axis < 0 ? std::string("bus") : "axis " + std::to_string(f.axis)) +
         "  " + or_unknown(f.source) + "  " + hex4(f.code) + (f.text.empty() ? "" : "  " + f.text) + "\n";
  }
  return s;
}

std::string render_status_json(const StatusReport& r) {
  auto axes = array(r.axes, [](const AxisStatus& a) {
    auto harmonics = array(a.harmonics, [](const HarmonicStatus& h) {
      return Obj()
          .i("harmonic", h.harmonic)
          .d("gain", h.gain)
          .d("amplitude_nm", h.amplitude_nm)
          .d("cos_nm", h.cos_nm)
          .d("sin_nm", h.sin_nm)
          .b("frozen", h.frozen)
          .done();
    });
    return Obj()
        .i("index", a.index)
        .i("node_id", a.node_id)
        .str("name", a.name)
        .str("nmt_state", a.nmt_state)
        .str("cia402_state", a.cia402_state)
        .i("statusword", a.statusword)
        .raw("fault", Obj().b("active", a.fault).i("code", a.fault_code).str("text", a.fault_text).done())
        .raw("afc", Obj().str("kind", a.afc_kind).str("state", a.afc_state).u("guard_events", a.guard_events)
                        .raw("harmonics", harmonics).done())
        .raw("reference", Obj().str("kind", a.reference_kind).d("value_nm", a.reference_nm).done())
        .d("torque_nm", a.torque_nm)
        .d("command_nm", a.command_nm)
        .d("theta_m_rad", a.theta_m_rad)
        .d("omega_m_rad_s", a.omega_m_rad_s)
        .d("torque_step_nm", a.torque_step_nm)
        .d("tare_nm", a.tare_nm)
        .raw("torque_actual_nm", a.torque_actual_nm ? num(*a.torque_actual_nm) : std::string("null"))
        .raw("identification", Obj()
                                   .str("state", a.identification.state)
                                   .str("mode", a.identification.mode)
                                   .i("period", a.identification.period)
                                   .i("periods", a.identification.periods)
                                   .b("settling", a.identification.settling)
                                   .u("samples", a.identification.samples)
                                   .u("total_samples", a.identification.total_samples)
                                   .str("stop_reason", a.identification.stop_reason)
                                   .str("record_path", a.identification.record_path)
                                   .str("error", a.identification.error)
                                   .b("hold", a.identification.hold)
                                   .done())
        .raw("exchange", [&a] {
          if (!a.exchange.active) return std::string("null");
          Obj rej;
          for (const auto& [why, n] : a.exchange.rejected) rej.u(why, n);
          return Obj()
              .str("path", a.exchange.path)
              .str("source", a.exchange.source)
              .u("client_pid", a.exchange.client_pid)
              .u("to_held", a.exchange.to_held)
              .u("to_safe", a.exchange.to_safe)
              .u("to_external", a.exchange.to_external)
              .u("accepted", a.exchange.accepted)
              .raw("rejected", rej.done())
              .u("slew_limited", a.exchange.slew_limited)
              .done();
        }())
        .str("phase", a.phase)
        .b("controlling", a.controlling)
        .str("waiting_for", a.waiting_for)
        .str("last_error", a.last_error)
        .done();
  });
  auto faults = array(r.recent_faults, [](const FaultRecord& f) {
    return Obj().d("t_s", f.t_s).i("axis", f.axis).str("source", f.source).i("code", f.code).str("text", f.text).done();
  });
  return Obj()
             .str("daemon_state", r.daemon_state)
             .str("version", r.version)
             .str("interface", r.interface)
             .d("uptime_s", r.uptime_s)
             .raw("cycle", cycle_json(r.cycle))
             .raw("axes", axes)
             .raw("recording", Obj().b("active", r.recording).str("path", r.record_path).u("rows", r.record_rows).done())
             .u("faults_total", r.faults_total)
             .raw("recent_faults", faults)
             .done() +
         "\n";
}

std::string render_stats_text(const StatsReport& r) {
  std::string s = cycle_text(r.cycle);
  for (const auto& h : r.histograms) {
    std::uint64_t total = 0, peak = 0;
    for (auto c : h.counts) {
      total += c;
      if (c > peak) peak = c;
    }
    s += "histogram " + h.name + " [" + h.unit + "], " + u64(total) + " samples\n";
    for (std::size_t k = 0; k < h.counts.size(); ++k) {
      std::string label;
      if (k < h.upper_edges.size()) {
        label = "<= " + fixed(h.upper_edges[k], 1);
      } else if (!h.upper_edges.empty()) {
        label = " > " + fixed(h.upper_edges.back(), 1);
      } else {
        label = "all";
      }
      while (label.size() < 12) label.insert(label.begin(), ' ');
      const auto width = peak == 0 ? 0 : static_cast<std::size_t>((h.counts[k] * 40 + peak - 1) / peak);
      std::string count = u64(h.counts[k]);
      while (count.size() < 12) count.insert(count.begin(), ' ');
      s += "  " + label + " " + count + " " + std::string(width, '#') + "\n";
    }
  }
  if (!r.counters.empty()) s += "counters:\n";
  for (const auto& c : r.counters) s += "  " + c.name + " " + u64(c.value) + "\n";
  return s;
}

std::string render_stats_json(const StatsReport& r) {
  auto hist = array(r.histograms, [](const Histogram& h) {
    return Obj()
        .str("name", h.name)
        .str("unit", h.unit)
        .raw("upper_edges", array(h.upper_edges, [](double e) { return num(e); }))
        .raw("counts", array(h.counts, [](std::uint64_t c) { return u64(c); }))
        .done();
  });
  Obj counters;
  for (const auto& c : r.counters) counters.u(c.name, c.value);
  return Obj().raw("cycle", cycle_json(r.cycle)).raw("histograms", hist).raw("counters", counters.done()).done() +
         "\n";
}

Result<StatusReport> read_status_json(std::string_view json) {
  const Result<JsonValue> doc = parse_json(json);
  if (!doc) return Failure{doc.message()};
  if (doc->type() != JsonValue::Type::object || doc->get("axes").type() != JsonValue::Type::array) {
    return Failure{"JSON: not a status report (no axes)"};
  }
  StatusReport r;
  r.daemon_state = doc->get("daemon_state").as_string();
  r.version = doc->get("version").as_string();
  r.interface = doc->get("interface").as_string();
  for (const JsonValue& a : doc->get("axes").items()) {
    AxisStatus s;
    s.index = static_cast<int>(a.get("index").as_number(-1));
    s.node_id = static_cast<int>(a.get("node_id").as_number());
    s.name = a.get("name").as_string();
    s.phase = a.get("phase").as_string();
    const JsonValue& d = a.get("identification");
    s.identification.state = d.get("state").as_string();
    s.identification.mode = d.get("mode").as_string();
    s.identification.period = static_cast<int>(d.get("period").as_number());
    s.identification.periods = static_cast<int>(d.get("periods").as_number());
    s.identification.settling = d.get("settling").as_bool();
    s.identification.samples = static_cast<std::uint64_t>(d.get("samples").as_number());
    s.identification.total_samples = static_cast<std::uint64_t>(d.get("total_samples").as_number());
    s.identification.stop_reason = d.get("stop_reason").as_string();
    s.identification.record_path = d.get("record_path").as_string();
    s.identification.error = d.get("error").as_string();
    s.identification.hold = d.get("hold").as_bool();
    r.axes.push_back(std::move(s));
  }
  return r;
}

}  // namespace hdtorque::ctl
