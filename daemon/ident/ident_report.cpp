#include "daemon/ident/ident_report.h"

#include "daemon/design/design.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numeric>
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

IdentResult identify_from_record(const IdentRecord& rec, const FitOptions& fit_opt, const FrfOptions& frf_opt,
                                 const DistortionOptions& dist_opt) {
  IdentResult r;
  r.axis = rec.axis;
  r.amplitude_nm = rec.excitation.amplitude_nm;
  r.mode = rec.mode;
  r.fit_options = fit_opt;
  r.frf = estimate_frf(rec, frf_opt);
  r.distortion = estimate_distortion(rec, dist_opt);
  // The odd detection lines measure the odd-order distortion that also lies on the excited lines
  // (deterministic, so not in the period-to-period spread): it is added to each line's variance, so
  // the fit weighs the best linear approximation by its real uncertainty.
  if (r.distortion.available) {
    for (auto& l : r.frf.lines) {
      if (std::abs(l.h) == 0.0) continue;
      for (const auto& b : r.distortion.bands) {
        const bool last = &b == &r.distortion.bands.back();
        if (l.f_hz < b.f_lo_hz * (1.0 - 1e-12) || (last ? l.f_hz > b.f_hi_hz * (1.0 + 1e-12) : l.f_hz >= b.f_hi_hz))
          continue;
        const double var_nl = b.odd_detected ? std::max(0.0, b.odd_nm * b.odd_nm - b.noise_nm * b.noise_nm) : 0.0;
        double level = 0.0;
        for (const auto& dl : r.distortion.lines)
          if (dl.bin == l.bin) level = dl.level_nm;
        if (var_nl > 0.0 && level > 0.0) {
          const double add = std::sqrt(var_nl) * std::abs(l.h) / level;
          l.h_std = std::sqrt(l.h_std * l.h_std + add * add);
        }
        break;
      }
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  r.fit = fit_plant(r.frf, fit_opt);
  r.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

std::string parse_resonance_band(const std::string& text, DesignContext& d) {
  const std::size_t comma = text.find(',');
  const std::string why = "'" + text + "' is not LO,HI with 0.5 <= LO <= 1 <= HI <= 2 (factors of the identified first resonance, e.g. 1,1.2)";
  if (comma == std::string::npos) return why;
  const std::string a = text.substr(0, comma), b = text.substr(comma + 1);
  char* end = nullptr;
  const double lo = std::strtod(a.c_str(), &end);
  if (a.empty() || end != a.c_str() + a.size()) return why;
  const double hi = std::strtod(b.c_str(), &end);
  if (b.empty() || end != b.c_str() + b.size()) return why;
  if (!(lo >= 0.5 && lo <= 1.0 && hi >= 1.0 && hi <= 2.0)) return why;
  d.resonance_band_lo = lo;
  d.resonance_band_hi = hi;
  return {};
}

void add_resonance_band(const DesignContext& d, const control::ContinuousTf& nominal, const std::string& label,
                        std::vector<control::ContinuousTf>& models, std::vector<std::string>& labels) {
  if (!(d.resonance_band_hi > d.resonance_band_lo) && d.resonance_band_lo == 1.0) return;
  const double span = d.resonance_band_hi - d.resonance_band_lo;
  const int steps = std::max(1, static_cast<int>(std::ceil(span / 0.05 - 1e-9)));
  for (int i = 0; i <= steps; ++i) {
    const double f = d.resonance_band_lo + span * i / steps;
    if (std::abs(f - 1.0) < 1e-9) continue;
    models.push_back(control::perturb_mode(nominal, 0, f, 1.0));
    labels.push_back(label + " with the first resonance x" + g6(f));
  }
}

RobustDesign design_for_models(const control::DesignRequest& req, const std::vector<control::ContinuousTf>& models,
                               const std::vector<std::string>& labels) {
  RobustDesign out;
  out.proposal = control::design_controller(req);
  control::ControllerConfig& cfg = out.proposal.config;
  out.ok = true;
  for (control::AfcMode md : {control::AfcMode::dob, control::AfcMode::conventional}) {
    const char* name = control::to_string(md);
    int scalings = 0;
    std::vector<control::AfcStabilityReport> reps;
    std::size_t failing = 0;
    auto scale = [&]() {
      for (auto& h : cfg.afc.harmonics) {
        double& g = md == control::AfcMode::dob ? h.gain_dob : h.gain_conventional;
        g = control::round_gain_3(0.9 * g);
      }
      ++scalings;
    };
    // Model by model: scale until that one passes; then every model once more (a pass that a later
    // scaling undid is caught there), at most 60 scalings in all.
    for (int round = 0; round < 4; ++round) {
      for (const auto& m : models)
        while (scalings < 60 && !control::check_afc_stability(cfg, md, &m).ok) scale();
      reps.clear();
      failing = models.size();
      for (std::size_t i = 0; i < models.size(); ++i) {
        reps.push_back(control::check_afc_stability(cfg, md, &models[i]));
        if (!reps.back().ok && failing == models.size()) failing = i;
      }
      if (failing == models.size() || scalings >= 60) break;
    }
    (md == control::AfcMode::dob ? out.dob : out.conventional) = reps;
    std::ostringstream n;
    if (failing == models.size()) {
      n << "robust over " << models.size() << " identified model" << (models.size() == 1 ? "" : "s") << " (";
      for (std::size_t i = 0; i < labels.size(); ++i) n << (i ? ", " : "") << labels[i];
      n << "): the AFC check (" << name << ") passes for every one";
      if (scalings > 0) n << " (gains scaled by 0.9^" << scalings << " = " << g6(std::pow(0.9, scalings)) << ")";
    } else {
      out.ok = false;
      n << "NOT robust: the AFC check (" << name << ") fails on the model "
        << (failing < labels.size() ? labels[failing] : std::to_string(failing)) << " even with gains scaled by 0.9^"
        << scalings << ": " << reps[failing].describe();
    }
    out.notes.push_back(n.str());
  }
  // The proposal's reports: on the nominal model with the final gains.
  out.proposal.dob = control::check_afc_stability(cfg, control::AfcMode::dob);
  out.proposal.conventional = control::check_afc_stability(cfg, control::AfcMode::conventional);
  return out;
}

namespace {

std::string amp_label(const IdentResult& r) { return g6(r.amplitude_nm) + " Nm"; }

// The design step's proposal for the nominal model of `runs`, robust over all of them, as YAML
// (comments + `controller:` section).
std::string proposed_controller(const std::vector<const IdentResult*>& runs, std::size_t nominal,
                                const DesignContext& d, const std::vector<std::string>& warnings) {
  std::ostringstream o;
  const IdentResult& r = *runs[nominal];
  for (const auto& w : warnings) o << "# WARNING: " << w << "\n";
  try {
    control::DesignRequest req;
    req.plant = r.fit.model;
    req.period_s = r.frf.period_s;
    req.loop_delay_cycles = static_cast<double>(r.frf.loop_delay_cycles);
    req.torque_limit_nm = d.torque_limit_nm;
    req.harmonics = d.harmonics;
    if (!warnings.empty()) req.min_notch_q = d.nonlinear_notch_q;
    std::vector<control::ContinuousTf> models;
    std::vector<std::string> labels;
    for (const auto* x : runs) {
      models.push_back(x->fit.model);
      labels.push_back(amp_label(*x));
    }
    add_resonance_band(d, r.fit.model, amp_label(r), models, labels);
    // One model: design_controller() alone (it already passes its own check); a set: robust.
    RobustDesign rd;
    if (models.size() > 1) rd = design_for_models(req, models, labels);
    else rd.proposal = control::design_controller(req);
    const control::DesignProposal& p = rd.proposal;
    o << "# designed for a torque limit of " << g6(d.torque_limit_nm) << " Nm and harmonics";
    for (int h : d.harmonics) o << " " << h;
    o << "; 'hdtorquectl design --model THIS_FILE --axis NAME' redoes it for an axis' configuration\n";
    for (const auto& n : p.notes) o << "# design: " << n << "\n";
    if (req.min_notch_q > 0.0)
      o << "# design: afc.min_notch_q " << g6(req.min_notch_q)
        << " (the identification warns of a nonlinear plant: each harmonic adapts with at most h |wm| / "
        << g6(req.min_notch_q) << ", so that friction and load do not make it wander at low speed)\n";
    if (models.size() > 1)
      for (const auto& n : rd.notes) o << "# design: " << n << "\n";
    o << "# AFC check (dob): " << p.dob.describe() << "\n";
    o << "# AFC check (conventional): " << p.conventional.describe() << "\n";
    o << control::controller_yaml(p);
  } catch (const std::exception& e) {
    o << "# no controller proposed: " << e.what() << "\n";
  }
  return o.str();
}

std::string fit_yaml(const IdentResult& r, const std::string& record_path);

std::string distortion_yaml(const std::vector<const IdentResult*>& runs) {
  std::ostringstream o;
  bool any = false;
  for (const auto* r : runs) any = any || r->distortion.available;
  if (!any) return {};
  o << "distortion:   # detection lines of the odd multisine: levels in dB relative to the output (BLA)\n";
  for (const auto* r : runs) {
    const DistortionReport& d = r->distortion;
    if (!d.available) continue;
    o << "  - amplitude_nm: " << g6(r->amplitude_nm) << "\n";
    o << "    detected: " << (d.detected() ? "true" : "false") << "\n";
    o << "    detect_margin_db: " << g6(d.detect_margin_db) << "\n";
    o << "    bands:\n";
    for (const auto& b : d.bands)
      o << "      - {f_lo_hz: " << g6(b.f_lo_hz) << ", f_hi_hz: " << g6(b.f_hi_hz) << ", output_nm: " << g6(b.output_nm)
        << ", noise_db: " << g6(b.noise_db) << ", even_db: " << (b.even > 0 ? g6(b.even_db) : "null")
        << ", odd_db: " << (b.odd > 0 ? g6(b.odd_db) : "null")
        << ", even_detected: " << (b.even_detected ? "true" : "false")
        << ", odd_detected: " << (b.odd_detected ? "true" : "false") << ", lines: [" << b.excited << ", " << b.even
        << ", " << b.odd << "]}\n";
  }
  return o.str();
}

const ModeEstimate* first_mode(const IdentResult& r) { return r.fit.modes.empty() ? nullptr : &r.fit.modes.front(); }

std::vector<const IdentResult*> pointers(const IdentSet& s) {
  std::vector<const IdentResult*> v;
  for (const auto& r : s.runs) v.push_back(&r);
  return v;
}

std::string spread_text(const Spread& s, const char* unit) {
  return g6(s.min) + " .. " + g6(s.max) + " " + unit + ", spread " + g6(100.0 * s.rel) + " %" +
         (s.significant ? " (significant: moves with the amplitude)" : " (within 3 sigma of the fit)");
}

}  // namespace

std::string result_yaml(const IdentResult& r, const std::string& record_path, const DesignContext& design) {
  std::ostringstream o;
  o << fit_yaml(r, record_path);
  const std::vector<const IdentResult*> runs{&r};
  o << distortion_yaml(runs);
  std::vector<std::string> warnings = distortion_warnings(r.distortion, design.max_distortion_db);
  if (!warnings.empty()) {
    o << "warnings:\n";
    for (const auto& w : warnings) o << "  - " << quoted(w) << "\n";
  }
  o << kControllerMarker << "\n";
  if (design.enabled) o << proposed_controller(runs, 0, design, warnings);
  return o.str();
}

namespace {

std::string fit_yaml(const IdentResult& r, const std::string& record_path) {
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
  return o.str();
}

}  // namespace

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
  if (r.distortion.available) {
    o << "  distortion at " << g6(r.amplitude_nm) << " Nm peak (dB re. output; * = above the noise by "
      << g6(r.distortion.detect_margin_db) << " dB): " << (r.distortion.detected() ? "DETECTED" : "none above the noise")
      << "\n";
    for (const auto& b : r.distortion.bands) {
      char line[200], ev[32], od[32];
      std::snprintf(ev, sizeof ev, "%6.1f", b.even_db);
      std::snprintf(od, sizeof od, "%6.1f", b.odd_db);
      if (b.even == 0) std::snprintf(ev, sizeof ev, "%s", "     -");
      if (b.odd == 0) std::snprintf(od, sizeof od, "%s", "     -");
      std::snprintf(line, sizeof line, "    %7.3g..%-7.3g Hz  output %8.3g Nm  noise %6.1f  even %s%s  odd %s%s\n",
                    b.f_lo_hz, b.f_hi_hz, b.output_nm, b.noise_db, ev, b.even_detected ? "*" : " ", od,
                    b.odd_detected ? "*" : " ");
      o << line;
    }
  }
  return o.str();
}

IdentSet identify_set(const std::vector<IdentRecord>& records, const std::vector<std::string>& paths,
                      const FitOptions& fit_opt, const FrfOptions& frf_opt, const DistortionOptions& dist_opt) {
  if (records.empty()) throw IdentError("no record given");
  auto name = [&](std::size_t i) { return i < paths.size() ? paths[i] : "record " + std::to_string(i + 1); };
  IdentSet s;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const IdentRecord& a = records[i];
    const IdentRecord& b = records[0];
    if (i > 0 && (a.axis != b.axis || a.period_s != b.period_s || a.loop_delay_cycles != b.loop_delay_cycles))
      throw IdentError(name(i) + ": axis, period_s or loop_delay_cycles differ from " + name(0) +
                       " (an amplitude set is one axis measured at several amplitudes)");
    for (std::size_t j = 0; j < i; ++j)
      if (records[j].excitation.amplitude_nm == a.excitation.amplitude_nm)
        throw IdentError(name(i) + ": the same amplitude " + g6(a.excitation.amplitude_nm) + " Nm as " + name(j));
    try {
      s.runs.push_back(identify_from_record(a, fit_opt, frf_opt, dist_opt));
    } catch (const IdentError& e) {
      throw IdentError(name(i) + ": " + e.what());
    }
    s.runs.back().record_path = name(i);
  }
  std::stable_sort(s.runs.begin(), s.runs.end(),
                   [](const IdentResult& x, const IdentResult& y) { return x.amplitude_nm < y.amplitude_nm; });
  s.nominal = (s.runs.size() - 1) / 2;
  std::vector<double> wn, wn_sd, dc, dc_sd;
  s.has_wn1 = true;
  for (const auto& r : s.runs) {
    dc.push_back(r.fit.dc_gain);
    dc_sd.push_back(r.fit.dc_gain_std);
    if (const ModeEstimate* m = first_mode(r)) {
      wn.push_back(m->wn_rad_s);
      wn_sd.push_back(m->wn_std);
    } else {
      s.has_wn1 = false;
    }
  }
  s.dc_gain = spread_of(dc, dc_sd);
  if (s.has_wn1) s.wn1 = spread_of(wn, wn_sd);
  return s;
}

std::vector<std::string> set_warnings(const IdentSet& s, const DesignContext& design) {
  std::vector<std::string> w;
  for (const auto& r : s.runs)
    for (auto& x : distortion_warnings(r.distortion, design.max_distortion_db)) w.push_back(std::move(x));
  if (s.runs.size() > 1) {
    const std::string amps = g6(s.runs.front().amplitude_nm) + ".." + g6(s.runs.back().amplitude_nm) + " Nm";
    if (s.has_wn1 && s.wn1.significant)
      w.push_back("the first resonance moves with the amplitude: " + spread_text(s.wn1, "rad/s") + " over " + amps);
    if (s.dc_gain.significant)
      w.push_back("the DC gain moves with the amplitude: " + spread_text(s.dc_gain, "") + " over " + amps);
  }
  return w;
}

std::string set_result_yaml(const IdentSet& s, const DesignContext& design) {
  if (s.runs.empty()) throw IdentError("empty amplitude set");
  const IdentResult& nom = s.runs[s.nominal];
  if (s.runs.size() == 1) return result_yaml(nom, nom.record_path, design);
  std::ostringstream o;
  o << fit_yaml(nom, nom.record_path);
  const auto runs = pointers(s);
  o << distortion_yaml(runs);
  o << "amplitude_set:   # plant_model and fit: the run at the median amplitude\n";
  o << "  nominal_amplitude_nm: " << g6(nom.amplitude_nm) << "\n";
  o << "  runs:\n";
  for (const auto& r : s.runs) {
    const ModeEstimate* m = first_mode(r);
    o << "    - {amplitude_nm: " << g6(r.amplitude_nm) << ", record: " << quoted(r.record_path)
      << ", wn1_rad_s: " << g6(m ? m->wn_rad_s : 0.0) << ", wn1_std: " << g6(m ? m->wn_std : 0.0)
      << ", zeta1: " << g6(m ? m->zeta : 0.0) << ", dc_gain: " << g6(r.fit.dc_gain) << ", dc_gain_std: "
      << g6(r.fit.dc_gain_std) << ", lines_used: " << r.frf.usable_count() << ", num: " << flow(r.fit.model.num, true)
      << ", den: " << flow(r.fit.model.den, true) << "}\n";
  }
  auto spread_yaml = [&](const char* key, const Spread& sp) {
    o << "  " << key << ": {min: " << g6(sp.min) << ", max: " << g6(sp.max) << ", mean: " << g6(sp.mean)
      << ", rel: " << g6(sp.rel) << ", significant: " << (sp.significant ? "true" : "false") << "}\n";
  };
  if (s.has_wn1) spread_yaml("wn1_spread", s.wn1);
  spread_yaml("dc_gain_spread", s.dc_gain);
  const std::vector<std::string> warnings = set_warnings(s, design);
  if (!warnings.empty()) {
    o << "warnings:\n";
    for (const auto& w : warnings) o << "  - " << quoted(w) << "\n";
  }
  o << kControllerMarker << "\n";
  if (design.enabled) o << proposed_controller(runs, s.nominal, design, warnings);
  return o.str();
}

void write_set_result_yaml(const std::string& path, const IdentSet& s, const DesignContext& design) {
  std::ofstream f(path);
  if (!f) throw IdentError(path + ": cannot open for writing");
  f << set_result_yaml(s, design);
  f.flush();
  if (!f) throw IdentError(path + ": write failed");
}

namespace {

std::string jnum(double v) {
  if (!std::isfinite(v)) return "null";
  return g17(v);
}

std::string jbool(bool b) { return b ? "true" : "false"; }

std::string jspread(const Spread& sp) {
  return "{\"min\": " + jnum(sp.min) + ", \"max\": " + jnum(sp.max) + ", \"mean\": " + jnum(sp.mean) +
         ", \"rel\": " + jnum(sp.rel) + ", \"significant\": " + jbool(sp.significant) + "}";
}

}  // namespace

std::string set_json(const IdentSet& s, const DesignContext& design) {
  std::ostringstream o;
  o << "{\n  \"runs\": [";
  for (std::size_t i = 0; i < s.runs.size(); ++i) {
    const IdentResult& r = s.runs[i];
    const ModeEstimate* m = first_mode(r);
    o << (i ? "," : "") << "\n    {\"amplitude_nm\": " << jnum(r.amplitude_nm) << ", \"record\": " << quoted(r.record_path)
      << ", \"wn1_rad_s\": " << (m ? jnum(m->wn_rad_s) : "null") << ", \"wn1_std\": " << (m ? jnum(m->wn_std) : "null")
      << ", \"zeta1\": " << (m ? jnum(m->zeta) : "null") << ", \"dc_gain\": " << jnum(r.fit.dc_gain)
      << ", \"dc_gain_std\": " << jnum(r.fit.dc_gain_std) << ", \"lines_used\": " << r.frf.usable_count()
      << ",\n     \"distortion\": {\"available\": " << jbool(r.distortion.available);
    if (r.distortion.available) {
      o << ", \"detected\": " << jbool(r.distortion.detected()) << ", \"detect_margin_db\": "
        << jnum(r.distortion.detect_margin_db) << ", \"bands\": [";
      for (std::size_t b = 0; b < r.distortion.bands.size(); ++b) {
        const DistortionBand& x = r.distortion.bands[b];
        o << (b ? "," : "") << "\n       {\"f_lo_hz\": " << jnum(x.f_lo_hz) << ", \"f_hi_hz\": " << jnum(x.f_hi_hz)
          << ", \"excited_lines\": " << x.excited << ", \"even_lines\": " << x.even << ", \"odd_lines\": " << x.odd
          << ", \"output_nm\": " << jnum(x.output_nm) << ", \"noise_nm\": " << jnum(x.noise_nm)
          << ", \"even_nm\": " << jnum(x.even_nm) << ", \"odd_nm\": " << jnum(x.odd_nm) << ", \"noise_db\": "
          << jnum(x.noise_db) << ", \"even_db\": " << jnum(x.even_db) << ", \"odd_db\": " << jnum(x.odd_db)
          << ", \"even_detected\": " << jbool(x.even_detected) << ", \"odd_detected\": " << jbool(x.odd_detected)
          << "}";
      }
      o << "]";
    } else {
      o << ", \"why\": " << quoted(r.distortion.why);
    }
    o << "}}";
  }
  o << "\n  ],\n  \"nominal\": " << s.nominal << ",\n";
  o << "  \"wn1_spread\": " << (s.has_wn1 ? jspread(s.wn1) : "null") << ",\n";
  o << "  \"dc_gain_spread\": " << jspread(s.dc_gain) << ",\n";
  o << "  \"max_distortion_db\": " << jnum(design.max_distortion_db) << ",\n";
  o << "  \"warnings\": [";
  const auto w = set_warnings(s, design);
  for (std::size_t i = 0; i < w.size(); ++i) o << (i ? ", " : "") << quoted(w[i]);
  o << "]\n}\n";
  return o.str();
}

void write_set_json(const std::string& path, const IdentSet& s, const DesignContext& design) {
  std::ofstream f(path);
  if (!f) throw IdentError(path + ": cannot open for writing");
  f << set_json(s, design);
  f.flush();
  if (!f) throw IdentError(path + ": write failed");
}

std::string set_summary_text(const IdentSet& s, const DesignContext& design) {
  std::ostringstream o;
  for (const auto& r : s.runs) {
    if (s.runs.size() > 1) o << "amplitude " << g6(r.amplitude_nm) << " Nm peak (" << r.record_path << "):\n";
    o << summary_text(r);
  }
  if (s.runs.size() > 1) {
    if (s.has_wn1) o << "first resonance over amplitude: " << spread_text(s.wn1, "rad/s") << "\n";
    o << "DC gain over amplitude: " << spread_text(s.dc_gain, "") << "\n";
    o << "plant_model: the run at " << g6(s.runs[s.nominal].amplitude_nm) << " Nm; the proposed design is checked on all "
      << s.runs.size() << " models\n";
  }
  for (const auto& w : set_warnings(s, design)) o << "WARNING: " << w << "\n";
  return o.str();
}

void write_distortion_csv(const std::string& path, const IdentSet& s) {
  std::ofstream f(path);
  if (!f) throw IdentError(path + ": cannot open for writing");
  f << "amplitude_nm,f_hz,bin,class,level_nm,noise_nm\n";
  for (const auto& r : s.runs)
    for (const auto& l : r.distortion.lines)
      f << g17(r.amplitude_nm) << ',' << g17(l.f_hz) << ',' << l.bin << ',' << to_string(l.cls) << ','
        << g17(l.level_nm) << ',' << g17(l.noise_nm) << '\n';
  f.flush();
  if (!f) throw IdentError(path + ": write failed");
}

std::string result_stem(const std::string& yaml_path) {
  for (const char* ext : {".yaml", ".yml"}) {
    const std::size_t n = std::char_traits<char>::length(ext);
    if (yaml_path.size() > n && yaml_path.compare(yaml_path.size() - n, n, ext) == 0)
      return yaml_path.substr(0, yaml_path.size() - n);
  }
  return yaml_path;
}

SetFiles write_set_files(const std::string& yaml_path, const IdentSet& s, const DesignContext& design) {
  SetFiles f;
  const std::string stem = result_stem(yaml_path);
  f.yaml = yaml_path;
  f.json = stem + "-report.json";
  f.distortion = stem + "-distortion.csv";
  write_set_result_yaml(f.yaml, s, design);
  write_set_json(f.json, s, design);
  if (s.runs.size() == 1) {
    f.frf.push_back(stem + "-frf.csv");
    write_frf_csv(f.frf.back(), s.runs[0]);
  } else {
    for (const auto& r : s.runs) {
      f.frf.push_back(stem + "-frf-" + g6(r.amplitude_nm) + ".csv");
      write_frf_csv(f.frf.back(), r);
    }
  }
  for (const auto& r : s.runs) f.has_distortion = f.has_distortion || r.distortion.available;
  if (f.has_distortion) write_distortion_csv(f.distortion, s);
  return f;
}

}  // namespace hdtorque::ident
