#include "daemon/sim/sim.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/config_node.h"
#include "daemon/design/design_torque_controller.h"

namespace hdtorque::sim {

Scenario load_scenario(const std::string& path) {
  ConfigNode root = ConfigNode::load_file(path);
  Scenario s;
  s.file = path;
  s.description = root.get<std::string>("description", "");
  s.period_s = root.get_in_range("period_s", 1e-5, 0.1, 1e-3);
  s.duration_s = root.get_in_range("duration_s", 1e-3, 3600.0, 2.0);
  s.seed = static_cast<std::uint64_t>(root.get_int_in_range("seed", 0, std::numeric_limits<std::int64_t>::max(), 1));
  s.loop_delay_cycles = static_cast<int>(root.get_int_in_range("loop_delay_cycles", 0, 20, 1));
  if (auto p = root.optional_child("plant")) {
    s.plant = plant::load_plant_config(*p);
  } else {
    s.plant = plant::PlantConfig{};
  }
  if (auto c = root.optional_child("controller")) {
    s.controller_sets_loop_delay = c->has("loop_delay_cycles");
    s.controller_sets_model_delay = c->has("model_delay_cycles");
    s.controller = control::load_controller_config(*c, s.period_s);
    if (c->has("estimator") && s.controller.estimator.counts_per_rev != s.plant.counts_per_rev) {
      c->fail("estimator", "counts_per_rev " + std::to_string(s.controller.estimator.counts_per_rev) +
                               " differs from the plant encoder's " + std::to_string(s.plant.counts_per_rev));
    }
  } else {
    s.controller = control::ControllerConfig{};
    s.controller.period_s = s.period_s;
  }
  s.controller.estimator.counts_per_rev = s.plant.counts_per_rev;
  if (!s.controller_sets_loop_delay) s.controller.loop_delay_cycles = s.loop_delay_cycles;
  if (!s.controller_sets_model_delay) s.controller.model_delay_cycles = std::max(1.0, s.controller.loop_delay_cycles + 0.5);
  if (auto r = root.optional_child("reference")) {
    s.reference = control::load_reference_config(*r, s.period_s);
  }
  if (root.has("events")) {
    for (ConfigNode& e : root.elements("events")) {
      PlantEvent ev;
      ev.at_s = e.get_in_range("at_s", 0.0, 3600.0);
      ev.name = e.get<std::string>("set");
      ev.value = e.get<double>("value");
      ev.every_s = e.get_in_range("every_s", 0.0, 3600.0, 0.0);
      ev.until_s = e.get_in_range("until_s", 0.0, 1e300, 1e300);
      e.finish();
      plant::Plant probe(s.plant, s.seed);
      std::string err;
      if (!probe.set_parameter_non_rt(ev.name, ev.value, &err)) e.fail(err);
      s.events.push_back(ev);
    }
  }
  root.finish();
  try {
    control::validate(s.controller);
  } catch (const control::DesignError& e) {
    throw ConfigError(path, root.line_of("controller"), "controller." + e.field(), e.what());
  }
  return s;
}

Scenario apply(Scenario s, const Overrides& o) {
  auto& c = s.controller;
  if (o.period_s) {
    s.period_s = *o.period_s;
    c.period_s = *o.period_s;
  }
  if (o.duration_s) s.duration_s = *o.duration_s;
  if (o.seed) s.seed = *o.seed;
  if (o.loop_delay_cycles) {
    s.loop_delay_cycles = *o.loop_delay_cycles;
    c.loop_delay_cycles = *o.loop_delay_cycles;
    if (!s.controller_sets_model_delay) c.model_delay_cycles = std::max(1.0, c.loop_delay_cycles + 0.5);
  }
  if (o.model_delay_cycles) c.model_delay_cycles = *o.model_delay_cycles;
  if (o.mode) c.afc.mode = *o.mode;
  if (o.harmonics) {
    std::vector<control::AfcHarmonicConfig> hs;
    for (int h : *o.harmonics) {
      control::AfcHarmonicConfig hc;
      hc.order = h;
      for (const auto& old : c.afc.harmonics)
        if (old.order == h) hc = old;
      hs.push_back(hc);
    }
    c.afc.harmonics = hs;
  }
  if (o.afc_gain) {
    for (auto& h : c.afc.harmonics) {
      if (c.afc.mode == control::AfcMode::conventional) h.gain_conventional = *o.afc_gain;
      else h.gain_dob = *o.afc_gain;
    }
  }
  if (o.phase_advance) c.afc.phase_advance = *o.phase_advance;
  if (o.predict_angle) c.afc.predict_angle = *o.predict_angle;
  if (o.adaptive_phase) c.afc.adaptive_phase = *o.adaptive_phase;
  if (o.guard) c.afc.guard.enabled = *o.guard;
  if (o.open_loop) s.open_loop = *o.open_loop;
  if (o.wc_rad_s) c.imc.wc_rad_s = *o.wc_rad_s;
  if (o.imc_design) {
    c.imc.design = *o.imc_design;
    if (!o.imc_order) c.imc.order = c.imc.design == control::ImcDesign::standard ? 4 : 6;
  }
  if (o.imc_order) c.imc.order = *o.imc_order;
  if (o.dob_cutoff_hz) c.dob.cutoff_hz = *o.dob_cutoff_hz;
  if (o.preview) s.reference.preview = *o.preview;
  if (o.preview_cycles) s.reference.preview_cycles = *o.preview_cycles;
  if (o.initial_speed_rps) s.plant.initial_speed_rps = *o.initial_speed_rps;
  if (o.gravity_nm) {
    s.plant.gravity_torque_nm = *o.gravity_nm;
    if (s.reference.type == control::ReferenceType::gravity || s.reference.type == control::ReferenceType::eq14)
      s.reference.amplitude_nm = *o.gravity_nm;
  }
  if (o.switch_on_revolution) {
    if (c.afc.mode == control::AfcMode::off)
      throw std::invalid_argument("a switch-on revolution needs an AFC mode to switch on (dob or conventional)");
    c.afc.switch_on_mode = c.afc.mode;
    c.afc.mode = control::AfcMode::off;
    c.afc.switch_on_revolution = *o.switch_on_revolution;
  }
  control::validate(c);
  plant::validate_plant_config(s.plant);
  // Plant parameters are checked here and applied by run().
  if (!o.plant_params.empty()) {
    s.plant_params.insert(s.plant_params.end(), o.plant_params.begin(), o.plant_params.end());
    plant::Plant p(s.plant, s.seed);
    for (const auto& [name, v] : o.plant_params) {
      std::string err;
      if (!p.set_parameter_non_rt(name, v, &err)) throw std::invalid_argument("--plant-set " + name + ": " + err);
    }
  }
  return s;
}

void check_events(const Scenario& s) {
  plant::Plant probe(s.plant, s.seed);
  for (const PlantEvent& e : s.events) {
    std::string err;
    if (!probe.set_parameter_non_rt(e.name, e.value, &err)) throw std::invalid_argument("event: " + err);
    if (!(e.every_s >= 0.0) || !(e.at_s >= 0.0)) throw std::invalid_argument("event " + e.name + ": negative time");
  }
}

namespace {

// A scenario event in cycles: first at at_k, then every every_k (0 = once) while t < until_s.
struct Sched {
  std::size_t at_k, every_k;
  double until_s;
};

std::vector<Sched> schedule_events(const Scenario& s) {
  std::vector<Sched> sched;
  for (const PlantEvent& e : s.events)
    sched.push_back({static_cast<std::size_t>(std::llround(e.at_s / s.period_s)),
                     static_cast<std::size_t>(std::llround(e.every_s / s.period_s)), e.until_s});
  return sched;
}

void apply_due_events(const Scenario& s, const std::vector<Sched>& sched, std::size_t k, double t,
                      plant::Plant& plant) {
  for (std::size_t i = 0; i < sched.size(); ++i) {
    const Sched& e = sched[i];
    const bool hit = k >= e.at_k && t < e.until_s &&
                     (e.every_k == 0 ? k == e.at_k : (k - e.at_k) % e.every_k == 0);
    if (hit) (void)plant.set_parameter_non_rt(s.events[i].name, s.events[i].value, nullptr);
  }
}

void reserve_trace(Trace& tr, std::size_t n, const control::TorqueController& ctl) {
  for (auto* v : {&tr.t_s, &tr.theta_m_rad, &tr.omega_m_rad_s, &tr.r_nm, &tr.y_nm, &tr.u_nm, &tr.u_fb_nm, &tr.u_ff_nm,
                  &tr.xi_nm, &tr.y_true_nm, &tr.ripple_nm, &tr.u_applied_nm, &tr.theta_true_rad})
    v->reserve(n);
  const std::size_t nh = ctl.harmonic_count();
  tr.afc_amplitude_nm.assign(nh, {});
  tr.afc_residual_nm.assign(nh, {});
  for (std::size_t i = 0; i < nh; ++i) {
    tr.afc_amplitude_nm[i].reserve(n);
    tr.afc_residual_nm[i].reserve(n);
    tr.harmonic_orders.push_back(ctl.harmonic(i).order);
  }
}

// One cycle's row of the trace.
void record_cycle(Trace& tr, double t, const control::AngleEstimate& ae, double r, const plant::PlantOutputs& out,
                  const control::ControllerOutput& co, const control::TorqueController& ctl) {
  tr.t_s.push_back(t);
  tr.theta_m_rad.push_back(ae.theta_m_rad);
  tr.omega_m_rad_s.push_back(ae.omega_m_rad_s);
  tr.r_nm.push_back(r);
  tr.y_nm.push_back(out.sensor_torque_nm);
  tr.u_nm.push_back(co.u_nm);
  tr.u_fb_nm.push_back(co.u_fb_nm);
  tr.u_ff_nm.push_back(co.u_ff_nm);
  tr.xi_nm.push_back(co.xi_nm);
  tr.y_true_nm.push_back(out.torque_nm);
  tr.ripple_nm.push_back(out.ripple_nm);
  tr.u_applied_nm.push_back(out.applied_u_nm);
  tr.theta_true_rad.push_back(out.theta_m_rad);
  for (std::size_t i = 0; i < ctl.harmonic_count(); ++i) {
    tr.afc_amplitude_nm[i].push_back(ctl.harmonic(i).amplitude_nm());
    tr.afc_residual_nm[i].push_back(ctl.harmonic(i).guard.residual_nm);
  }
}

// The run's statistics from the controller's counters and the trace.
void finish_stats(RunResult& res, const control::TorqueController& ctl, double theta0) {
  const Trace& tr = res.trace;
  res.stats.saturated_steps = ctl.state().saturated_steps;
  res.stats.invalid_inputs = ctl.state().invalid_inputs;
  res.stats.guard_events = ctl.guard_events();
  for (std::size_t i = 0; i < ctl.harmonic_count(); ++i) {
    res.stats.guard_events_per_harmonic.push_back(ctl.harmonic(i).guard_events);
    res.stats.guard_reasons.push_back(ctl.harmonic(i).last_reason);
    res.stats.auto_rearms_per_harmonic.push_back(ctl.harmonic(i).auto_rearms_total);
  }
  if (!tr.theta_m_rad.empty()) {
    res.stats.revolutions = std::abs(tr.theta_m_rad.back() - theta0) / (2.0 * M_PI);
    res.stats.final_omega_rps = tr.omega_m_rad_s.back() / (2.0 * M_PI);
  }
}

}  // namespace

RunResult run(const Scenario& s, void (*progress)(double)) {
  plant::Plant plant(s.plant, s.seed);
  for (const auto& [name, v] : s.plant_params) {
    std::string err;
    if (!plant.set_parameter_non_rt(name, v, &err)) throw std::invalid_argument(name + ": " + err);
  }
  check_events(s);
  const std::vector<Sched> sched = schedule_events(s);
  control::TorqueController ctl(control::design_torque_controller(s.controller));
  control::AngleEstimator est(s.controller.estimator, s.period_s);
  control::ReferenceGenerator ref(s.reference);
  const double preview_s = control::preview_cycles(s.reference, ctl.reference_delay_cycles()) * s.period_s;

  const double T = s.period_s;
  const auto n = static_cast<std::size_t>(std::llround(s.duration_s / T));
  RunResult res;
  Trace& tr = res.trace;
  reserve_trace(tr, n, ctl);

  std::deque<double> queue(static_cast<std::size_t>(s.loop_delay_cycles), 0.0);
  const std::size_t report_every = std::max<std::size_t>(1, n / 100);
  double theta0 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * T;
    apply_due_events(s, sched, k, t, plant);
    const plant::PlantOutputs out = plant.sample();
    const control::AngleEstimate ae = est.step(out.encoder_counts);
    if (k == 0) theta0 = ae.theta_m_rad;
    const double r = ref.step(t, ae.theta_m_rad);
    control::ControllerInput ci{out.sensor_torque_nm, ae.theta_m_rad, ae.omega_m_rad_s, r};
    if (preview_s > 0.0) ci.r_preview_nm = ref.preview_from_rt(t, ae.theta_m_rad, ae.omega_m_rad_s, preview_s);
    control::ControllerOutput co = ctl.step(ci);
    if (s.open_loop) {
      co = control::ControllerOutput{};
      co.u_nm = r;
    }
    queue.push_back(co.u_nm);
    const double u_apply = queue.front();
    queue.pop_front();
    record_cycle(tr, t, ae, r, out, co, ctl);

    res.stats.max_abs_u_nm = std::max(res.stats.max_abs_u_nm, std::abs(co.u_nm));
    if (!std::isfinite(out.torque_nm)) res.stats.finite = false;
    plant.advance(u_apply, T);
    if (progress && k % report_every == 0) progress(static_cast<double>(k) / static_cast<double>(n));
  }
  finish_stats(res, ctl, theta0);
  if (progress) progress(1.0);
  return res;
}

