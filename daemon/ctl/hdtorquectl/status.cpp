// hdtorquectl status, stats, ping: the daemon's reports (text, or one JSON object with --json).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run_report(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  rules.json = true;
  return run_request(words, first, ctx, rules);
}

int run_ping(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  return run_request(words, first, ctx, {});
}

}  // namespace

const Subcommand kStatusCommand = {
    "status",
    R"(  status [--json]            per axis: NMT state, CiA 402 state and statusword, fault (code and text),
                             reference, torque, command, AFC kind/state and amplitude per harmonic;
                             cycle statistics; recording; faults seen. --json: one JSON object.
)",
    run_report};

const Subcommand kStatsCommand = {
    "stats",
    R"(  stats [--json]             cycle counters, wake-up lateness and SYNC->RPDO turnaround histograms,
                             and every other counter the daemon keeps.
)",
    run_report};

const Subcommand kPingCommand = {"ping", R"(  ping                       checks that the daemon answers.
)", run_ping};

}  // namespace hdtorque::ctl::cli
