// hdtorquectl design: a controller section proposed from an identified plant model, or the AFC
// margin table of the configured one (non-RT, no daemon involved, applies nothing). See design.h.
#include "daemon/ctl/hdtorquectl/design.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <optional>
#include <sstream>
#include <variant>

#include "common/config_node.h"
#include "common/result.h"
#include "daemon/ctl/axis_arg.h"
#include "daemon/ctl/hdtorquectl/cli_args.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"
#include "daemon/design/control_yaml.h"
#include "daemon/design/design.h"
#include "daemon/ident/ident_report.h"

namespace hdtorque::ctl {

namespace {

constexpr int kOk = 0, kUsage = 2;

bool exists(const std::string& p) {
  struct stat st{};
  return ::stat(p.c_str(), &st) == 0;
}

struct DesignArgs {
  std::string model_file, axis_name, config_file;
  ident::DesignContext ident;  // --resonance-band; nonlinear_notch_q for a model file with warnings
  bool config_given = false;
  bool check_only = false;
  int table_speeds = 0;
};

// The words after "design"; a message on a mistake.
std::optional<std::string> parse_design_args(const std::vector<std::string>& args, DesignArgs& d) {
  cli::ArgSpec spec;
  spec.options = {{"model", true}, {"axis", true}, {"config", true}, {"check", false}, {"speeds", true},
                  {"resonance-band", true}};
  spec.equals_form = false;
  spec.unknown_takes_value = false;
  spec.max_positional = 0;
  spec.check = [&d](const cli::ParsedOption& o) -> std::optional<std::string> {
    if (o.name == "resonance-band") {
      const std::string why = ident::parse_resonance_band(o.value, d.ident);
      if (!why.empty()) return "--resonance-band: " + why;
      return std::nullopt;
    }
    if (o.name != "speeds") return std::nullopt;
    char* end = nullptr;
    const long n = std::strtol(o.value.c_str(), &end, 10);
    if (end == o.value.c_str() || *end != '\0' || n < 1 || n > 1000) return std::string("--speeds needs a count in [1, 1000]");
    return std::nullopt;
  };
  auto parsed = cli::parse_args(args, spec);
  if (const auto* e = std::get_if<cli::ArgError>(&parsed)) {
    if (e->kind == cli::ArgError::Kind::invalid_value) return e->detail;
    if (e->kind != cli::ArgError::Kind::missing_value)
      return "unknown argument '" + e->arg + "'; usage: design --model FILE.yaml [--axis NAME|N] [--config DAEMON.yaml]";
    if (e->arg == "--model") return std::string("--model needs a file");
    if (e->arg == "--axis") return std::string("--axis needs an axis name or a 0-based number");
    if (e->arg == "--config") return std::string("--config needs a file");
    if (e->arg == "--resonance-band") return std::string("--resonance-band needs LO,HI (e.g. 1,1.25)");
    return std::string("--speeds needs a count");
  }
  for (const cli::ParsedOption& o : std::get<cli::ParsedArgs>(parsed).options) {
    if (o.name == "model") d.model_file = o.value;
    else if (o.name == "axis") d.axis_name = o.value;
    else if (o.name == "check") d.check_only = true;
    else if (o.name == "speeds") d.table_speeds = static_cast<int>(std::strtol(o.value.c_str(), nullptr, 10));
    else if (o.name == "config") {
      d.config_file = o.value;
      d.config_given = true;
    }
  }
  return std::nullopt;
}

// What an identification result (hdtorquectl identify, hdtorque-ident) says beside plant_model:
// the models of its amplitude set and whether it warns of a nonlinear plant.
struct ModelFile {
  std::vector<control::ContinuousTf> set;  // the amplitude set's models (empty: one model)
  std::vector<std::string> labels;
  bool warns = false;                      // a non-empty `warnings:` list
};

// The plant_model of the model file into req.plant; throws ConfigError naming file, line and key.
ModelFile load_model(const std::string& model_file, control::DesignRequest& req) {
  ConfigNode m = ConfigNode::load_file(model_file);
  ConfigNode pm = m.child("plant_model");
  req.plant.num = pm.get_doubles("num");
  req.plant.den = pm.get_doubles("den");
  pm.finish();
  try {
    (void)control::to_zpk(req.plant);
  } catch (const control::DesignError& e) {
    const std::string key = e.field().find("num") != std::string::npos ? "num" : "den";
    pm.fail(key, e.what());
  }
  ModelFile f;
  const YAML::Node w = m.raw()["warnings"];
  f.warns = w.IsDefined() && w.IsSequence() && w.size() > 0;
  if (auto set = m.optional_child("amplitude_set")) {
    for (ConfigNode run : set->child("runs").elements()) {
      control::ContinuousTf tf;
      tf.num = run.get_doubles("num");
      tf.den = run.get_doubles("den");
      f.set.push_back(tf);
      std::ostringstream l;
      l << run.get<double>("amplitude_nm") << " Nm";
      f.labels.push_back(l.str());
    }
  }
  return f;
}

// The controller section of the chosen axis of the daemon configuration; throws ConfigError.
control::ControllerConfig load_axis_controller(const std::string& config_file, const std::string& axis_name,
                                               std::string& axis_label) {
  ConfigNode root = ConfigNode::load_file(config_file);
  double period_s = 1e-3;
  if (auto c = root.optional_child("cycle")) period_s = static_cast<double>(c->get<std::int64_t>("period_us", 1000)) * 1e-6;
  ConfigNode axes = root.child("axes");
  std::vector<ConfigNode> list = axes.elements();
  std::vector<std::string> names;
  for (std::size_t i = 0; i < list.size(); ++i) names.push_back(list[i].get<std::string>("name", "axis" + std::to_string(i)));
  std::size_t k = 0;
  if (!axis_name.empty()) {
    const Result<int> idx = resolve_axis_arg(axis_name, names);
    if (!idx) axes.fail(idx.message());
    k = static_cast<std::size_t>(*idx);
  }
  if (k >= list.size()) axes.fail("no axes configured");
  axis_label = names[k];
  ConfigNode ctl = list[k].child("controller");
  return control::load_controller_config(ctl, period_s);
}

// --check: the AFC margin table of the current section; 1 when the check fails.
int print_margin_table(control::ControllerConfig c, int table_speeds, const std::string& axis_label,
                       const std::string& config_file, std::FILE* out) {
  if (table_speeds > 0) c.afc.check.speeds = table_speeds;
  std::fprintf(out, "# AFC loop margins of axis %s in %s (PM: phase margin, S: sensitivity peak, GM: gain margin)\n",
               axis_label.c_str(), config_file.c_str());
  std::fprintf(out, "| mode | harmonic | gain | speed [rps] | loop [Hz] | PM [deg] | S [dB] | GM [dB] | ok |\n");
  std::fprintf(out, "|---|---|---|---|---|---|---|---|---|\n");
  int rc = kOk;
  for (control::AfcMode md : {control::AfcMode::dob, control::AfcMode::conventional}) {
    const control::AfcStabilityReport r = control::check_afc_stability(c, md);
    for (const auto& row : r.rows) {
      double g = 0.0;
      for (const auto& h : c.afc.harmonics)
        if (h.order == row.order) g = md == control::AfcMode::dob ? h.gain_dob : h.gain_conventional;
      std::fprintf(out, "| %s | %d | %g | %.2f | %.1f | %.1f | %.1f | %.1f | %s |\n", control::to_string(md), row.order,
                   g, row.speed_rps, row.loop_hz, row.phase_margin_deg, row.sensitivity_db, row.gain_margin_db,
                   row.ok ? "yes" : (row.stable ? "no" : "unstable"));
    }
    std::fprintf(out, "# %s\n", r.describe().c_str());
    if (!r.ok) rc = 1;
  }
  return rc;
}

// The proposed section, its margins and the changes against the current one.
void print_proposal(const control::DesignProposal& p, const control::DesignRequest& req,
                    const control::ControllerConfig& current, bool have_current, const std::string& axis_label,
                    const DesignArgs& d, std::FILE* out) {
  std::fprintf(out, "# Proposed controller for axis %s (period %g ms, torque limit %g Nm) from %s.\n",
               axis_label.c_str(), req.period_s * 1e3, req.torque_limit_nm, d.model_file.c_str());
  std::fprintf(out, "# Nothing is applied: copy the section into the axis of the daemon configuration.\n");
  for (const auto& n : p.notes) std::fprintf(out, "#   %s\n", n.c_str());
  std::fputs(control::controller_yaml(p).c_str(), out);
  for (const auto* r : {&p.dob, &p.conventional}) {
    std::fprintf(out, "# %s\n", r->describe().c_str());
    std::istringstream lines(control::margin_summary(*r));
    for (std::string l; std::getline(lines, l);) std::fprintf(out, "#%s\n", l.c_str());
  }
  const std::vector<std::string> ch = control::config_changes(current, p.config);
  std::fprintf(out, "# Changes against %s:\n",
               have_current ? ("the controller section of axis " + axis_label + " in " + d.config_file).c_str()
                            : "the default controller (no daemon configuration found)");
  if (ch.empty()) std::fprintf(out, "#   none\n");
  for (const auto& c : ch) std::fprintf(out, "#   %s\n", c.c_str());
}

int run_design(const std::vector<std::string>& words, std::size_t first, cli::Context& ctx) {
  return run_design_command(std::vector<std::string>(words.begin() + static_cast<std::ptrdiff_t>(first) + 1, words.end()),
                            ctx.config_file, stdout, stderr);
}

}  // namespace

Result<AxisDesignTarget> axis_design_target(const std::string& config_file, const std::string& axis) {
  AxisDesignTarget t;
  t.config_file = config_file.empty() ? kDefaultDaemonConfig : config_file;
  if (!exists(t.config_file)) return Failure{t.config_file + ": no such file"};
  try {
    const control::ControllerConfig c = load_axis_controller(t.config_file, axis, t.axis_label);
    t.torque_limit_nm = c.torque_limit_nm;
    for (const auto& h : c.afc.harmonics) t.harmonics.push_back(h.order);
  } catch (const std::exception& e) {
    return Failure{e.what()};
  }
  return t;
}

int run_design_command(const std::vector<std::string>& args, const std::string& global_config, std::FILE* out,
                       std::FILE* err) {
  auto fail = [&](const std::string& msg) {
    std::fprintf(err, "hdtorquectl design: %s\n", msg.c_str());
    return kUsage;
  };
  DesignArgs d;
  d.config_file = global_config;
  d.config_given = !global_config.empty();
  if (const std::optional<std::string> bad = parse_design_args(args, d)) return fail(*bad);
  if (d.model_file.empty() && !d.check_only)
    return fail("--model FILE.yaml is required (a file with plant_model: {num: [...], den: [...]})");
  if (!d.config_given) d.config_file = kDefaultDaemonConfig;
  if (d.check_only && !d.model_file.empty()) return fail("--check takes no --model");

  control::DesignRequest req;
  control::ControllerConfig current;
  std::string axis_label = d.axis_name.empty() ? "(default)" : d.axis_name;
  bool have_current = false;
  ModelFile mf;
  if (!d.check_only) try {
    mf = load_model(d.model_file, req);
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  if (d.config_given || exists(d.config_file)) {
    try {
      current = load_axis_controller(d.config_file, d.axis_name, axis_label);
      have_current = true;
    } catch (const std::exception& e) {
      return fail(e.what());
    }
  }
  if (d.check_only) {
    if (!have_current) return fail(d.config_file + ": no such file (--check needs the daemon configuration)");
    return print_margin_table(current, d.table_speeds, axis_label, d.config_file, out);
  }
  req.period_s = current.period_s;
  req.loop_delay_cycles = current.loop_delay_cycles;
  req.torque_limit_nm = current.torque_limit_nm;
  req.check = current.afc.check;
  req.harmonics.clear();
  for (const auto& h : current.afc.harmonics) req.harmonics.push_back(h.order);

  // As identify designs (ident_report.h): the cap for a model that warns, robust over the amplitude
  // set and the resonance band.
  if (mf.warns) req.min_notch_q = d.ident.nonlinear_notch_q;
  std::vector<control::ContinuousTf> models = mf.set;
  std::vector<std::string> labels = mf.labels;
  if (models.empty()) {
    models.push_back(req.plant);
    labels.push_back("plant_model");
  }
  ident::add_resonance_band(d.ident, req.plant, "plant_model", models, labels);
  control::DesignProposal p;
  try {
    if (models.size() > 1) {
      ident::RobustDesign rd = ident::design_for_models(req, models, labels);
      p = rd.proposal;
      for (const auto& n : rd.notes) p.notes.push_back(n);
    } else {
      p = control::design_controller(req);
    }
    if (req.min_notch_q > 0.0) {
      std::ostringstream n;
      n << "afc.min_notch_q " << req.min_notch_q << " (the model file warns of a nonlinear plant)";
      p.notes.push_back(n.str());
    }
  } catch (const control::DesignError& e) {
    return fail(d.model_file + ": " + e.field() + ": " + e.what());
  }
  print_proposal(p, req, current, have_current, axis_label, d, out);
  return kOk;
}

}  // namespace hdtorque::ctl

namespace hdtorque::ctl::cli {

const Subcommand kDesignCommand = {"design", R"(  design --model FILE.yaml [--axis AXIS] [--config DAEMON.yaml] [--resonance-band LO,HI]
                             offline, no daemon needed: propose a controller section for an axis
                             from an identified plant_model (num/den), with its AFC margins and the
                             changes against the axis' current section (default config
                             /etc/hdtorque/hdtorqued.yaml). Applies nothing. As identify does: gains
                             checked on every model of the file's amplitude_set and across
                             --resonance-band, afc.min_notch_q 3 when the file has warnings.
  design --check [--speeds N] [--axis AXIS] [--config DAEMON.yaml]
                             the AFC margin table (per mode, harmonic and speed) of the axis'
                             current controller section; exit 1 when the check fails.
)", run_design};

}  // namespace hdtorque::ctl::cli
