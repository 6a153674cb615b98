#include "daemon/ctl/design_command.h"

#include <sys/stat.h>

#include <cstdlib>
#include <exception>
#include <sstream>

#include "common/config_node.h"
#include "daemon/ctl/axis_arg.h"
#include "daemon/control/control_yaml.h"
#include "daemon/control/design.h"

namespace hdtorque::ctl {

namespace {

constexpr int kOk = 0, kUsage = 2;

bool exists(const std::string& p) {
  struct stat st{};
  return ::stat(p.c_str(), &st) == 0;
}

}  // namespace

int run_design_command(const std::vector<std::string>& args, const std::string& global_config, std::FILE* out,
                       std::FILE* err) {
  std::string model_file, axis_name, config_file = global_config;
  bool config_given = !global_config.empty();
  bool check_only = false;
  int table_speeds = 0;
  auto fail = [&](const std::string& msg) {
    std::fprintf(err, "hdtorquectl design: %s\n", msg.c_str());
    return kUsage;
  };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](std::string& dst) {
      if (i + 1 >= args.size()) return false;
      dst = args[++i];
      return true;
    };
    if (a == "--model") {
      if (!value(model_file)) return fail("--model needs a file");
    } else if (a == "--axis") {
      if (!value(axis_name)) return fail("--axis needs an axis name or a 0-based number");
    } else if (a == "--config") {
      if (!value(config_file)) return fail("--config needs a file");
      config_given = true;
    } else if (a == "--check") {
      check_only = true;
    } else if (a == "--speeds") {
      std::string v;
      if (!value(v)) return fail("--speeds needs a count");
      char* end = nullptr;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (end == v.c_str() || *end != '\0' || n < 1 || n > 1000) return fail("--speeds needs a count in [1, 1000]");
      table_speeds = static_cast<int>(n);
    } else {
      return fail("unknown argument '" + a + "'; usage: design --model FILE.yaml [--axis NAME|N] [--config DAEMON.yaml]");
    }
  }
  if (model_file.empty() && !check_only)
    return fail("--model FILE.yaml is required (a file with plant_model: {num: [...], den: [...]})");
  if (!config_given) config_file = kDefaultDaemonConfig;
  if (check_only && !model_file.empty()) return fail("--check takes no --model");

  control::DesignRequest req;
  control::ControllerConfig current;
  std::string axis_label = axis_name.empty() ? "(default)" : axis_name;
  bool have_current = false;
  if (!check_only) try {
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
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  if (config_given || exists(config_file)) {
    try {
      ConfigNode root = ConfigNode::load_file(config_file);
      double period_s = 1e-3;
      if (auto c = root.optional_child("cycle")) period_s = static_cast<double>(c->get<std::int64_t>("period_us", 1000)) * 1e-6;
      ConfigNode axes = root.child("axes");
      std::vector<ConfigNode> list = axes.elements();
      std::vector<std::string> names;
      for (std::size_t i = 0; i < list.size(); ++i) names.push_back(list[i].get<std::string>("name", "axis" + std::to_string(i)));
      std::size_t k = 0;
      if (!axis_name.empty()) {
        std::string why;
        const std::optional<int> idx = resolve_axis_arg(axis_name, names, why);
        if (!idx) axes.fail(why);
        k = static_cast<std::size_t>(*idx);
      }
      if (k >= list.size()) axes.fail("no axes configured");
      axis_label = names[k];
      ConfigNode ctl = list[k].child("controller");
      current = control::load_controller_config(ctl, period_s);
      have_current = true;
    } catch (const std::exception& e) {
      return fail(e.what());
    }
  }
  if (check_only) {
    if (!have_current) return fail(config_file + ": no such file (--check needs the daemon configuration)");
    control::ControllerConfig c = current;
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
  req.period_s = current.period_s;
  req.loop_delay_cycles = current.loop_delay_cycles;
  req.torque_limit_nm = current.torque_limit_nm;
  req.check = current.afc.check;
  req.harmonics.clear();
  for (const auto& h : current.afc.harmonics) req.harmonics.push_back(h.order);

  control::DesignProposal p;
  try {
    p = control::design_controller(req);
  } catch (const control::DesignError& e) {
    return fail(model_file + ": " + e.field() + ": " + e.what());
  }
  std::fprintf(out, "# Proposed controller for axis %s (period %g ms, torque limit %g Nm) from %s.\n",
               axis_label.c_str(), req.period_s * 1e3, req.torque_limit_nm, model_file.c_str());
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
               have_current ? ("the controller section of axis " + axis_label + " in " + config_file).c_str()
                            : "the default controller (no daemon configuration found)");
  if (ch.empty()) std::fprintf(out, "#   none\n");
  for (const auto& c : ch) std::fprintf(out, "#   %s\n", c.c_str());
  return kOk;
}

}  // namespace hdtorque::ctl
