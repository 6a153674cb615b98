// hdtorquectl afc: the adaptive feedforward: on, off, reset, save its warm-start map (one protocol request, request.h).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  rules.absolute_file = "save";
  return run_request(words, first, ctx, rules);
}

}  // namespace

const Subcommand kAfcCommand = {"afc", R"(  afc on [--kind conventional|dob] [--axis AXIS]
                             switch the adaptive feedforward on (default: the configured kind).
  afc off [--axis AXIS]         switch it off; the feedforward goes to zero, the estimates are kept.
  afc reset [--axis AXIS]       zero the adapted amplitudes and the warm-start map (AFC stays on or off).
  afc save [FILE] [--axis AXIS] store the AFC's converged estimates per harmonic and speed/load bin
                                (warm start; default file <state_directory>/<instance>.<axis>.afcmap).
)", run};

}  // namespace hdtorque::ctl::cli
