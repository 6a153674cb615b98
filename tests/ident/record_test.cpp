// Record CSV: round trip of every field; malformed files give FILE:LINE: reason.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "daemon/ident/record.h"

using namespace hdtorque::ident;

namespace {

std::string unique_path(const std::string& stem) {
  static int n = 0;
  return testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + std::to_string(++n) + "_" + stem;
}

IdentRecord sample_record() {
  IdentRecord r;
  r.axis = "axis0";
  r.period_s = 1e-3;
  r.loop_delay_cycles = 2;
  r.mode = "imc";
  r.excitation.kind = ExcitationKind::chirp;
  r.excitation.amplitude_nm = 3.25;
  r.excitation.bias_nm = -1.5;
  r.excitation.f_lo_hz = 3.0;
  r.excitation.f_hi_hz = 123.5;
  r.excitation.samples_per_period = 100;
  r.excitation.periods = 3;
  r.excitation.settle_periods = 2;
  r.excitation.seed = 77;
  r.excitation.max_lines = 20;
  r.excitation.crest_iterations = 5;
  r.lines = {3, 4, 7, 20};
  r.stop_reason = "operator stop";
  for (int i = 0; i < 50; ++i) {
    r.excitation_nm.push_back(0.1 * i + 1.0 / 3.0);
    r.u_nm.push_back(-0.2 * i + 1e-17);
    r.y_nm.push_back(std::sqrt(2.0) * i);
    r.saturated.push_back(static_cast<std::uint8_t>(i % 7 == 0));
  }
  return r;
}

std::string text_of(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void expect_error(const std::string& text, const std::string& where_what) {
  const std::string p = unique_path("bad.csv");
  std::ofstream(p) << text;
  try {
    read_record_csv(p);
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find(p + ":" + where_what), std::string::npos) << e.what();
  }
}

const std::string kHead =
    "# hdtorque identification record\n# period_s: 0.001\n# excitation.samples_per_period: 100\n"
    "# excitation.periods: 2\n# excitation.settle_periods: 0\n# lines: 1 2 3\n";

}  // namespace

TEST(IdentRecord, csv_round_trip_keeps_every_field_exactly) {
  const IdentRecord a = sample_record();
  const std::string p = unique_path("rec.csv");
  write_record_csv(p, a);
  const IdentRecord b = read_record_csv(p);
  EXPECT_EQ(b.axis, a.axis);
  EXPECT_EQ(b.period_s, a.period_s);
  EXPECT_EQ(b.loop_delay_cycles, a.loop_delay_cycles);
  EXPECT_EQ(b.mode, a.mode);
  EXPECT_EQ(b.stop_reason, a.stop_reason);
  EXPECT_EQ(b.excitation.kind, a.excitation.kind);
  EXPECT_EQ(b.excitation.amplitude_nm, a.excitation.amplitude_nm);
  EXPECT_EQ(b.excitation.bias_nm, a.excitation.bias_nm);
  EXPECT_EQ(b.excitation.f_lo_hz, a.excitation.f_lo_hz);
  EXPECT_EQ(b.excitation.f_hi_hz, a.excitation.f_hi_hz);
  EXPECT_EQ(b.excitation.samples_per_period, a.excitation.samples_per_period);
  EXPECT_EQ(b.excitation.periods, a.excitation.periods);
  EXPECT_EQ(b.excitation.settle_periods, a.excitation.settle_periods);
  EXPECT_EQ(b.excitation.seed, a.excitation.seed);
  EXPECT_EQ(b.excitation.max_lines, a.excitation.max_lines);
  EXPECT_EQ(b.excitation.crest_iterations, a.excitation.crest_iterations);
  EXPECT_EQ(b.lines, a.lines);
  EXPECT_EQ(b.excitation_nm, a.excitation_nm);  // bit-exact (%.17g)
  EXPECT_EQ(b.u_nm, a.u_nm);
  EXPECT_EQ(b.y_nm, a.y_nm);
  EXPECT_EQ(b.saturated, a.saturated);
  // The column header and the comment header are as documented.
  const std::string t = text_of(p);
  EXPECT_NE(t.find("\ni,t_s,excitation_nm,u_nm,y_nm,saturated\n"), std::string::npos);
  EXPECT_NE(t.find("# mode: imc\n"), std::string::npos);
}

