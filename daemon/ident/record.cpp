#include "daemon/ident/record.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

namespace hdtorque::ident {

namespace {

std::string g17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : s) {
    if (ch == sep) {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += ch;
    }
  }
  out.push_back(trim(cur));
  return out;
}

struct Reader {
  std::string path;
  int line = 0;
  [[noreturn]] void fail(const std::string& why) const {
    throw IdentError(path + ":" + std::to_string(line) + ": " + why);
  }
  double to_double(const std::string& s, const std::string& what) const {
    if (s.empty()) fail(what + ": empty value");
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
      fail(what + ": '" + s + "' is not a finite number");
    return v;
  }
  long to_long(const std::string& s, const std::string& what, long lo, long hi) const {
    if (s.empty()) fail(what + ": empty value");
    char* end = nullptr;
    errno = 0;
    const long v = std::strtol(s.c_str(), &end, 10);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE) fail(what + ": '" + s + "' is not an integer");
    if (v < lo || v > hi)
      fail(what + ": " + s + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return v;
  }
};

}  // namespace

IdentRecord start_record(const Excitation& ex, const std::string& axis, int loop_delay_cycles,
                         const std::string& mode) {
  IdentRecord r;
  r.axis = axis;
  r.period_s = ex.period_s;
  r.loop_delay_cycles = loop_delay_cycles;
  r.mode = mode;
  r.excitation = ex.cfg;
  r.lines = ex.lines;
  const std::size_t n = ex.total_samples();
  r.excitation_nm.reserve(n);
  r.u_nm.reserve(n);
  r.y_nm.reserve(n);
  r.saturated.reserve(n);
  return r;
}

void write_record_csv(const std::string& path, const IdentRecord& r) {
  const std::size_t n = r.u_nm.size();
  if (r.y_nm.size() != n || r.excitation_nm.size() != n || r.saturated.size() != n)
    throw IdentError(path + ": record columns differ in length (excitation " + std::to_string(r.excitation_nm.size()) +
                     ", u " + std::to_string(n) + ", y " + std::to_string(r.y_nm.size()) + ", saturated " +
                     std::to_string(r.saturated.size()) + ")");
  std::ofstream f(path);
  if (!f) throw IdentError(path + ": cannot open for writing");
  const ExcitationConfig& e = r.excitation;
  f << "# hdtorque identification record\n";
  f << "# axis: " << r.axis << "\n";
  f << "# period_s: " << g17(r.period_s) << "\n";
  f << "# loop_delay_cycles: " << r.loop_delay_cycles << "\n";
  f << "# mode: " << r.mode << "\n";
  f << "# stop_reason: " << r.stop_reason << "\n";
  f << "# partial: " << (r.partial ? "true" : "false") << "\n";
  f << "# excitation.kind: " << to_string(e.kind) << "\n";
  f << "# excitation.amplitude_nm: " << g17(e.amplitude_nm) << "\n";
  f << "# excitation.bias_nm: " << g17(e.bias_nm) << "\n";
  f << "# excitation.f_lo_hz: " << g17(e.f_lo_hz) << "\n";
  f << "# excitation.f_hi_hz: " << g17(e.f_hi_hz) << "\n";
  f << "# excitation.samples_per_period: " << e.samples_per_period << "\n";
  f << "# excitation.periods: " << e.periods << "\n";
  f << "# excitation.settle_periods: " << e.settle_periods << "\n";
  f << "# excitation.seed: " << e.seed << "\n";
  f << "# excitation.max_lines: " << e.max_lines << "\n";
  f << "# excitation.crest_iterations: " << e.crest_iterations << "\n";
  if (e.kind == ExcitationKind::odd_multisine) f << "# excitation.detection_group: " << e.detection_group << "\n";
  f << "# lines:";
  for (int k : r.lines) f << ' ' << k;
  f << "\n";
  f << "i,t_s,excitation_nm,u_nm,y_nm,saturated\n";
  for (std::size_t i = 0; i < n; ++i) {
    f << i << ',' << g17(static_cast<double>(i) * r.period_s) << ',' << g17(r.excitation_nm[i]) << ','
      << g17(r.u_nm[i]) << ',' << g17(r.y_nm[i]) << ',' << (r.saturated[i] ? 1 : 0) << '\n';
  }
  f.flush();
  if (!f) throw IdentError(path + ": write failed");
}

