// hdtorquectl fault: fault reset: acknowledge drive faults and resume (one protocol request, request.h).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  return run_request(words, first, ctx, rules);
}

}  // namespace

const Subcommand kFaultCommand = {"fault", R"(  fault reset [--axis AXIS]     acknowledge drive faults (CiA 402 fault reset) and resume; also ends the
                             zero-torque hold after a stopped identification run.
)", run};

}  // namespace hdtorque::ctl::cli
