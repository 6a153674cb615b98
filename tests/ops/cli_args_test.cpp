// hdtorquectl's argument parser (daemon/ctl/hdtorquectl/cli_args.h): options with and without values,
// positional arguments, help, and errors that name the bad argument.
#include "daemon/ctl/hdtorquectl/cli_args.h"

#include <gtest/gtest.h>

#include <string>
#include <variant>
#include <vector>

using namespace hdtorque::ctl::cli;

namespace {

ArgSpec value_spec() {
  ArgSpec s;
  s.options = {{"axis", true}, {"json", false}};
  return s;
}

ParsedArgs ok(const std::vector<std::string>& words, const ArgSpec& spec, std::size_t first = 0) {
  auto r = parse_args(words, spec, first);
  EXPECT_TRUE(std::holds_alternative<ParsedArgs>(r)) << std::get<ArgError>(r).message();
  return std::holds_alternative<ParsedArgs>(r) ? std::get<ParsedArgs>(r) : ParsedArgs{};
}

ArgError bad(const std::vector<std::string>& words, const ArgSpec& spec) {
  auto r = parse_args(words, spec);
  EXPECT_TRUE(std::holds_alternative<ArgError>(r));
  return std::holds_alternative<ArgError>(r) ? std::get<ArgError>(r) : ArgError{};
}

}  // namespace

TEST(CliArgs, options_take_the_next_word_or_the_equals_form_and_keep_their_order) {
  const ParsedArgs a = ok({"afc", "on", "--axis", "joint1", "--json", "--axis=2"}, value_spec());
  ASSERT_EQ(a.options.size(), 3u);
  EXPECT_EQ(a.options[0].name, "axis");
  EXPECT_EQ(a.options[0].value, "joint1");
  EXPECT_EQ(a.options[1].name, "json");
  EXPECT_EQ(a.options[2].value, "2");
  EXPECT_EQ(a.value("axis").value_or(""), "2");  // the last one given
  EXPECT_TRUE(a.has("json"));
  EXPECT_FALSE(a.value("kind").has_value());
  EXPECT_EQ(a.positional, (std::vector<std::string>{"afc", "on"}));
}

TEST(CliArgs, a_value_is_the_next_word_whatever_it_looks_like) {
  const ParsedArgs a = ok({"--axis", "--json"}, value_spec());
  ASSERT_EQ(a.options.size(), 1u);
  EXPECT_EQ(a.options[0].value, "--json");
}

TEST(CliArgs, negative_numbers_are_positional_and_other_dash_words_are_unknown_options) {
  const ParsedArgs a = ok({"reference", "set", "-3.5", "-.5"}, value_spec());
  EXPECT_EQ(a.positional, (std::vector<std::string>{"reference", "set", "-3.5", "-.5"}));
  const ArgError e = bad({"set", "-x"}, value_spec());
  EXPECT_EQ(e.kind, ArgError::Kind::unknown_option);
  EXPECT_EQ(e.message(), "unknown option '-x'");
  ArgSpec no_short = value_spec();
  no_short.single_dash = false;
  EXPECT_EQ(ok({"-x"}, no_short).positional, (std::vector<std::string>{"-x"}));
}

TEST(CliArgs, errors_name_the_bad_argument) {
  ArgError e = bad({"on", "--wat", "1"}, value_spec());
  EXPECT_EQ(e.kind, ArgError::Kind::unknown_option);
  EXPECT_EQ(e.arg, "--wat");
  EXPECT_EQ(e.message(), "unknown option '--wat'");
  e = bad({"on", "--axis"}, value_spec());
  EXPECT_EQ(e.kind, ArgError::Kind::missing_value);
  EXPECT_EQ(e.message(), "option --axis needs a value");
  e = bad({"--json=1"}, value_spec());  // a flag takes no value
  EXPECT_EQ(e.kind, ArgError::Kind::unknown_option);
  EXPECT_EQ(e.arg, "--json");
}

TEST(CliArgs, an_unknown_option_takes_a_value_unless_the_spec_says_otherwise) {
  EXPECT_EQ(bad({"--wat"}, value_spec()).kind, ArgError::Kind::missing_value);
  ArgSpec strict = value_spec();
  strict.unknown_takes_value = false;
  strict.equals_form = false;
  const ArgError e = bad({"--axis=1"}, strict);
  EXPECT_EQ(e.kind, ArgError::Kind::unknown_option);
  EXPECT_EQ(e.arg, "--axis=1");  // the word as written
  EXPECT_EQ(bad({"--wat"}, strict).kind, ArgError::Kind::unknown_option);
}

TEST(CliArgs, positional_arguments_beyond_the_limit_are_unexpected) {
  ArgSpec s = value_spec();
  s.max_positional = 1;
  EXPECT_EQ(ok({"one"}, s).positional.size(), 1u);
  const ArgError e = bad({"one", "two"}, s);
  EXPECT_EQ(e.kind, ArgError::Kind::unexpected_argument);
  EXPECT_EQ(e.message(), "unexpected argument 'two'");
}

TEST(CliArgs, the_check_refuses_a_value_in_command_line_order) {
  ArgSpec s = value_spec();
  s.check = [](const ParsedOption& o) -> std::optional<std::string> {
    if (o.name == "axis" && o.value == "9") return std::string("no such axis");
    return std::nullopt;
  };
  EXPECT_EQ(ok({"--axis", "1"}, s).options.size(), 1u);
  const ArgError e = bad({"--axis", "9", "--wat", "1"}, s);  // the first mistake wins
  EXPECT_EQ(e.kind, ArgError::Kind::invalid_value);
  EXPECT_EQ(e.message(), "--axis: no such axis");
}

TEST(CliArgs, global_options_stop_at_the_command_word_help_and_version) {
  ArgSpec g;
  g.options = {{"socket", true}, {"version", false}};
  g.stop_at_positional = true;
  g.single_dash = false;
  g.stop_after = {"version"};
  ParsedArgs a = ok({"--socket", "/s", "status", "--json"}, g);
  EXPECT_EQ(a.next, 2u);
  EXPECT_EQ(a.value("socket").value_or(""), "/s");
  EXPECT_TRUE(a.positional.empty());
  a = ok({"--version", "--bogus"}, g);
  EXPECT_TRUE(a.has("version"));
  EXPECT_EQ(a.next, 1u);
  a = ok({"-h", "--bogus"}, g);
  EXPECT_TRUE(a.help);
  EXPECT_EQ(a.next, 0u);
  // A command's words from `first` on.
  a = ok({"identify", "abort", "--axis", "1"}, value_spec(), 2);
  EXPECT_TRUE(a.positional.empty());
  EXPECT_EQ(a.value("axis").value_or(""), "1");
}

TEST(CliArgs, negative_number_test) {
  EXPECT_TRUE(looks_like_negative_number("-5"));
  EXPECT_TRUE(looks_like_negative_number("-.5"));
  EXPECT_FALSE(looks_like_negative_number("-"));
  EXPECT_FALSE(looks_like_negative_number("-x"));
  EXPECT_FALSE(looks_like_negative_number("5"));
}