namespace {

// Applies one metadata line '# key: value' to the record.
void apply_header_key(const Reader& rd, const std::string& key, const std::string& val, IdentRecord& r) {
  ExcitationConfig& e = r.excitation;
  if (key == "axis") r.axis = val;
  else if (key == "period_s") {
    r.period_s = rd.to_double(val, key);
    if (!(r.period_s > 0.0 && r.period_s <= 1.0)) rd.fail("period_s: " + val + " is outside (0, 1] s");
  } else if (key == "loop_delay_cycles") r.loop_delay_cycles = static_cast<int>(rd.to_long(val, key, 0, 20));
  else if (key == "mode") {
    if (val != "open_loop" && val != "imc") rd.fail("mode: '" + val + "' is not open_loop or imc");
    r.mode = val;
  } else if (key == "stop_reason") r.stop_reason = val;
  else if (key == "partial") {
    if (val != "true" && val != "false") rd.fail("partial: '" + val + "' is not true or false");
    r.partial = val == "true";
  }
  else if (key == "excitation.kind") {
    try {
      e.kind = parse_excitation_kind(val);
    } catch (const IdentError& ex) {
      rd.fail(ex.what());
    }
  } else if (key == "excitation.amplitude_nm") e.amplitude_nm = rd.to_double(val, key);
  else if (key == "excitation.bias_nm") e.bias_nm = rd.to_double(val, key);
  else if (key == "excitation.f_lo_hz") e.f_lo_hz = rd.to_double(val, key);
  else if (key == "excitation.f_hi_hz") e.f_hi_hz = rd.to_double(val, key);
  else if (key == "excitation.samples_per_period")
    e.samples_per_period = static_cast<int>(rd.to_long(val, key, 64, 1000000));
  else if (key == "excitation.periods") e.periods = static_cast<int>(rd.to_long(val, key, 1, 100000));
  else if (key == "excitation.settle_periods") e.settle_periods = static_cast<int>(rd.to_long(val, key, 0, 100000));
  else if (key == "excitation.seed") e.seed = static_cast<std::uint32_t>(rd.to_long(val, key, 0, 4294967295L));
  else if (key == "excitation.max_lines") e.max_lines = static_cast<int>(rd.to_long(val, key, 0, 1000000));
  else if (key == "excitation.crest_iterations") e.crest_iterations = static_cast<int>(rd.to_long(val, key, 0, 1000));
  else if (key == "excitation.detection_group") e.detection_group = static_cast<int>(rd.to_long(val, key, 2, 64));
  else if (key == "lines") {
    std::istringstream is(val);
    std::string tok;
    while (is >> tok) {
      const long k = rd.to_long(tok, "lines", 1, 1000000);
      if (!r.lines.empty() && k <= r.lines.back()) rd.fail("lines: " + tok + " is not above the previous bin");
      r.lines.push_back(static_cast<int>(k));
    }
    if (r.lines.empty()) rd.fail("lines: no bins given");
  } else {
    rd.fail("unknown key '" + key + "'");
  }
}

// The state of reading one record file.
struct RecordParse {
  std::map<std::string, int> seen;         // metadata key -> its line
  std::map<std::string, std::size_t> col;  // column name -> its index
  bool header_done = false;
  int header_line = 0;
  long expect_i = 0;
};

// A '#' line: the title (line 1) or '# key: value'.
void read_comment_line(const Reader& rd, const std::string& line, RecordParse& ps, IdentRecord& r) {
  if (ps.header_done) rd.fail("comment line after the column header");
  const std::string body = trim(line.substr(1));
  const auto colon = body.find(':');
  if (colon == std::string::npos) {
    if (rd.line == 1) return;  // title line
    rd.fail("comment line is not '# key: value'");
  }
  const std::string key = trim(body.substr(0, colon));
  const std::string val = trim(body.substr(colon + 1));
  if (ps.seen.count(key)) rd.fail(key + ": given twice (first at line " + std::to_string(ps.seen[key]) + ")");
  ps.seen[key] = rd.line;
  apply_header_key(rd, key, val, r);
}

// The column header, after the required metadata.
void read_column_header(const Reader& rd, const std::string& line, RecordParse& ps) {
  static const char* required[] = {"period_s", "excitation.samples_per_period", "excitation.periods",
                                   "excitation.settle_periods", "lines"};
  for (const char* k : required)
    if (!ps.seen.count(k)) rd.fail(std::string("required header '# ") + k + ": ...' is missing before the columns");
  const auto names = split(line, ',');
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (ps.col.count(names[c])) rd.fail("column '" + names[c] + "' given twice");
    ps.col[names[c]] = c;
  }
  for (const char* k : {"i", "excitation_nm", "u_nm", "y_nm", "saturated"})
    if (!ps.col.count(k)) rd.fail(std::string("column '") + k + "' is missing in the header");
  ps.header_done = true;
  ps.header_line = rd.line;
}

