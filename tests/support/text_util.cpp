#include "tests/support/text_util.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

namespace hdtorque::test {

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

bool write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::trunc);
  f << text;
  return static_cast<bool>(f);
}

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  if (from.empty()) return;
  for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size()))
    s.replace(p, from.size(), to);
}

std::string apply_edits(std::string s, const std::vector<Edit>& edits, const std::string& what) {
  for (const auto& [from, to] : edits) {
    EXPECT_NE(s.find(from), std::string::npos) << "test bug: '" << from << "' not in " << what;
    replace_all(s, from, to);
  }
  return s;
}

long json_int(const std::string& json, const std::string& key) {
  const std::string quoted = "\"" + key + "\":";
  const auto p = json.find(quoted);
  return p == std::string::npos ? -1 : std::atol(json.c_str() + p + quoted.size());
}

}  // namespace hdtorque::test
