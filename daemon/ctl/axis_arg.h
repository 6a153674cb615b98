// The one parser of `--axis NAME|N` for every hdtorquectl command (afc, reference, gain, fault
// reset, identify, design): an axis is given by its configured name or by its 0-based number in
// configuration order. Non-RT.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace hdtorque::ctl {

// True when ARG is a 0-based axis number (decimal digits only, at most 3 of them).
bool axis_arg_is_number(const std::string& arg);

// The index ARG names among NAMES (configuration order): a number below names.size(), or a name
// equal to one of them. nullopt with a message naming the axes there are otherwise. With NAMES
// empty a number is taken as it is (the daemon checks its range) and a name is refused.
std::optional<int> resolve_axis_arg(const std::string& arg, const std::vector<std::string>& names, std::string& err);

// The axis names of a text status report (render_status_text: "axis I (node N, NAME): ..."), in
// index order; an axis without a name gets "".
std::vector<std::string> axis_names_from_status_text(const std::string& status_text);

}  // namespace hdtorque::ctl