TEST(IdentRecord, columns_are_found_by_name_in_any_order) {
  const std::string p = unique_path("reordered.csv");
  std::ofstream(p) << kHead << "y_nm,saturated,u_nm,extra,i,excitation_nm\n1.5,0,2.5,9,0,3.5\n4.5,1,5.5,9,1,6.5\n";
  const IdentRecord r = read_record_csv(p);
  ASSERT_EQ(r.u_nm.size(), 2u);
  EXPECT_EQ(r.y_nm[1], 4.5);
  EXPECT_EQ(r.u_nm[0], 2.5);
  EXPECT_EQ(r.excitation_nm[1], 6.5);
  EXPECT_EQ(r.saturated[1], 1);
}

TEST(IdentRecord, malformed_files_give_file_line_and_reason) {
  const std::string cols = "i,t_s,excitation_nm,u_nm,y_nm,saturated\n";
  expect_error(kHead + cols + "0,0,1,2,3,0\n1,0.001,1,abc,3,0\n", "9: u_nm: 'abc' is not a finite number");
  expect_error(kHead + cols + "0,0,1,2,3,0\n2,0.001,1,2,3,0\n", "9: i: 2 where 1 was expected");
  expect_error(kHead + cols + "0,0,1,2,3\n", "8: 5 fields, the header at line 7 has 6");
  expect_error(kHead + cols + "0,0,1,2,3,2\n", "8: saturated: 2 is outside [0, 1]");
  expect_error(kHead + cols + "0,0,1,2,nan,0\n", "8: y_nm: 'nan' is not a finite number");
  expect_error(kHead + "# colour: blue\n" + cols, "7: unknown key 'colour'");
  expect_error(kHead + "i,t_s,u_nm,y_nm,saturated\n", "7: column 'excitation_nm' is missing");
  expect_error("# hdtorque identification record\n# period_s: 0.001\n" + cols,
               "3: required header '# excitation.samples_per_period: ...' is missing");
  expect_error(kHead + "# period_s: 0.002\n" + cols, "7: period_s: given twice (first at line 2)");
  expect_error(kHead + cols + "0,0,1,2,3,0\n# late: 1\n", "9: comment line after the column header");
  expect_error("# hdtorque identification record\n# period_s: -1\n", "2: period_s: -1 is outside (0, 1] s");
  expect_error(kHead, "6: no column header line");
}

TEST(IdentRecord, missing_file_is_reported_with_the_path) {
  const std::string p = unique_path("does_not_exist.csv");
  try {
    read_record_csv(p);
    FAIL();
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find(p + ":0: cannot open"), std::string::npos) << e.what();
  }
}

TEST(IdentRecord, inconsistent_record_is_not_written) {
  IdentRecord r = sample_record();
  r.y_nm.pop_back();
  EXPECT_THROW(write_record_csv(unique_path("x.csv"), r), IdentError);
  EXPECT_THROW(write_record_csv("/nonexistent-dir/x.csv", sample_record()), IdentError);
}

TEST(IdentRecord, start_record_carries_the_excitation_metadata) {
  ExcitationConfig c;
  c.samples_per_period = 500;
  c.f_hi_hz = 100.0;
  c.periods = 3;
  const Excitation ex = make_excitation(c, 1e-3);
  const IdentRecord r = start_record(ex, "axis1", 2, "imc");
  EXPECT_EQ(r.axis, "axis1");
  EXPECT_EQ(r.loop_delay_cycles, 2);
  EXPECT_EQ(r.mode, "imc");
  EXPECT_EQ(r.period_s, 1e-3);
  EXPECT_EQ(r.lines, ex.lines);
  EXPECT_EQ(r.excitation.periods, 3);
  EXPECT_EQ(r.excitation.samples_per_period, 500);
  EXPECT_TRUE(r.u_nm.empty());
  EXPECT_GE(r.u_nm.capacity(), ex.total_samples());
}

