// hdtorqued's telemetry CSV as the recorder writes it: the RT cycle (BusCycle, scripted drive on a
// virtual clock, no bus) pushes samples, TelemetryWriter drains them into a file, and the file is
// read back by column name (tests/support/telemetry_csv.h, the reader of the vcan tests).
// Columns under test: sample_age_cycles and late_sample_cycles (the sample counter).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "daemon/hdtorqued/telemetry_writer.h"
#include "tests/support/telemetry_csv.h"
#include "tests/support/stepped_test_law.h"

using namespace hdtorque;
using namespace hdtorque::daemon;
namespace fs = std::filesystem;

namespace {

// A CiA 402 drive that follows the enable sequence and answers every SYNC per a script:
// TPDO1 (statusword, torque, position) and, with the sample counter, TPDO2 = counter byte of the
// SYNC the values were taken on. Per SYNC: fresh (this SYNC's pair), drop (nothing), or a pair
// that was taken `late` SYNCs earlier (late > 0).
class ScriptedBus : public CycleIo {
 public:
  bool sample_counter = true;
  std::deque<int> script;  // per SYNC: 0 fresh, -1 nothing, L > 0 a pair sampled L SYNCs ago
  std::vector<std::uint8_t> sync_counters;  // of every SYNC sent

  std::int64_t now_ns() noexcept override { return t_; }
  void sleep_until_ns(std::int64_t d) noexcept override {
    if (d > t_) t_ = d;
  }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    if (f.id == 0x080) on_sync(f);
    if (f.id == 0x201) apply_controlword(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)));
    return true;
  }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    if (rx_.empty()) {
      if (deadline > t_) t_ = deadline;
      return false;
    }
    f = rx_.front();
    rx_.pop_front();
    t_ += 100'000;
    return true;
  }

 private:
  void on_sync(const can::CanFrame& sync) {
    const std::uint8_t c = sync.len == 1 ? sync.data[0] : 0;
    sync_counters.push_back(c);
    int step = 0;
    if (!script.empty()) {
      step = script.front();
      script.pop_front();
    }
    if (step < 0) return;
    std::uint8_t sampled = c;
    if (step > 0) {
      const auto n = sync_counters.size();
      sampled = static_cast<std::size_t>(step) < n ? sync_counters[n - 1 - static_cast<std::size_t>(step)] : c;
    }
    can::CanFrame t1;
    t1.id = 0x181;
    t1.len = 8;
    t1.data[0] = static_cast<std::uint8_t>(sw_);
    t1.data[1] = static_cast<std::uint8_t>(sw_ >> 8);
    rx_.push_back(t1);
    if (sample_counter) {
      can::CanFrame t2;
      t2.id = 0x281;
      t2.len = 1;
      t2.data[0] = sampled;
      rx_.push_back(t2);
    }
  }
  void apply_controlword(std::uint16_t cw) {
    const std::uint16_t c = cw & 0x0F;
    if ((cw & 0x02) == 0) sw_ = 0x0240;
    else if (c == 0x06) sw_ = 0x0221;
    else if (c == 0x07 && (sw_ == 0x0221 || sw_ == 0x0227)) sw_ = 0x0223;
    else if (c == 0x0F && (sw_ == 0x0223 || sw_ == 0x0227)) sw_ = 0x0227;
  }
  std::int64_t t_ = 1'000'000'000;
  std::uint16_t sw_ = 0x0240;
  std::deque<can::CanFrame> rx_;
};

class HoldLaw : public SteppedTestLaw {
 public:
  LawOutput step_from_rt(const LawInput&) noexcept override {
    LawOutput o;
    o.u_nm = 3.0;
    o.u_fb_nm = 3.0;
    return o;
  }
  void reset_from_rt() noexcept override {}
  void command_from_rt(const LawCommand&) noexcept override {}
  int harmonics(int*, double*, double*, int) const noexcept override { return 0; }
};

// One axis (node 1), 1 ms, max_missed_tpdos 3; with_counter: SYNC counter 1..240 and TPDO2 mapped.
struct Recorder {
  explicit Recorder(bool with_counter) {
    cfg.cycle.period_us = 1000;
    cfg.cycle.tpdo_deadline_us = 700;
    cfg.cycle.max_missed_tpdos = 3;
    cfg.telemetry.decimation = 1;
    AxisConfig a;
    a.node_id = 1;
    a.scaling.rated_torque_nm = 100.0;
    a.scaling.torque_limit_nm = 50.0;
    a.scaling.sensor_nm_per_lsb = 0.01;
    if (with_counter) a.pdo.sample_counter_index = 0x2111;
    cfg.axes.push_back(a);
    cfg.cycle.sync_counter_overflow = with_counter ? 240 : 0;
    bus.sample_counter = with_counter;
    std::vector<std::unique_ptr<AxisLaw>> laws;
    laws.push_back(std::make_unique<HoldLaw>());
    cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(cfg), std::move(laws), bus, *ring, stats);
    dir = fs::temp_directory_path() / ("hdt-telemetry-" + std::to_string(getpid()) + "-" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir);
    csv = (dir / "telemetry.csv").string();
  }
  ~Recorder() { fs::remove_all(dir); }
  void run(int n) {
    for (int i = 0; i < n; ++i) {
      bus.sleep_until_ns(next);
      cycle->cycle_from_rt(next, bus.now_ns());
      next += 1'000'000;
    }
  }
  // Records `script` (one entry per cycle, after `lead` fresh cycles to enable) and reads it back.
  hdtorque::test::TelemetryCsv record(int lead, const std::vector<int>& script) {
    TelemetryWriter w(*ring);
    EXPECT_EQ(w.start_recording(csv), "");
    cycle->axis(0).request = AxisRequest::run;
    for (int i = 0; i < lead; ++i) bus.script.push_back(0);
    for (int s : script) bus.script.push_back(s);
    run(lead + static_cast<int>(script.size()));
    w.stop_thread();  // drains the ring, closes the file
    return hdtorque::test::read_telemetry_csv(csv);
  }

  DaemonConfig cfg;
  ScriptedBus bus;
  std::unique_ptr<TelemetryRing> ring = std::make_unique<TelemetryRing>();  // 1.6 MB: not on the stack
  CycleStats stats;
  std::unique_ptr<BusCycle> cycle;
  fs::path dir;
  std::string csv;
  std::int64_t next = 2'000'000'000;
};

