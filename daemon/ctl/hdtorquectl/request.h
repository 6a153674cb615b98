// The subcommands that are one protocol request (status, stats, ping, afc, reference, gain, record,
// fault, tare, and any other word, which the daemon judges): the command line becomes the request
// line, checked with the daemon's own parser before anything is sent, then sent and its answer
// printed. Non-RT.
//
// Options (every one takes a value, as --name VALUE or --name=VALUE) map to protocol keys:
//   --axis axis (a name is looked up in the daemon's status), --kind kind, --to to, --from from,
//   --at at_s, --amplitude amplitude_nm, --frequency frequency_hz, --offset offset_nm,
//   --ratio ratio, --cycles cycles; --json (a flag) is the `json` word of status and stats.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "daemon/ctl/hdtorquectl/cli_context.h"

namespace hdtorque::ctl::cli {

struct RequestRules {
  bool json = false;                 // --json is allowed (status, stats)
  const char* absolute_file = nullptr;  // "start": in `CMD start FILE` the FILE is made absolute
  bool tare_timeout = false;         // wait for the daemon's own deadline of the measurement
};

// words[first] is the command word. Returns the exit code.
int run_request(const std::vector<std::string>& words, std::size_t first, Context& ctx, const RequestRules& rules);

}  // namespace hdtorque::ctl::cli
