// `hdtorquectl design`: proposes a controller section from an identified plant model (non-RT,
// no daemon needed, applies nothing).
//
//   hdtorquectl design --model FILE.yaml [--axis NAME|N] [--config DAEMON.yaml]
//   hdtorquectl design --check [--speeds N] [--axis NAME|N] [--config DAEMON.yaml]
//
// --check: no model; prints the AFC margin table (both modes, per harmonic and speed; N speeds
// instead of afc.check.speeds) of the axis' current controller section; exit 1 when it fails.
//
// FILE.yaml holds `plant_model: {num: [...], den: [...]}` at top level (what the identification
// writes; other top-level keys are ignored). The axis (by its `name` or 0-based number, default the first) of the
// daemon configuration (--config, default /etc/hdtorque/hdtorqued.yaml; when that file does not
// exist: period 1 ms, torque limit 98 Nm, the default controller) gives the period, the torque
// limit, the harmonics and the current controller section. Prints the proposed `controller:`
// section (control/design.h design_controller, controller_yaml), the AFC margins per harmonic for
// both modes and the list of changes against the current section. Exit 0, or 2 with
// "hdtorquectl design: FILE[:LINE]: key: reason" on a bad model, configuration or command line.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "common/result.h"

namespace hdtorque::ctl {

inline constexpr const char* kDefaultDaemonConfig = "/etc/hdtorque/hdtorqued.yaml";

// What a proposal for one axis is designed for: the axis' torque limit and AFC harmonics, from
// the daemon configuration as `design` reads it.
struct AxisDesignTarget {
  double torque_limit_nm = 0.0;
  std::vector<int> harmonics;
  std::string axis_label;   // the axis' name
  std::string config_file;  // the file read
};
// Axis `axis` (name or 0-based number; "" = the first) of `config_file` ("" = kDefaultDaemonConfig);
// fails with "FILE[:LINE]: key: reason", or "FILE: no such file" when it does not exist.
Result<AxisDesignTarget> axis_design_target(const std::string& config_file, const std::string& axis);

// args: the words after "design". config_file: the global --config (may be empty).
int run_design_command(const std::vector<std::string>& args, const std::string& config_file, std::FILE* out,
                       std::FILE* err);

}  // namespace hdtorque::ctl