// One sample row.
void read_sample_row(const Reader& rd, const std::string& line, RecordParse& ps, IdentRecord& r) {
  auto& col = ps.col;
  const auto cells = split(line, ',');
  if (cells.size() != col.size())
    rd.fail(std::to_string(cells.size()) + " fields, the header at line " + std::to_string(ps.header_line) + " has " +
            std::to_string(col.size()));
  const long i = rd.to_long(cells[col["i"]], "i", 0, 1L << 40);
  if (i != ps.expect_i) rd.fail("i: " + cells[col["i"]] + " where " + std::to_string(ps.expect_i) + " was expected");
  ++ps.expect_i;
  r.excitation_nm.push_back(rd.to_double(cells[col["excitation_nm"]], "excitation_nm"));
  r.u_nm.push_back(rd.to_double(cells[col["u_nm"]], "u_nm"));
  r.y_nm.push_back(rd.to_double(cells[col["y_nm"]], "y_nm"));
  r.saturated.push_back(static_cast<std::uint8_t>(rd.to_long(cells[col["saturated"]], "saturated", 0, 1)));
}

}  // namespace

IdentRecord read_record_csv(const std::string& path) {
  Reader rd{path, 0};
  std::ifstream f(path);
  if (!f) rd.fail("cannot open the record file");
  IdentRecord r;
  RecordParse ps;
  std::string line;
  while (std::getline(f, line)) {
    ++rd.line;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    if (line[0] == '#') read_comment_line(rd, line, ps, r);
    else if (!ps.header_done) read_column_header(rd, line, ps);
    else read_sample_row(rd, line, ps, r);
  }
  if (f.bad()) rd.fail("read error");
  if (!ps.header_done) {
    rd.line = std::max(rd.line, 1);
    rd.fail("no column header line (i,t_s,excitation_nm,u_nm,y_nm,saturated)");
  }
  return r;
}

namespace {

std::string dir_of(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

mode_t process_umask() {
  std::ifstream st("/proc/self/status");
  for (std::string line; std::getline(st, line);)
    if (line.rfind("Umask:", 0) == 0) return static_cast<mode_t>(std::strtoul(line.c_str() + 6, nullptr, 8));
  return 022;
}

}  // namespace

std::string reserve_record_file(const std::string& path) {
  const std::string dir = dir_of(path);
  const std::string name = path.substr(path.rfind('/') == std::string::npos ? 0 : path.rfind('/') + 1);
  if (name.empty()) throw IdentError("record " + path + ": names a directory, not a file");
  std::string tmpl = dir + "/." + name + ".XXXXXX";
  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) {
    const int e = errno;
    throw IdentError("record " + path + ": cannot be written: " + std::strerror(e) + " (creating a file in " + dir +
                     " as uid " + std::to_string(::geteuid()) + ")");
  }
  // mkstemp makes the file 0600; the record gets the mode an ordinary create would give it (0666
  // less the umask), read from /proc without changing the process' umask (other threads create files).
  ::fchmod(fd, 0666 & ~process_umask());
  ::close(fd);
  return tmpl;
}

void discard_record_file(const std::string& tmp_path) noexcept {
  if (!tmp_path.empty()) ::unlink(tmp_path.c_str());
}

void commit_record_csv(const std::string& tmp_path, const std::string& path, const IdentRecord& rec) {
  try {
    write_record_csv(tmp_path, rec);
    const int fd = ::open(tmp_path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || ::fsync(fd) != 0) {
      const int e = errno;
      if (fd >= 0) ::close(fd);
      throw IdentError(tmp_path + ": cannot be flushed to disk: " + std::strerror(e));
    }
    ::close(fd);
    if (::rename(tmp_path.c_str(), path.c_str()) != 0)
      throw IdentError(path + ": cannot replace it with " + tmp_path + ": " + std::strerror(errno));
  } catch (...) {
    discard_record_file(tmp_path);
    throw;
  }
}

}  // namespace hdtorque::ident
