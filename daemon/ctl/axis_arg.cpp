#include "daemon/ctl/axis_arg.h"

#include <string>

namespace hdtorque::ctl {

bool axis_arg_is_number(const std::string& arg) {
  return !arg.empty() && arg.size() <= 3 && arg.find_first_not_of("0123456789") == std::string::npos;
}

Result<int> resolve_axis_arg(const std::string& arg, const std::vector<std::string>& names) {
  std::string known;
  for (std::size_t i = 0; i < names.size(); ++i)
    known += (i == 0 ? "" : ", ") + std::to_string(i) + (names[i].empty() ? "" : " = " + names[i]);
  if (arg.empty()) return Failure{"--axis needs an axis name or a 0-based number"};
  if (axis_arg_is_number(arg)) {
    const int idx = std::stoi(arg);
    if (names.empty() || static_cast<std::size_t>(idx) < names.size()) return idx;
    return Failure{"axis " + arg + " does not exist (axes: " + known + ")"};
  }
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == arg) return static_cast<int>(i);
  return Failure{"no axis named '" + arg + "' (" +
                 (names.empty() ? std::string("give its 0-based number") : "axes: " + known) + ")"};
}

std::vector<std::string> axis_names(const StatusReport& status) {
  std::vector<std::string> names;
  for (const AxisStatus& a : status.axes) {
    if (a.index < 0 || a.index > 1000) continue;
    if (names.size() <= static_cast<std::size_t>(a.index)) names.resize(static_cast<std::size_t>(a.index) + 1);
    names[static_cast<std::size_t>(a.index)] = a.name;
  }
  return names;
}

}  // namespace hdtorque::ctl
