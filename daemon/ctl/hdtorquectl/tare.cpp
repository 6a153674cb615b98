// hdtorquectl tare: zero the torque sensor of an axis at rest (one protocol request, request.h).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  rules.tare_timeout = true;
  return run_request(words, first, ctx, rules);
}

}  // namespace

const Subcommand kTareCommand = {"tare", R"(  tare [--axis AXIS] [--cycles N]
                             zero the torque sensor of an axis at rest (enabled, not moving, no
                             identification): the daemon holds torque 0, averages N samples (default
                             500) after a short settling, stores the offset in its state directory
                             (<instance>.<axis>.tare) and applies it now and at every start-up.
)", run};

}  // namespace hdtorque::ctl::cli
