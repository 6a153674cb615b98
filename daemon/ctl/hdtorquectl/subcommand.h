// Subcommand: one hdtorquectl command (its word, its part of --help, and how it runs). One file per
// subcommand in this folder; main.cpp reads the global options and dispatches. Non-RT.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "daemon/ctl/hdtorquectl/cli_context.h"

namespace hdtorque::ctl::cli {

struct Subcommand {
  const char* name;   // the command word
  const char* usage;  // its lines in the "Commands:" section of --help
  // words[first] is the command word; returns the exit code (control_client.h).
  int (*run)(const std::vector<std::string>& words, std::size_t first, Context& ctx);
};

extern const Subcommand kStatusCommand, kStatsCommand, kPingCommand, kAfcCommand, kReferenceCommand,
    kGainCommand, kRecordCommand, kFaultCommand, kDesignCommand, kIdentifyCommand, kTareCommand;

// Every subcommand, in the order of --help.
const std::vector<const Subcommand*>& subcommands();

}  // namespace hdtorque::ctl::cli