std::string first_line(const std::string& path) {
  std::ifstream in(path);
  std::string l;
  std::getline(in, l);
  return l;
}

}  // namespace

TEST(TelemetryRecorder, header_keeps_the_contract_columns_first_and_appends_the_sample_counter_columns) {
  const std::string h = TelemetryWriter::header();
  EXPECT_EQ(h.rfind("t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm,", 0), 0u) << h;
  const std::string tail = ",wakeup_late_us,turnaround_us,sample_age_cycles,late_sample_cycles\n";
  ASSERT_GE(h.size(), tail.size());
  EXPECT_EQ(h.substr(h.size() - tail.size()), tail) << h;
}

TEST(TelemetryRecorder, sample_age_counts_cycles_since_the_last_fresh_sample_and_late_samples_show_their_lateness) {
  Recorder r(true);
  // After 20 fresh cycles: 2 dropped, 1 fresh, a pair sampled 2 SYNCs ago (discarded: late 2), then
  // 5 dropped (zero torque after the 4th miss), then fresh again.
  const std::vector<int> script = {-1, -1, 0, 2, 0, 3, -1, -1, -1, -1, -1, 0, 0};
  const auto c = r.record(20, script);
  ASSERT_TRUE(c.has("sample_age_cycles") && c.has("late_sample_cycles")) << first_line(r.csv);
  ASSERT_EQ(c.rows.size(), 20u + script.size()) << "one row per cycle, every row parsed";
  EXPECT_EQ(first_line(r.csv) + "\n", TelemetryWriter::header());
  for (std::size_t i = 0; i < 20; ++i) {
    EXPECT_EQ(c.at(i, "sample_age_cycles"), 0.0) << "row " << i;
    EXPECT_EQ(c.at(i, "late_sample_cycles"), 0.0) << "row " << i;
  }
  const std::vector<double> age = {1, 2, 0, 1, 0, 1, 2, 3, 4, 5, 6, 0, 0};
  const std::vector<double> late = {0, 0, 0, 2, 0, 3, 0, 0, 0, 0, 0, 0, 0};
  for (std::size_t k = 0; k < script.size(); ++k) {
    const std::size_t i = 20 + k;
    SCOPED_TRACE("cycle " + std::to_string(k) + " of the script (" + std::to_string(script[k]) + ")");
    EXPECT_EQ(c.at(i, "sample_age_cycles"), age[k]);
    EXPECT_EQ(c.at(i, "late_sample_cycles"), late[k]);
    // The existing columns agree: a missed cycle is one whose sample is not fresh.
    EXPECT_EQ(c.at(i, "tpdo_missed"), age[k] > 0 ? 1.0 : 0.0);
  }
  // Zero torque once more than max_missed_tpdos (3) cycles passed without a fresh sample.
  for (std::size_t k = 0; k < script.size(); ++k) {
    if (age[k] > 3) {
      EXPECT_EQ(c.at(20 + k, "u_nm"), 0.0) << "cycle " << k;
    }
    if (age[k] == 0 && c.at(20 + k, "controlling") > 0.5) {
      EXPECT_EQ(c.at(20 + k, "u_nm"), 3.0) << "cycle " << k;
    }
  }
  EXPECT_EQ(r.cycle->axis(0).late_tpdos.load(), 2u) << "the two late pairs are counted in stats too";
}

TEST(TelemetryRecorder, sample_age_is_minus_one_before_the_first_fresh_sample) {
  Recorder r(true);
  const auto c = r.record(0, {-1, -1, 2, 0, 0});
  ASSERT_EQ(c.rows.size(), 5u);
  EXPECT_EQ(c.at(0, "sample_age_cycles"), -1.0);
  EXPECT_EQ(c.at(1, "sample_age_cycles"), -1.0);
  EXPECT_EQ(c.at(2, "sample_age_cycles"), -1.0) << "a late sample is not a fresh one";
  EXPECT_EQ(c.at(3, "sample_age_cycles"), 0.0);
  EXPECT_EQ(c.at(4, "sample_age_cycles"), 0.0);
}

TEST(TelemetryRecorder, without_a_sample_counter_both_columns_are_minus_one) {
  Recorder r(false);
  const auto c = r.record(10, {-1, 0, 0});
  ASSERT_EQ(c.rows.size(), 13u);
  for (std::size_t i = 0; i < c.rows.size(); ++i) {
    EXPECT_EQ(c.at(i, "sample_age_cycles"), -1.0) << "row " << i;
    EXPECT_EQ(c.at(i, "late_sample_cycles"), -1.0) << "row " << i;
  }
  EXPECT_EQ(c.at(10, "tpdo_missed"), 1.0) << "the drop is still visible as a missed TPDO";
}
