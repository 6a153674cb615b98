// hdtorqued's telemetry CSV (--telemetry FILE: a header line, then one row per axis and cycle) read
// back in a test. The writer flushes periodically, so a file read while the daemon runs may end in a
// partial line: rows whose field count differs from the header's are skipped.
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

namespace hdtorque::test {

struct TelemetryCsv {
  std::map<std::string, std::size_t> col;  // column name -> index
  std::vector<std::vector<double>> rows;

  bool has(const std::string& c) const { return col.count(c) != 0; }
  // rows[r][c]; throws std::out_of_range for an unknown column (a bug in the test).
  double at(std::size_t r, const std::string& c) const { return rows[r][col.at(c)]; }
  // Rows with the column `controlling` set (of one axis, or of any axis when axis < 0).
  std::size_t controlling_rows(int axis = -1) const;
};

// An empty table if the file is missing or has no header yet.
TelemetryCsv read_telemetry_csv(const std::string& path);

}  // namespace hdtorque::test
