// hdtorquectl gain: the AFC adaptation gain of one harmonic (one protocol request, request.h).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  return run_request(words, first, ctx, rules);
}

}  // namespace

const Subcommand kGainCommand = {"gain", R"(  gain HARMONIC GAIN [--axis AXIS]
                             AFC adaptation gain for one configured harmonic (e.g. gain 2 100).
)", run};

}  // namespace hdtorque::ctl::cli