namespace {
// e = y − r of the sensor or the true torque, per sample.
std::vector<double> tracking_error(const Trace& tr, bool true_torque) {
  std::vector<double> e(tr.y_nm.size());
  for (std::size_t i = 0; i < e.size(); ++i) e[i] = (true_torque ? tr.y_true_nm[i] : tr.y_nm[i]) - tr.r_nm[i];
  return e;
}
}  // namespace

std::vector<control::RippleWindow> windows(const Trace& tr, int h, bool true_torque, bool true_angle) {
  return control::ripple_windows(tr.t_s, true_angle ? tr.theta_true_rad : tr.theta_m_rad, tracking_error(tr, true_torque), h);
}

Summary summarise(const RunResult& afc, const RunResult& base, const std::vector<int>& orders) {
  Summary s;
  s.stats = afc.stats;
  s.baseline_stats = base.stats;
  for (int h : orders) {
    s.harmonics.push_back(control::compare_ripple(windows(base.trace, h), windows(afc.trace, h), h));
    s.convergence_6db_rev.push_back(
        control::compare_ripple(windows(base.trace, h), windows(afc.trace, h), h, 0.25, 0.5).convergence_rev);
    s.harmonics_true.push_back(
        control::compare_ripple(windows(base.trace, h, true), windows(afc.trace, h, true), h));
  }
  auto steady = [&](const Trace& tr, bool true_torque) {
    return control::steady_ripple(tr.theta_m_rad, tracking_error(tr, true_torque), orders);
  };
  s.steady = steady(afc.trace, false);
  s.steady_baseline = steady(base.trace, false);
  s.steady_true = steady(afc.trace, true);
  s.steady_true_baseline = steady(base.trace, true);
  return s;
}

