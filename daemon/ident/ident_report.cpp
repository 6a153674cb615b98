#include "daemon/ident/ident_report.h"

#include "daemon/control/design.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace hdtorque::ident {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string g17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string g6(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string quoted(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (c == '\n') {
      o += "\\n";
      continue;
    }
    o += c;
  }
  return o + "\"";
}

std::string flow(const std::vector<double>& v, bool full) {
  std::string o = "[";
  for (std::size_t i = 0; i < v.size(); ++i) o += (i ? ", " : "") + (full ? g17(v[i]) : g6(v[i]));
  return o + "]";
}

}  // namespace

IdentResult identify_from_record(const IdentRecord& rec, const FitOptions& fit_opt, const FrfOptions& frf_opt) {
  IdentResult r;
  r.axis = rec.axis;
  r.mode = rec.mode;
  r.fit_options = fit_opt;
  r.frf = estimate_frf(rec, frf_opt);
  const auto t0 = std::chrono::steady_clock::now();
  r.fit = fit_plant(r.frf, fit_opt);
  r.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// The design step's proposal for the fitted model, as YAML (comments + `controller:` section).
std::string proposed_controller(const IdentResult& r, const DesignContext& d) {
  std::ostringstream o;
  try {
    control::DesignRequest req;
    req.plant = r.fit.model;
    req.period_s = r.frf.period_s;
    req.loop_delay_cycles = static_cast<double>(r.frf.loop_delay_cycles);
    req.torque_limit_nm = d.torque_limit_nm;
    req.harmonics = d.harmonics;
    const control::DesignProposal p = control::design_controller(req);
    o << "# designed for a torque limit of " << g6(d.torque_limit_nm) << " Nm and harmonics";
    for (int h : d.harmonics) o << " " << h;
    o << "; 'hdtorquectl design --model THIS_FILE --axis NAME' redoes it for an axis' configuration\n";
    for (const auto& n : p.notes) o << "# design: " << n << "\n";
    o << "# AFC check (dob): " << p.dob.describe() << "\n";
    o << "# AFC check (conventional): " << p.conventional.describe() << "\n";
    o << control::controller_yaml(p);
  } catch (const std::exception& e) {
    o << "# no controller proposed: " << e.what() << "\n";
  }
  return o.str();
}

std::string result_yaml(const IdentResult& r, const std::string& record_path, const DesignContext& design) {
  std::ostringstream o;
  o << "# hdtorque-ident result. plant_model is P(s) = num(s)/den(s) (descending powers of s), the\n"
       "# continuous model of torque command -> sensor torque; it is read as is as controller.plant_model.\n";
  o << "plant_model:\n";
  o << "  num: " << flow(r.fit.model.num, true) << "\n";
  o << "  den: " << flow(r.fit.model.den, true) << "\n";
  o << "fit:\n";
  o << "  record: " << quoted(record_path) << "\n";
  o << "  axis: " << quoted(r.axis) << "\n";
  o << "  mode: " << quoted(r.mode) << "\n";
  o << "  period_s: " << g17(r.frf.period_s) << "\n";
  o << "  loop_delay_cycles: " << r.frf.loop_delay_cycles << "\n";
  o << "  periods_averaged: " << r.frf.periods_used << "\n";
  o << "  num_order: " << r.fit_options.num_order << "\n";
  o << "  den_order: " << r.fit_options.den_order << "\n";
  o << "  dc_gain: " << g6(r.fit.dc_gain) << "\n";
  o << "  dc_gain_std: " << g6(r.fit.dc_gain_std) << "\n";
  o << "  rms_error: " << g6(r.fit.rms_error) << "   # rms of |H_fit - H| / |H| over the usable lines\n";
  o << "  weighted_cost: " << g6(r.fit.weighted_cost) << "   # sum |H_fit - H|^2 / sigma^2\n";
  o << "  reduced_cost: " << g6(r.fit.reduced_cost) << "   # weighted_cost / (2 lines - parameters)\n";
  o << "  iterations: " << r.fit.iterations << "\n";
  o << "  fit_seconds: " << g6(r.fit_seconds) << "\n";
  o << "  modes:";
  if (r.fit.modes.empty()) o << " []";
  o << "\n";
  for (const auto& m : r.fit.modes)
    o << "    - {wn_rad_s: " << g6(m.wn_rad_s) << ", zeta: " << g6(m.zeta) << ", f_hz: " << g6(m.wn_rad_s / (2 * kPi))
      << ", wn_std: " << g6(m.wn_std) << ", zeta_std: " << g6(m.zeta_std) << "}\n";
  o << "  real_poles_rad_s: " << flow(r.fit.real_poles, false) << "\n";
  int total = static_cast<int>(r.frf.lines.size());
  o << "  lines_used: " << r.frf.usable_count() << "\n";
  o << "  lines_total: " << total << "\n";
  double flo = 0, fhi = 0;
  bool any = false;
  for (const auto& l : r.frf.lines)
    if (l.usable) {
      if (!any) flo = l.f_hz;
      fhi = l.f_hz;
      any = true;
    }
  o << "  used_band_hz: [" << g6(flo) << ", " << g6(fhi) << "]\n";
  o << "  unusable_lines:";
  if (r.frf.usable_count() == total) o << " []";
  o << "\n";
  for (const auto& l : r.frf.lines)
    if (!l.usable) o << "    - {f_hz: " << g6(l.f_hz) << ", bin: " << l.bin << ", why: " << quoted(l.why) << "}\n";
  o << kControllerMarker << "\n";
  if (design.enabled) o << proposed_controller(r, design);
  return o.str();
}

void write_result_yaml(const std::string& path, const IdentResult& r, const std::string& record_path,
                       const DesignContext& design) {
  std::ofstream f(path);
  if (!f) throw IdentError(path + ": cannot open for writing");
  f << result_yaml(r, record_path, design);
  f.flush();
  if (!f) throw IdentError(path + ": write failed");
}

void write_frf_csv(const std::string& path, const IdentResult& r) {
  std::ofstream f(path);
  if (!f) throw IdentError(path + ": cannot open for writing");
  f << "f_hz,bin,usable,h_re,h_im,h_mag_db,h_phase_deg,h_std,snr_db,coherence,fit_re,fit_im,fit_mag_db,fit_phase_deg\n";
  for (const auto& l : r.frf.lines) {
    const auto h = sampled_response(r.fit.model, 2 * kPi * l.f_hz, r.frf.period_s, r.frf.loop_delay_cycles);
    auto db = [](std::complex<double> c) { return 20.0 * std::log10(std::max(std::abs(c), 1e-300)); };
    auto deg = [](std::complex<double> c) { return std::arg(c) * 180.0 / kPi; };
    f << g17(l.f_hz) << ',' << l.bin << ',' << (l.usable ? 1 : 0) << ',' << g17(l.h.real()) << ',' << g17(l.h.imag())
      << ',' << g17(db(l.h)) << ',' << g17(deg(l.h)) << ',' << g17(l.h_std) << ',' << g17(l.snr_db) << ','
      << g17(l.coherence) << ',' << g17(h.real()) << ',' << g17(h.imag()) << ',' << g17(db(h)) << ',' << g17(deg(h))
      << '\n';
  }
  f.flush();
  if (!f) throw IdentError(path + ": write failed");
}

std::string summary_text(const IdentResult& r) {
  std::ostringstream o;
  o << "axis " << (r.axis.empty() ? "?" : r.axis) << " (" << r.mode << "), " << r.frf.periods_used
    << " periods averaged, " << r.frf.usable_count() << " of " << r.frf.lines.size() << " lines used\n";
  for (std::size_t i = 0; i < r.fit.modes.size(); ++i) {
    const auto& m = r.fit.modes[i];
    o << "  mode " << i + 1 << ": wn = " << g6(m.wn_rad_s) << " +- " << g6(m.wn_std) << " rad/s ("
      << g6(m.wn_rad_s / (2 * kPi)) << " Hz), zeta = " << g6(m.zeta) << " +- " << g6(m.zeta_std) << "\n";
  }
  if (!r.fit.real_poles.empty()) o << "  real poles: " << flow(r.fit.real_poles, false) << " rad/s\n";
  o << "  DC gain " << g6(r.fit.dc_gain) << " +- " << g6(r.fit.dc_gain_std) << ", rms relative error " << g6(100.0 * r.fit.rms_error) << " %, "
    << r.fit.iterations << " iterations, " << g6(1e3 * r.fit_seconds) << " ms\n";
  return o.str();
}

}  // namespace hdtorque::ident
