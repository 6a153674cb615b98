// hdtorquectl reference: the reference generator of an axis: set, step, sine, gravity, eq14, config (one protocol request, request.h).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  return run_request(words, first, ctx, rules);
}

}  // namespace

const Subcommand kReferenceCommand = {"reference", R"(  reference set NM [--axis AXIS]
                             constant reference torque in Nm.
  reference step --to NM [--from NM] [--at S] [--axis AXIS]
                             step from the current value (or --from) to --to, S seconds from now.
  reference sine --amplitude NM --frequency HZ [--offset NM] [--axis AXIS]
                             offset + amplitude * sin(2 pi f t).
  reference gravity [--amplitude NM] [--ratio N] [--axis AXIS]
                             -amplitude * sin(theta_m / ratio), default 35.4 Nm and 50.
  reference eq14 [--axis AXIS]  the variable-speed gravity profile.
  reference config [--axis AXIS]
                             back to the reference generator of the configuration file.
)", run};

}  // namespace hdtorque::ctl::cli