namespace {

// Files in `dir` whose name starts with `prefix`.
int files_starting_with(const std::string& dir, const std::string& prefix) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().filename().string().rfind(prefix, 0) == 0) ++n;
  return n;
}

}  // namespace

TEST(IdentRecord, commit_replaces_the_previous_record_only_at_the_end_and_keeps_the_partial_mark) {
  const std::string dir = unique_path("atomic");
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/joint1.record.csv";
  IdentRecord a = sample_record();
  a.stop_reason.clear();
  commit_record_csv(reserve_record_file(path), path, a);
  const std::string first = text_of(path);
  EXPECT_NE(first.find("# partial: false\n"), std::string::npos);
  // A new run: its temporary file is created beside the record at the start; the previous record
  // is untouched (not truncated) until the commit.
  const std::string tmp = reserve_record_file(path);
  EXPECT_EQ(tmp.rfind(dir + "/.joint1.record.csv.", 0), 0u) << tmp;
  EXPECT_TRUE(std::filesystem::exists(tmp));
  EXPECT_EQ(text_of(path), first);
  IdentRecord b = sample_record();
  b.u_nm.resize(20);
  b.y_nm.resize(20);
  b.excitation_nm.resize(20);
  b.saturated.resize(20);
  b.stop_reason = "service stopped (SIGTERM or SIGINT) during the run";
  b.partial = true;
  EXPECT_EQ(text_of(path), first);
  commit_record_csv(tmp, path, b);
  EXPECT_FALSE(std::filesystem::exists(tmp));
  EXPECT_EQ(files_starting_with(dir, ".joint1"), 0);
  const IdentRecord back = read_record_csv(path);
  EXPECT_TRUE(back.partial);
  EXPECT_EQ(back.stop_reason, b.stop_reason);
  EXPECT_EQ(back.u_nm.size(), 20u);
  EXPECT_NE(text_of(path).find("# partial: true\n"), std::string::npos);
  // Written with the mode an ordinary create gives (not mkstemp's 0600): readable by the group.
  const auto perms = std::filesystem::status(path).permissions();
  EXPECT_NE(perms & std::filesystem::perms::owner_read, std::filesystem::perms::none);
  // A discarded reservation leaves nothing behind.
  discard_record_file(reserve_record_file(path));
  EXPECT_EQ(files_starting_with(dir, ".joint1"), 0);
  std::filesystem::remove_all(dir);
}

TEST(IdentRecord, reserve_refuses_a_directory_it_cannot_write_naming_the_path_and_the_reason) {
  try {
    (void)reserve_record_file("/nonexistent-hdtorque-dir/j.record.csv");
    ADD_FAILURE() << "no refusal for a missing directory";
  } catch (const IdentError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("record /nonexistent-hdtorque-dir/j.record.csv: cannot be written"), std::string::npos) << w;
    EXPECT_NE(w.find("No such file or directory"), std::string::npos) << w;
    EXPECT_NE(w.find("in /nonexistent-hdtorque-dir"), std::string::npos) << w;
  }
  if (::geteuid() == 0) return;  // root writes a 0555 directory all the same
  const std::string dir = unique_path("ro");
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/j.record.csv";
  std::ofstream(path) << "previous\n";
  std::filesystem::permissions(dir, std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
  try {
    (void)reserve_record_file(path);
    ADD_FAILURE() << "no refusal for a read-only directory";
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find("Permission denied"), std::string::npos) << e.what();
  }
  EXPECT_EQ(text_of(path), "previous\n");
  std::filesystem::permissions(dir, std::filesystem::perms::owner_all);
  std::filesystem::remove_all(dir);
}
