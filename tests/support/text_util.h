// Small text and file helpers for tests: whole-file read/write, substitutions in config templates,
// and reading an integer out of flat JSON such as `hdtorquectl status --json` prints.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace hdtorque::test {

// The whole file; empty if it cannot be read.
std::string slurp(const std::string& path);

// Writes (replaces) the file; false if it cannot be written.
bool write_file(const std::string& path, const std::string& text);

// Replaces every occurrence of `from` (non-empty) in s, left to right, never inside a replacement.
void replace_all(std::string& s, const std::string& from, const std::string& to);

// One substitution of a config template: every `first` becomes `second`.
using Edit = std::pair<std::string, std::string>;

// Applies the edits in order. An edit whose text is not found is a bug in the test: it is reported
// as a non-fatal GoogleTest failure naming `what` (the template), and the others still apply.
std::string apply_edits(std::string s, const std::vector<Edit>& edits, const std::string& what);

// The integer after "key": in flat JSON, or -1 when the key is missing.
long json_int(const std::string& json, const std::string& key);

}  // namespace hdtorque::test
