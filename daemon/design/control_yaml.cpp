#include "daemon/design/control_yaml.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>

#include "daemon/design/afc_stability.h"

namespace hdtorque::control {

bool parse_afc_mode(const std::string& s, AfcMode& out) {
  if (s == "off" || s == "imc") out = AfcMode::off;
  else if (s == "conventional" || s == "conventional_afc") out = AfcMode::conventional;
  else if (s == "dob" || s == "dob_afc") out = AfcMode::dob;
  else return false;
  return true;
}

namespace {

// Maps a DesignError's field ("afc.harmonics[1].gain_dob", "plant_model.den", "period_s") to the
// node that holds it and reports it with file:line.
[[noreturn]] void rethrow_at(ConfigNode& root, const DesignError& e, double period_s) {
  std::string field = e.field();
  if (field == "period_s") {
    throw ConfigError(root.file(), root.line(), root.path().empty() ? "period_s" : root.path(),
                      std::string(e.what()) + " (period_s = " + std::to_string(period_s) + ")");
  }
  // Walk down the dotted path as far as the YAML has it.
  ConfigNode node = root;
  std::string rest = field;
  while (true) {
    const auto dot = rest.find('.');
    std::string head = rest.substr(0, dot);
    std::size_t idx = 0;
    bool indexed = false;
    const auto br = head.find('[');
    if (br != std::string::npos) {
      idx = static_cast<std::size_t>(std::stoul(head.substr(br + 1)));
      head = head.substr(0, br);
      indexed = true;
    }
    if (dot == std::string::npos && !indexed) node.fail(head, e.what());
    if (!node.has(head)) node.fail(head, e.what());
    ConfigNode next = node.child(head);
    if (indexed) {
      auto els = next.elements();
      if (idx >= els.size()) next.fail(e.what());
      next = els[idx];
    }
    if (dot == std::string::npos) next.fail(e.what());
    node = next;
    rest = rest.substr(dot + 1);
  }
}

}  // namespace

namespace {

void load_imc(ConfigNode& im, ControllerConfig& c) {
  const std::string design = im.get_enum("design", {"standard", "input_disturbance"}, "standard");
  c.imc.design = design == "standard" ? ImcDesign::standard : ImcDesign::input_disturbance;
  c.imc.wc_rad_s = im.get_in_range("wc_rad_s", 1e-3, 1e6, 200.0);
  c.imc.order = static_cast<int>(im.get_int_in_range("order", 1, 12, c.imc.design == ImcDesign::standard ? 4 : 6));
  im.finish();
}

void load_dob(ConfigNode& d, ControllerConfig& c) {
  c.dob.order = static_cast<int>(d.get_int_in_range("order", 1, 12, 4));
  c.dob.cutoff_hz = d.get_in_range("cutoff_hz", 1e-3, 1e6, 180.0);
  c.dob.prewarp = d.get<bool>("prewarp", true);
  d.finish();
}

// afc.harmonics (distinct orders, at most Afc::kMaxHarmonics); without the key the defaults stay.
void load_afc_harmonics(ConfigNode& a, ControllerConfig& c) {
  if (a.has("harmonics")) {
    c.afc.harmonics.clear();
    std::set<int> seen;
    for (auto& h : a.elements("harmonics")) {
      AfcHarmonicConfig hc;
      hc.order = static_cast<int>(h.get_int_in_range("order", 1, 64));
      if (!seen.insert(hc.order).second)
        h.fail("order", "harmonic " + std::to_string(hc.order) + " is listed twice");
      hc.gain_dob = h.get_in_range("gain_dob", 0.0, 1e5, 100.0);
      hc.gain_conventional = h.get_in_range("gain_conventional", 0.0, 1e5, 3.5);
      h.finish();
      c.afc.harmonics.push_back(hc);
    }
    if (c.afc.harmonics.size() > Afc::kMaxHarmonics)
      a.fail("harmonics", "at most " + std::to_string(Afc::kMaxHarmonics) + " harmonics per axis (got " +
                              std::to_string(c.afc.harmonics.size()) + ")");
  } else {
    (void)a.optional_child("harmonics");
  }
}

// afc.check: range and bounds of the AFC loop stability check.
void load_afc_check(ConfigNode& ck, ControllerConfig& c) {
  const AfcCheckConfig d{};
  auto& k = c.afc.check;
  k.speed_min_rps = ck.get_in_range("speed_min_rps", 1e-3, 1e4, d.speed_min_rps);
  k.speed_max_rps = ck.get_in_range("speed_max_rps", 1e-3, 1e4, d.speed_max_rps);
  if (k.speed_max_rps < k.speed_min_rps)
    ck.fail("speed_max_rps", "must be >= speed_min_rps = " + std::to_string(k.speed_min_rps));
  k.speeds = static_cast<int>(ck.get_int_in_range("speeds", 1, 1000, d.speeds));
  k.min_phase_margin_deg = ck.get_in_range("min_phase_margin_deg", 0.0, 90.0, d.min_phase_margin_deg);
  k.max_sensitivity_db = ck.get_in_range("max_sensitivity_db", 0.0, 60.0, d.max_sensitivity_db);
  ck.finish();
}

// afc.guard: the divergence guard.
void load_afc_guard(ConfigNode& g, ControllerConfig& c) {
  const control::AfcGuardConfig d{};  // defaults: one place (afc.h)
  auto& gc = c.afc.guard;
  gc.enabled = g.get<bool>("enabled", d.enabled);
  gc.warmup_windows = static_cast<int>(g.get_int_in_range("warmup_windows", 0, 1000, d.warmup_windows));
  gc.growth_ratio = g.get_in_range("growth_ratio", 1.0 + 1e-9, 1e6, d.growth_ratio);
  gc.floor_nm = g.get_in_range("floor_nm", 0.0, 1e4, d.floor_nm);
  gc.hold_s = g.get_in_range("hold_s", 1e-5, 1e4, d.hold_s);
  gc.confirm_windows = static_cast<int>(g.get_int_in_range("confirm_windows", 1, 1000, d.confirm_windows));
  gc.wander_ratio = g.get_in_range("wander_ratio", 1e-3, 1e6, d.wander_ratio);
  gc.creep_ratio = g.get_in_range("creep_ratio", 1.0 + 1e-9, 1e6, d.creep_ratio);
  gc.creep_reference_s = g.get_in_range("creep_reference_s", 0.0, 1e4, d.creep_reference_s);
  gc.creep_noise_ratio = g.get_in_range("creep_noise_ratio", 0.0, 1e6, d.creep_noise_ratio);
  gc.rearm_after_s = g.get_in_range("rearm_after_s", 0.0, 1e6, d.rearm_after_s);
  gc.max_auto_rearms = static_cast<int>(g.get_int_in_range("max_auto_rearms", 0, 1000000, d.max_auto_rearms));
  gc.creep_windows = static_cast<int>(g.get_int_in_range("creep_windows", 0, control::AfcGuardConfig::kMaxCreepWindows, d.creep_windows));
  g.finish();
}

// afc.map: the warm-start map's bins and checks.
void load_afc_map(ConfigNode& mp, ControllerConfig& c) {
  const AfcMapConfig d{};
  AfcMapConfig& m = c.afc.map;
  m.enabled = mp.get<bool>("enabled", d.enabled);
  const auto edges = [&](const char* key, std::vector<double> fallback, std::size_t max_edges, double lo) {
    std::vector<double> e = mp.get_doubles(key, std::move(fallback));
    if (e.size() > max_edges)
      mp.fail(key, "at most " + std::to_string(max_edges) + " edges (got " + std::to_string(e.size()) + ")");
    for (std::size_t i = 0; i < e.size(); ++i) {
      if (!std::isfinite(e[i]) || e[i] < lo || std::abs(e[i]) > 1e5)
        mp.fail(key, "edge " + std::to_string(e[i]) + " out of range [" + std::to_string(lo) + ", 1e5]");
      if (i > 0 && !(e[i] > e[i - 1])) mp.fail(key, "edges must be strictly ascending");
    }
    return e;
  };
  m.speed_edges_rps = edges("speed_edges_rps", d.speed_edges_rps, AfcMap::kMaxSpeedBins - 1, 1e-3);
  m.load_edges_nm = edges("load_edges_nm", d.load_edges_nm, AfcMap::kMaxLoadBins - 1, -1e5);
  m.hysteresis = mp.get_in_range("hysteresis", 0.0, 0.5, d.hysteresis);
  m.min_revolutions = mp.get_in_range("min_revolutions", 0.0, 1e6, d.min_revolutions);
  m.discard_ratio = mp.get_in_range("discard_ratio", 0.1, 100.0, d.discard_ratio);
  m.discard_floor_nm = mp.get_in_range("discard_floor_nm", 0.0, 1e4, d.discard_floor_nm);
  mp.finish();
}

void load_afc(ConfigNode& a, ControllerConfig& c) {
  const std::string mode = a.get_enum("mode", {"off", "conventional", "dob"}, "dob");
  parse_afc_mode(mode, c.afc.mode);
  load_afc_harmonics(a, c);
  c.afc.phase_advance = a.get<bool>("phase_advance", true);
  c.afc.predict_angle = a.get<bool>("predict_angle", true);
  c.afc.adaptive_phase = a.get<bool>("adaptive_phase", false);
  c.afc.adaptive_phase_forgetting = a.get_in_range("adaptive_phase_forgetting", 0.0, 0.999, 0.8);
  c.afc.adaptive_phase_prior_nm = a.get_in_range("adaptive_phase_prior_nm", 1e-6, 100.0, 0.05);
  c.afc.max_amplitude_nm = a.get_in_range("max_amplitude_nm", 1e-6, 1e4, 10.0);
  if (c.afc.max_amplitude_nm > c.torque_limit_nm)
    a.fail("max_amplitude_nm", "AFC amplitude bound " + std::to_string(c.afc.max_amplitude_nm) +
                                   " Nm exceeds the controller torque limit torque_limit_nm = " +
                                   std::to_string(c.torque_limit_nm) + " Nm");
  c.afc.min_speed_rad_s = a.get_in_range("min_speed_rad_s", 0.0, 1e5, 1.0);
  c.afc.min_notch_q = a.get_in_range("min_notch_q", 0.0, 100.0, 0.0);
  c.afc.seed_from_dob = a.get<bool>("seed_from_dob", true);
  c.afc.switch_on_ramp_s = a.get_in_range("switch_on_ramp_s", 0.0, 1.0, AfcConfig{}.switch_on_ramp_s);
  c.afc.switch_on_gain_ramp_s = a.get_in_range("switch_on_gain_ramp_s", 0.0, 10.0, AfcConfig{}.switch_on_gain_ramp_s);
  c.afc.max_shaping_s = a.get_in_range("max_shaping_s", 0.0, 1.0, AfcConfig{}.max_shaping_s);
  c.afc.switch_on_revolution = a.get_in_range("switch_on_revolution", 0.0, 1e6, 0.0);
  {
    const std::string m = a.get_enum("switch_on_mode", {"conventional", "dob"}, "dob");
    parse_afc_mode(m, c.afc.switch_on_mode);
  }
  if (!(c.afc.min_speed_rad_s > 0.0))
    a.fail("min_speed_rad_s", "must be > 0: at standstill the harmonics are constant and the adaptation "
                              "would integrate offsets");
  if (auto ck = a.optional_child("check")) load_afc_check(*ck, c);
  if (auto g = a.optional_child("guard")) load_afc_guard(*g, c);
  if (auto mp = a.optional_child("map")) load_afc_map(*mp, c);  // warm start (afc_map.h, docs/afc-map.md)
  a.finish();
}

void load_estimator(ConfigNode& e, ControllerConfig& c, double period_s) {
  c.estimator.counts_per_rev = e.get_int_in_range("counts_per_rev", 4, std::int64_t{1} << 30, 6000);
  c.estimator.modulo_counts = e.get_int_in_range("modulo_counts", 0, std::int64_t{1} << 31, 0);
  c.estimator.speed_filter_hz = e.get_in_range("speed_filter_hz", 1e-3, 1e6, 50.0);
  if (c.estimator.speed_filter_hz >= 0.5 / period_s)
    e.fail("speed_filter_hz", "must be below the Nyquist frequency " + std::to_string(0.5 / period_s) + " Hz");
  c.estimator.max_jump_counts = e.get_int_in_range("max_jump_counts", 0, std::int64_t{1} << 30, 0);
  e.finish();
}

// The design (validate()) and the AFC loop of both modes; throws DesignError.
void check_design(const ControllerConfig& c) {
  validate(c);
  // The AFC loop of both modes (the mode can be switched at run time), each with its own gains.
  for (AfcMode m : {AfcMode::dob, AfcMode::conventional}) {
    const AfcStabilityReport r = check_afc_stability(c, m);
    if (r.ok) continue;
    std::size_t idx = 0;
    for (std::size_t i = 0; i < c.afc.harmonics.size(); ++i)
      if (c.afc.harmonics[i].order == r.worst_order) idx = i;
    const double g = max_stable_gain(c, m, idx);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4g", g);
    throw DesignError("afc.harmonics[" + std::to_string(idx) + "]." +
                          (m == AfcMode::dob ? "gain_dob" : "gain_conventional"),
                      r.describe() + "; the largest stable gain here is " + buf);
  }
}

}  // namespace

ControllerConfig load_controller_config(ConfigNode& n, double period_s) {
  ControllerConfig c;
  c.period_s = period_s;
  if (!(period_s >= 1e-5 && period_s <= 0.1))
    throw ConfigError(n.file(), n.line(), n.path(),
                      "loop period " + std::to_string(period_s) + " s is outside [1e-5, 0.1] s");
  if (auto pm = n.optional_child("plant_model")) {
    c.plant_model.num = pm->get_doubles("num");
    c.plant_model.den = pm->get_doubles("den");
    pm->finish();
  }
  c.loop_delay_cycles = n.get_in_range("loop_delay_cycles", 0.0, 20.0, 1.0);
  c.model_delay_cycles = n.get_in_range("model_delay_cycles", 1.0, 30.0, std::max(1.0, c.loop_delay_cycles + 0.5));
  c.torque_limit_nm = n.get_in_range("torque_limit_nm", 1e-3, 1e4, 98.0);
  if (auto im = n.optional_child("imc")) load_imc(*im, c);
  if (auto d = n.optional_child("dob")) load_dob(*d, c);
  if (auto a = n.optional_child("afc")) load_afc(*a, c);
  if (auto e = n.optional_child("estimator")) load_estimator(*e, c, period_s);
  n.finish();
  try {
    check_design(c);
  } catch (const DesignError& e) {
    rethrow_at(n, e, period_s);
  }
  return c;
}

ReferenceConfig load_reference_config(ConfigNode& n, double period_s) {
  ReferenceConfig r;
  const std::string type = n.get_enum("type", {"constant", "sine", "gravity", "eq14"});
  if (type == "constant") {
    r.type = ReferenceType::constant;
    r.value_nm = n.get_in_range("value_nm", -1e4, 1e4, 0.0);
  } else if (type == "sine") {
    r.type = ReferenceType::sine;
    r.offset_nm = n.get_in_range("offset_nm", -1e4, 1e4, 0.0);
    r.amplitude_nm = n.get_in_range("amplitude_nm", 0.0, 1e4);
    r.frequency_hz = n.get_in_range("frequency_hz", 0.0, 1e5);
    if (period_s > 0.0 && r.frequency_hz >= 0.5 / period_s)
      n.fail("frequency_hz", "sine at " + std::to_string(r.frequency_hz) + " Hz is at or above the Nyquist frequency " +
                                 std::to_string(0.5 / period_s) + " Hz of the loop period " +
                                 std::to_string(period_s) + " s");
  } else {
    r.type = type == "gravity" ? ReferenceType::gravity : ReferenceType::eq14;
    r.offset_nm = n.get_in_range("offset_nm", -1e4, 1e4, 0.0);
    r.amplitude_nm = n.get_in_range("amplitude_nm", 0.0, 1e4, 35.4);
    r.gear_ratio = n.get_in_range("gear_ratio", 1e-3, 1e6, 50.0);
    r.theta0_rad = n.get_in_range("theta0_rad", -1e9, 1e9, 0.0);
    if (r.type == ReferenceType::eq14) {
      r.step_nm = n.get_in_range("step_nm", -1e4, 1e4, 1.2);
      r.switch_angle_rad = n.get_in_range("switch_angle_rad", 0.0, 1e9, 10.0 * M_PI);
    }
  }
  if (n.has("steps")) {
    double last = -1e300;
    for (auto& s : n.elements("steps")) {
      if (!s.is_sequence() || s.size() != 2) s.fail("each step is a pair [t_s, value_nm]");
      auto pair = s.elements();
      const double t = pair[0].as<double>();
      const double v = pair[1].as<double>();
      if (t < last) s.fail("step times must be ascending");
      last = t;
      r.steps.emplace_back(t, v);
    }
    if (r.steps.size() > ReferenceGenerator::kMaxSteps)
      n.fail("steps", "at most " + std::to_string(ReferenceGenerator::kMaxSteps) + " steps are supported");
  } else {
    (void)n.optional_child("steps");
  }
  if (n.has("preview")) {
    const ConfigNode p = n.child("preview");
    const std::string v = p.is_scalar() ? p.as<std::string>() : std::string();
    if (v == "off") {
      r.preview = PreviewMode::off;
    } else if (v == "auto") {
      r.preview = PreviewMode::automatic;
    } else {
      char* end = nullptr;
      const double c = v.empty() ? std::nan("") : std::strtod(v.c_str(), &end);
      if (v.empty() || end == v.c_str() || *end != '\0' || !(c >= 0.0 && c <= kMaxPreviewCycles))
        n.fail("preview", "must be off, auto or a number of cycles in [0, " +
                              std::to_string(static_cast<int>(kMaxPreviewCycles)) + "], got '" + v + "'");
      r.preview = c > 0.0 ? PreviewMode::cycles : PreviewMode::off;
      r.preview_cycles = c;
    }
  }
  n.finish();
  return r;
}

}  // namespace hdtorque::control
