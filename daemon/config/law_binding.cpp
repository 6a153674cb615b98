#include "daemon/config/law_binding.h"

#include <cstdio>
#include <exception>
#include <string>

#include "daemon/design/afc_stability.h"
#include "daemon/design/control_yaml.h"
#include "hdtorque/exchange.h"
#include "daemon/config/external_reference_config.h"

namespace hdtorque::daemon {

void bind_axis_config_non_rt(AxisConfig& axis, const ConfigNode& controller, const ConfigNode* reference,
                             double period_s) {
  ConfigNode ctl_node = controller;
  // The CAN cycle latches the command at the next SYNC: the bus delay is exactly one cycle here
  // (hdtorque-sim may simulate others). Checked first: the AFC check depends on it.
  if (ctl_node.has("loop_delay_cycles")) {
    ConfigNode probe = controller;
    const double l = probe.get_in_range("loop_delay_cycles", 0.0, 20.0, 1.0);
    if (l != 1.0)
      probe.fail("loop_delay_cycles", "must be 1 for hdtorqued: the command computed in cycle k is latched at "
                                      "SYNC k+1 (got " + std::to_string(l) + ")");
  }
  axis.controller = control::load_controller_config(ctl_node, period_s);
  const control::ControllerConfig& ctl = axis.controller;
  if (reference && is_external_reference(*reference)) {
    ConfigNode ref_node = *reference;
    axis.external = load_external_reference_config(ref_node, period_s);
    if (exchange::segment_name("default", axis.name).empty())
      ref_node.fail("type", "an external reference names its segment after the axis: axis name '" + axis.name +
                                "' must be 1..31 characters of A-Z a-z 0-9 _ -");
    // The law's generator is the safe reference (safe: zero leaves it at constant 0, unused).
    if (axis.external->freshness.safe == exchange::SafeReference::configured)
      axis.reference = axis.external->safe_reference;
  } else if (reference) {
    ConfigNode ref_node = *reference;
    axis.reference = control::load_reference_config(ref_node, period_s);
  }
  axis.scaling.torque_limit_nm = ctl.torque_limit_nm;
  // In output Nm: rated (motor side) x gear ratio x efficiency x 0x6072 / 1000. A rated torque read
  // from the drive is checked after the upload (torque_scaling_problem, at start-up).
  if (axis.scaling.rated_given) {
    const std::string why = torque_limit_problem(axis.scaling, axis.scaling.rated_torque_nm);
    if (!why.empty()) ctl_node.fail("torque_limit_nm", why);
  }
  axis.scaling.counts_per_rev = static_cast<double>(ctl.estimator.counts_per_rev);
}

std::string check_gain_change_non_rt(const control::ControllerConfig& cfg, control::AfcMode mode,
                                     const std::vector<double>& current_gains, int harmonic, double gain,
                                     std::size_t axis) {
  if (mode == control::AfcMode::off) mode = control::AfcMode::dob;
  control::ControllerConfig c = cfg;
  std::size_t idx = c.afc.harmonics.size();
  for (std::size_t i = 0; i < c.afc.harmonics.size(); ++i) {
    auto& h = c.afc.harmonics[i];
    const double g = i < current_gains.size() ? current_gains[i]
                                              : (mode == control::AfcMode::dob ? h.gain_dob : h.gain_conventional);
    (mode == control::AfcMode::dob ? h.gain_dob : h.gain_conventional) = g;
    if (h.order == harmonic) idx = i;
  }
  char head[160];
  std::snprintf(head, sizeof head, "gain %g for harmonic %d on axis %zu refused: ", gain, harmonic, axis);
  if (idx == c.afc.harmonics.size()) return std::string(head) + "harmonic not configured";
  auto& target = mode == control::AfcMode::dob ? c.afc.harmonics[idx].gain_dob : c.afc.harmonics[idx].gain_conventional;
  auto largest = [&]() {
    control::ControllerConfig z = c;
    (mode == control::AfcMode::dob ? z.afc.harmonics[idx].gain_dob : z.afc.harmonics[idx].gain_conventional) = 0.0;
    char b[64];
    std::snprintf(b, sizeof b, "; largest stable gain %.4g", control::max_stable_gain(z, mode, idx));
    return std::string(b);
  };
  try {
    if (!(gain >= 0.0) || gain * c.period_s > 1.0)
      return std::string(head) + "gain times period exceeds 1 (" + control::to_string(mode) + " AFC)" + largest();
    target = gain;
    const control::AfcStabilityReport r = control::check_afc_stability(c, mode);
    if (r.ok) return "";
    return std::string(head) + r.describe() + largest();
  } catch (const std::exception& e) {
    return std::string(head) + e.what();
  }
}

}  // namespace hdtorque::daemon
