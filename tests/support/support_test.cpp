// The shared test helpers themselves: child processes (exit codes, stop with and without a timeout),
// text utilities, the telemetry CSV reader and SYNC windows of a capture with drop counts.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/bus_capture.h"
#include "tests/support/child_process.h"
#include "tests/support/telemetry_csv.h"
#include "tests/support/text_util.h"

namespace hdtorque::test {
namespace {

namespace fs = std::filesystem;

std::string temp_file(const std::string& name) {
  return (fs::temp_directory_path() / ("hdt-support-" + std::to_string(getpid()) + "-" + name)).string();
}

TEST(ChildProcess, exit_code_and_output_file_of_a_program) {
  const std::string out = temp_file("out.txt");
  EXPECT_EQ(run_to_exit({"/bin/sh", "-c", "echo hello; echo oops >&2; exit 3"}, out), 3);
  EXPECT_EQ(slurp(out), "hello\noops\n");
  EXPECT_EQ(run_to_exit({"/nonexistent/program"}, out), -1);
  fs::remove(out);
}

TEST(ChildProcess, stop_returns_the_exit_code_or_kills_after_the_timeout) {
  const std::string out = temp_file("stop.txt");
  {
    ChildProcess p({"/bin/sh", "-c", "trap 'exit 7' TERM; while :; do sleep 0.05; done"}, out);
    ASSERT_TRUE(p.started());
    ASSERT_TRUE(wait_for([&] { return p.alive(); }, 5));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the trap is set
    EXPECT_EQ(p.stop(SIGTERM, 20), 7);
    EXPECT_FALSE(p.alive());
    EXPECT_EQ(p.stop(SIGTERM, 1), 7);  // already reaped: the same answer, no signal to a stale pid
  }
  {
    ChildProcess p({"/bin/sh", "-c", "trap '' TERM; while :; do sleep 0.05; done"}, out);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_EQ(p.stop(SIGTERM, 1), -1);  // ignored SIGTERM: SIGKILLed after the timeout
    EXPECT_EQ(p.pid(), -1);
  }
  {
    ChildProcess p({"/bin/sh", "-c", "exit 0"}, out);
    EXPECT_EQ(p.wait(20), std::optional<int>(0));
  }
  {
    ChildProcess p({"/bin/sh", "-c", "trap '' TERM; while :; do sleep 0.05; done"}, out);
    ASSERT_TRUE(p.started());
    const pid_t pid = p.pid();
    EXPECT_EQ(p.kill_and_reap(), -1);  // SIGKILL: no exit code
    EXPECT_FALSE(p.alive());
    EXPECT_EQ(p.pid(), -1);
    EXPECT_NE(::kill(pid, 0), 0) << "the process is still there";
    EXPECT_EQ(p.kill_and_reap(), -1);  // already reaped: the same answer, no signal
  }
  fs::remove(out);
}

TEST(TextUtil, replace_all_apply_edits_and_json_int) {
  std::string s = "a: 200\nb: 200\n";
  replace_all(s, "200", "2000");
  EXPECT_EQ(s, "a: 2000\nb: 2000\n");
  EXPECT_EQ(apply_edits("x: 1\ny: 2\n", {{"x: 1", "x: 5"}, {"y: 2", "y: 6"}}, "a template"), "x: 5\ny: 6\n");
  EXPECT_EQ(json_int(R"({"faults_total":3,"axis0.late_tpdos": 12})", "faults_total"), 3);
  EXPECT_EQ(json_int(R"({"faults_total":3,"axis0.late_tpdos": 12})", "axis0.late_tpdos"), 12);
  EXPECT_EQ(json_int(R"({"faults_total":3})", "missing"), -1);
}

TEST(TelemetryCsv, reads_columns_and_skips_a_partial_last_line) {
  const std::string p = temp_file("t.csv");
  ASSERT_TRUE(write_file(p, "cycle,axis,controlling,u_nm\n1,0,0,0\n1,1,1,0.5\n2,0,1,0.25\n2,1,1,0.75\n3,0,1"));
  const TelemetryCsv c = read_telemetry_csv(p);
  ASSERT_EQ(c.rows.size(), 4u);
  EXPECT_DOUBLE_EQ(c.at(3, "u_nm"), 0.75);
  EXPECT_EQ(c.controlling_rows(), 3u);
  EXPECT_EQ(c.controlling_rows(0), 1u);
  EXPECT_EQ(c.controlling_rows(1), 2u);
  EXPECT_TRUE(read_telemetry_csv(temp_file("none.csv")).rows.empty());
  fs::remove(p);
}

CapturedFrame frame(std::uint32_t id, std::uint8_t len, std::uint32_t drops) {
  CapturedFrame f;
  f.id = id;
  f.len = len;
  f.drops = drops;
  return f;
}

TEST(CapturedFrame, u16_reads_the_little_endian_word_at_the_given_byte) {
  CapturedFrame f;
  const std::uint8_t bytes[8] = {0x27, 0x02, 0x88, 0xFE, 0x00, 0x00, 0x34, 0x12};
  for (std::size_t i = 0; i < 8; ++i) f.data[i] = bytes[i];
  EXPECT_EQ(f.u16(0), 0x0227u);  // a statusword, operation enabled
  EXPECT_EQ(static_cast<std::int16_t>(f.u16(2)), -376);
  EXPECT_EQ(f.u16(6), 0x1234u);
}

TEST(SyncWindows, a_window_is_complete_only_when_closed_by_a_sync_without_drops_in_between) {
  const std::vector<CapturedFrame> fs = {
      frame(0x181, 8, 0),                                         // before the first SYNC: no window
      frame(0x080, 0, 0), frame(0x201, 4, 0),                     // complete
      frame(0x080, 1, 0), frame(0x201, 4, 0), frame(0x201, 4, 2), // 2 lost before the second RPDO
      frame(0x080, 1, 2), frame(0x201, 4, 2),                     // complete again
      frame(0x080, 2, 2),                                         // not a SYNC: 2 data bytes
      frame(0x080, 0, 2), frame(0x201, 4, 2),                     // last: never closed
  };
  const auto ws = sync_windows(fs);
  ASSERT_EQ(ws.size(), 4u);
  EXPECT_EQ(ws[0].sync, 1u);
  EXPECT_EQ(ws[0].end, 3u);
  EXPECT_TRUE(ws[0].complete);
  EXPECT_FALSE(ws[1].complete);
  EXPECT_TRUE(ws[2].complete);
  EXPECT_EQ(ws[2].end, 9u);
  EXPECT_FALSE(ws[3].complete);
  EXPECT_EQ(ws[3].end, fs.size());
  EXPECT_EQ(sync_windows(fs, 4).size(), 2u);
}

}  // namespace
}  // namespace hdtorque::test