void write_csv(const Trace& tr, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write " + path);
  std::fprintf(f, "t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm,y_true_nm,ripple_nm,u_applied_nm");
  for (int h : tr.harmonic_orders) std::fprintf(f, ",afc_h%d_nm", h);
  for (int h : tr.harmonic_orders) std::fprintf(f, ",guard_residual_h%d_nm", h);
  std::fprintf(f, "\n");
  for (std::size_t k = 0; k < tr.t_s.size(); ++k) {
    std::fprintf(f, "%.7f,%.6f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f", tr.t_s[k], tr.theta_m_rad[k],
                 tr.omega_m_rad_s[k], tr.r_nm[k], tr.y_nm[k], tr.u_nm[k], tr.u_fb_nm[k], tr.u_ff_nm[k], tr.xi_nm[k],
                 tr.y_true_nm[k], tr.ripple_nm[k], tr.u_applied_nm[k]);
    for (const auto& a : tr.afc_amplitude_nm) std::fprintf(f, ",%.5f", a[k]);
    for (const auto& r : tr.afc_residual_nm) std::fprintf(f, ",%.5f", k < r.size() ? r[k] : 0.0);
    std::fprintf(f, "\n");
  }
  if (std::fclose(f) != 0) throw std::runtime_error("error writing " + path);
}

