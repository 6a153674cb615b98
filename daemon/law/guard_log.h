// The log line of one action of the AFC's divergence guard (GuardEvent, harmonic_publisher.h), as
// the supervisor writes it. Non-RT only.
#pragma once

#include <string>

#include "daemon/law/harmonic_publisher.h"

namespace hdtorque::daemon {

// GuardEvent (one action of the AFC's divergence guard): harmonic_publisher.h.

// Non-RT: the log line for a guard action, naming the axis, the harmonic, the reason and values.
std::string describe_guard_event(const std::string& axis_name, const GuardEvent& e);

}  // namespace hdtorque::daemon
