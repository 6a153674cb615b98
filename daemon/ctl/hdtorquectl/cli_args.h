// The one argument parser of hdtorquectl: splits a command's words into options (in command-line
// order) and positional arguments, after a spec of what the command takes. Non-RT, pure.
//
//   --name VALUE, --name=VALUE (unless spec.equals_form is false), --flag; a value is the next word
//   whatever it is. "-x" is an unknown option unless spec.single_dash is false (then it is a
//   positional argument); "-5", "-.5" are numbers, hence positional; a flag given a value
//   (--json=1) is an unknown option. "-h" or "--help" where an option may stand ends the parse with
//   ParsedArgs::help set.
// A mistake is an ArgError naming the bad argument; hdtorquectl answers it with exit code 2
// (kExitUsage). Each command words its own messages (ArgError::message is the default wording).
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace hdtorque::ctl::cli {

struct OptionSpec {
  std::string name;         // without the dashes: "axis"
  bool takes_value = true;  // false: a flag (--json, --locked)
};

struct ParsedOption {
  std::string name;   // as in OptionSpec
  std::string value;  // "" for a flag
};

struct ArgError {
  enum class Kind {
    unknown_option,       // not in the spec
    missing_value,        // an option that takes a value is the last word
    unexpected_argument,  // a positional argument where the command takes none (or no more)
    invalid_value,        // refused by the spec's check
  };
  Kind kind = Kind::unknown_option;
  std::string arg;      // the word as the user wrote it ("--wat", "--socket=x", "stray"); for missing_value
                        // and invalid_value the option ("--axis")
  std::string detail;   // invalid_value: the check's message
  std::string message() const;  // default wording, e.g. "unknown option '--wat'"
};

struct ArgSpec {
  std::vector<OptionSpec> options;
  bool equals_form = true;         // --name=VALUE
  bool single_dash = true;         // "-x" is an (unknown) option; false: a positional argument
  std::size_t max_positional = static_cast<std::size_t>(-1);  // more: unexpected_argument
  bool stop_at_positional = false; // the first positional argument ends the options (global options)
  // An option the spec does not know takes the next word as its value, so that a missing value is
  // reported before the unknown name (how every command but design and the global options read).
  bool unknown_takes_value = true;
  // Reading one of these flags ends the parse (--version: what follows is not looked at).
  std::vector<std::string> stop_after;
  // Called for every option as it is read, in command-line order; a message refuses it (invalid_value).
  std::function<std::optional<std::string>(const ParsedOption&)> check;
};

struct ParsedArgs {
  std::vector<ParsedOption> options;    // in command-line order, repeats kept
  std::vector<std::string> positional;
  std::size_t next = 0;                 // index of the first word not read (stop_at_positional)
  bool help = false;                    // stopped at -h or --help (next is its index)

  bool has(const std::string& name) const;
  // The value of the last `name` given, or nullopt.
  std::optional<std::string> value(const std::string& name) const;
};

std::variant<ParsedArgs, ArgError> parse_args(const std::vector<std::string>& words, const ArgSpec& spec,
                                             std::size_t first = 0);

// True for "-5", "-0.5", "-.5": a negative number, not an option.
bool looks_like_negative_number(const std::string& word);

}  // namespace hdtorque::ctl::cli
