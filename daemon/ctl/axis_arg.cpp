#include "daemon/ctl/axis_arg.h"

#include <cstdio>
#include <sstream>

namespace hdtorque::ctl {

bool axis_arg_is_number(const std::string& arg) {
  return !arg.empty() && arg.size() <= 3 && arg.find_first_not_of("0123456789") == std::string::npos;
}

std::optional<int> resolve_axis_arg(const std::string& arg, const std::vector<std::string>& names, std::string& err) {
  std::string known;
  for (std::size_t i = 0; i < names.size(); ++i)
    known += (i == 0 ? "" : ", ") + std::to_string(i) + (names[i].empty() ? "" : " = " + names[i]);
  if (arg.empty()) {
    err = "--axis needs an axis name or a 0-based number";
    return std::nullopt;
  }
  if (axis_arg_is_number(arg)) {
    const int idx = std::stoi(arg);
    if (names.empty() || static_cast<std::size_t>(idx) < names.size()) return idx;
    err = "axis " + arg + " does not exist (axes: " + known + ")";
    return std::nullopt;
  }
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == arg) return static_cast<int>(i);
  err = "no axis named '" + arg + "' (" +
        (names.empty() ? std::string("give its 0-based number") : "axes: " + known) + ")";
  return std::nullopt;
}

std::vector<std::string> axis_names_from_status_text(const std::string& status_text) {
  std::vector<std::string> names;
  std::istringstream in(status_text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("axis ", 0) != 0) continue;
    int idx = -1, node = -1;
    char name[256] = {};
    const int n = std::sscanf(line.c_str(), "axis %d (node %d, %255[^)]", &idx, &node, name);
    if (n < 2 || idx < 0 || idx > 1000) continue;
    if (names.size() <= static_cast<std::size_t>(idx)) names.resize(static_cast<std::size_t>(idx) + 1);
    names[static_cast<std::size_t>(idx)] = n == 3 ? name : "";
  }
  return names;
}

}  // namespace hdtorque::ctl