namespace {
std::string jnum(double v) {
  if (!std::isfinite(v)) return "null";
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
std::string jstr(const std::string& s) {
  std::string o = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') o += '\\';
    if (static_cast<unsigned char>(ch) < 0x20) {
      o += ' ';
      continue;
    }
    o += ch;
  }
  return o + "\"";
}
std::string jstats(const RunStats& st) {
  std::ostringstream o;
  o << "{\"max_abs_u_nm\": " << jnum(st.max_abs_u_nm) << ", \"saturated_steps\": " << st.saturated_steps
    << ", \"guard_events\": " << st.guard_events << ", \"invalid_inputs\": " << st.invalid_inputs
    << ", \"revolutions\": " << jnum(st.revolutions) << ", \"final_speed_rps\": " << jnum(st.final_omega_rps)
    << ", \"finite\": " << (st.finite ? "true" : "false") << "}";
  return o.str();
}
}  // namespace

std::string summary_json(const Scenario& s, const std::string& controller, const Summary& sum, bool have_baseline) {
  std::ostringstream o;
  const auto& c = s.controller;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // An amplitude of exactly 0 against a finite baseline (an AFC that cancels the fitted harmonic
  // of an ideal sensor): -inf in dB, written as null like every non-finite number.
  auto db = [](double a, double ref) { return 20.0 * std::log10(a / ref); };
  o << "{\n  \"scenario\": " << jstr(s.file) << ",\n  \"controller\": " << jstr(controller)
    << ",\n  \"period_s\": " << jnum(s.period_s) << ",\n  \"duration_s\": " << jnum(s.duration_s)
    << ",\n  \"loop_delay_cycles\": " << s.loop_delay_cycles << ",\n  \"model_delay_cycles\": " << jnum(c.model_delay_cycles)
    << ",\n  \"phase_advance\": " << (c.afc.phase_advance ? "true" : "false")
    << ",\n  \"predict_angle\": " << (c.afc.predict_angle ? "true" : "false") << ",\n  \"seed\": " << s.seed
    << ",\n  \"harmonics\": [";
  for (std::size_t i = 0; i < sum.harmonics.size(); ++i) {
    const auto& h = sum.harmonics[i];
    double g = 0.0;
    for (const auto& hc : c.afc.harmonics)
      if (hc.order == h.harmonic) g = c.afc.mode == control::AfcMode::conventional ? hc.gain_conventional : hc.gain_dob;
    o << (i ? ",\n" : "\n") << "    {\"order\": " << h.harmonic << ", \"gain\": " << jnum(g)
      << ", \"ripple_before_nm\": " << jnum(have_baseline ? h.baseline_nm : std::numeric_limits<double>::quiet_NaN())
      << ", \"ripple_after_nm\": " << jnum(h.with_afc_nm) << ", \"reduction_db\": " << jnum(have_baseline ? h.reduction_db : std::numeric_limits<double>::quiet_NaN())
      << ", \"convergence_rev\": " << jnum(have_baseline ? h.convergence_rev : std::numeric_limits<double>::quiet_NaN())
      << ", \"convergence_6db_rev\": " << jnum(have_baseline ? sum.convergence_6db_rev[i] : std::numeric_limits<double>::quiet_NaN())
      << ", \"reduction_db_true_torque\": " << jnum(have_baseline ? sum.harmonics_true[i].reduction_db : std::numeric_limits<double>::quiet_NaN())
      << ", \"convergence_rev_true_torque\": " << jnum(have_baseline ? sum.harmonics_true[i].convergence_rev : std::numeric_limits<double>::quiet_NaN())
      << ", \"steady_before_nm\": " << jnum(have_baseline ? sum.steady_baseline.amplitude_nm[i] : nan)
      << ", \"steady_after_nm\": " << jnum(sum.steady.amplitude_nm[i])
      << ", \"steady_reduction_db\": " << jnum(have_baseline ? db(sum.steady.amplitude_nm[i], sum.steady_baseline.amplitude_nm[i]) : nan)
      << ", \"steady_reduction_db_true_torque\": "
      << jnum(have_baseline ? db(sum.steady_true.amplitude_nm[i], sum.steady_true_baseline.amplitude_nm[i]) : nan)
      << ", \"windows\": " << h.windows << "}";
  }
  o << "\n  ],\n  \"steady\": {\"revolutions\": " << jnum(sum.steady.revolutions)
    << ", \"rest_rms_nm\": " << jnum(sum.steady.rest_rms_nm) << ", \"rest_rms_nm_true_torque\": " << jnum(sum.steady_true.rest_rms_nm)
    << ", \"baseline_rest_rms_nm\": " << jnum(have_baseline ? sum.steady_baseline.rest_rms_nm : nan)
    << ", \"baseline_rest_rms_nm_true_torque\": " << jnum(have_baseline ? sum.steady_true_baseline.rest_rms_nm : nan) << "}";
  o << ",\n  \"run\": " << jstats(sum.stats);
  if (have_baseline) o << ",\n  \"baseline\": " << jstats(sum.baseline_stats);
  o << "\n}\n";
  return o.str();
}

}  // namespace hdtorque::sim
