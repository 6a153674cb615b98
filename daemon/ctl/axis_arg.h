// The one parser of `--axis NAME|N` for every hdtorquectl command (afc, reference, gain, fault
// reset, identify, design): an axis is given by its configured name or by its 0-based number in
// configuration order. Non-RT.
#pragma once

#include <string>
#include <vector>

#include "common/result.h"
#include "daemon/ctl/control_reports.h"

namespace hdtorque::ctl {

// True when ARG is a 0-based axis number (decimal digits only, at most 3 of them).
bool axis_arg_is_number(const std::string& arg);

// The index ARG names among NAMES (configuration order): a number below names.size(), or a name
// equal to one of them. Failed with a message naming the axes there are otherwise. With NAMES
// empty a number is taken as it is (the daemon checks its range) and a name is refused.
Result<int> resolve_axis_arg(const std::string& arg, const std::vector<std::string>& names);

// The axis names of a status report (as `status json` gives it), in index order; an axis without a
// name gets "".
std::vector<std::string> axis_names(const StatusReport& status);

}  // namespace hdtorque::ctl
