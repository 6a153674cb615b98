// Text and JSON rendering of the control socket's reports (pure, non-RT): what `hdtorquectl status`
// and `stats` print, with or without --json. JSON: objects with fixed keys, numbers as %.9g
// (non-finite -> null), strings escaped per RFC 8259.
#pragma once

#include <string>
#include <string_view>

#include "common/result.h"
#include "daemon/ctl/control_reports.h"

namespace hdtorque::ctl {

std::string render_status_text(const StatusReport& report);
std::string render_status_json(const StatusReport& report);
std::string render_stats_text(const StatsReport& report);
std::string render_stats_json(const StatsReport& report);
// JSON string literal with escapes, e.g. "a\"b" -> "\"a\\\"b\"".
std::string json_quote(std::string_view text);
// The one-line summary of an identification run in the text status ("running (locked), period 2 of
// 4, samples 4100 of 10000, record /x.csv" and the like).
std::string render_ident_text(const IdentStatus& ident);

// Reads back what render_status_json wrote, as far as a client needs it: the daemon's state and,
// per axis, index, node id, name, phase and the identification run. Failed, with the reason, when
// the text is not such an object.
Result<StatusReport> read_status_json(std::string_view json);

}  // namespace hdtorque::ctl
