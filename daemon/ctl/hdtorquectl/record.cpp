// hdtorquectl record: telemetry recording to a CSV file: start FILE, stop (one protocol request, request.h).
#include "daemon/ctl/hdtorquectl/request.h"
#include "daemon/ctl/hdtorquectl/subcommand.h"

namespace hdtorque::ctl::cli {

namespace {

int run(const std::vector<std::string>& words, std::size_t first, Context& ctx) {
  RequestRules rules;
  rules.absolute_file = "start";
  return run_request(words, first, ctx, rules);
}

}  // namespace

const Subcommand kRecordCommand = {"record", R"(  record start FILE          record telemetry CSV to FILE (written by the daemon's user; under
                             systemd only below /var/lib/hdtorque or /var/log/hdtorque).
  record stop                stop recording and close the file.
)", run};

}  // namespace hdtorque::ctl::cli
