#include "tests/support/telemetry_csv.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <utility>

namespace hdtorque::test {

std::size_t TelemetryCsv::controlling_rows(int axis) const {
  if (!has("controlling")) return 0;
  const bool by_axis = axis >= 0 && has("axis");
  std::size_t n = 0;
  for (std::size_t r = 0; r < rows.size(); ++r)
    n += at(r, "controlling") > 0.5 && (!by_axis || static_cast<int>(at(r, "axis")) == axis);
  return n;
}

TelemetryCsv read_telemetry_csv(const std::string& path) {
  TelemetryCsv c;
  std::ifstream f(path);
  std::string line;
  if (!std::getline(f, line)) return c;
  std::stringstream hs(line);
  std::string name;
  for (std::size_t i = 0; std::getline(hs, name, ','); ++i) c.col[name] = i;
  while (std::getline(f, line)) {
    std::vector<double> r;
    r.reserve(c.col.size());
    std::stringstream ls(line);
    std::string v;
    while (std::getline(ls, v, ',')) r.push_back(std::atof(v.c_str()));
    if (r.size() == c.col.size()) c.rows.push_back(std::move(r));
  }
  return c;
}

}  // namespace hdtorque::test
