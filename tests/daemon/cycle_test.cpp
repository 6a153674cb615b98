// The RT cycle against a scripted drive on a virtual clock: no bus, no real time.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <deque>
#include <string>
#include <thread>
#include <utility>
#include <memory>
#include <vector>

#include "daemon/hdtorqued/axis_supervisor.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "tests/support/cia402_statusword.h"
#include "tests/support/stepped_test_law.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

// A minimal CiA 402 device answering every SYNC with TPDO1, applying the last RPDO1.
struct FakeDrive {
  std::uint8_t node = 1;
  std::uint16_t sw = 0x0240;  // switch on disabled
  std::int16_t sensor_lsb = 0;
  std::int32_t counts = 0;
  std::int16_t last_target_permille = 0;
  std::vector<std::uint16_t> controlwords;
  bool silent = false;
  bool fault = false;
  // Sample counter: TPDO2 (0x280 + node, 1 byte) carries the counter byte of the SYNC the values were
  // sampled on. `delay` SYNCs between sampling and sending (frames of one SYNC stay together).
  bool sample_counter = false;
  bool counter_frame = true;  // false: TPDO2 is not sent (only TPDO1)
  std::uint32_t delay = 0;
  std::deque<std::vector<can::CanFrame>> pipeline;

  std::vector<can::CanFrame> on_sync(const can::CanFrame& sync) {
    std::vector<can::CanFrame> now{tpdo()};
    if (sample_counter && counter_frame) {
      can::CanFrame c;
      c.id = 0x280u + node;
      c.len = 1;
      c.data[0] = sync.len == 1 ? sync.data[0] : 0;
      now.push_back(c);
    }
    pipeline.push_back(now);
    std::vector<can::CanFrame> out;
    while (pipeline.size() > delay) {
      for (const auto& f : pipeline.front()) out.push_back(f);
      pipeline.pop_front();
    }
    return out;
  }

  void apply_controlword(std::uint16_t cw) {
    controlwords.push_back(cw);
    sw = test::cia402_statusword_after(sw, cw, fault);
  }
  can::CanFrame tpdo() const {
    can::CanFrame f;
    f.id = 0x180u + node;
    f.len = 8;
    const std::uint16_t s = fault ? 0x0208 : sw;
    f.data[0] = static_cast<std::uint8_t>(s);
    f.data[1] = static_cast<std::uint8_t>(s >> 8);
    f.data[2] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(sensor_lsb));
    f.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(sensor_lsb) >> 8);
    const auto c = static_cast<std::uint32_t>(counts);
    for (int i = 0; i < 4; ++i) f.data[static_cast<std::size_t>(4 + i)] = static_cast<std::uint8_t>(c >> (8 * i));
    return f;
  }
};

class FakeIo : public CycleIo {
 public:
  std::int64_t t = 1'000'000'000;
  std::vector<FakeDrive*> drives;
  std::deque<can::CanFrame> rx;
  std::vector<can::CanFrame> sent;
  std::int64_t response_delay_ns = 100'000;
  bool tpdo_after_deadline = false;

  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override { if (d > t) t = d; }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    sent.push_back(f);
    if (f.id == 0x080) {
      for (auto* d : drives)
        if (!d->silent) {
          for (const auto& frame : d->on_sync(f)) {
            if (tpdo_after_deadline) late.push_back(frame);
            else rx.push_back(frame);
          }
        }
    }
    for (auto* d : drives)
      if (f.id == 0x200u + d->node) {
        d->apply_controlword(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)));
        d->last_target_permille = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8));
      }
    return true;
  }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    if (rx.empty()) {
      if (deadline > t) t = deadline;  // waited in vain
      // frames that were "on the wire" too long arrive after the deadline
      for (auto& l : late) rx.push_back(l);
      late.clear();
      return false;
    }
    f = rx.front();
    rx.pop_front();
    t += response_delay_ns;
    return true;
  }
  std::size_t count(std::uint32_t id) const {
    std::size_t n = 0;
    for (const auto& f : sent) n += f.id == id;
    return n;
  }
  std::deque<can::CanFrame> late;
};

class ConstLaw : public SteppedTestLaw {
 public:
  double u = 5.0;
  int resets = 0, steps = 0;
  std::vector<LawInput> inputs;
  LawOutput step_from_rt(const LawInput& in) noexcept override {
    ++steps;
    inputs.push_back(in);
    LawOutput o;
    o.u_nm = u;
    o.r_nm = 1.0;
    o.u_fb_nm = u;
    return o;
  }
  void reset_from_rt() noexcept override { ++resets; }
  void command_from_rt(const LawCommand& c) noexcept override {
    if (c.kind == LawCommand::Kind::reference_constant) u = c.a;
  }
  std::vector<double> holds;  // applied command of each hold_from_rt()
  void hold_from_rt(double applied_nm) noexcept override { holds.push_back(applied_nm); }
  int harmonics(int*, double*, double*, int) const noexcept override { return 0; }
};

DaemonConfig make_config(int axes) {
  DaemonConfig c;
  c.cycle.period_us = 1000;
  c.cycle.tpdo_deadline_us = 700;
  c.cycle.max_missed_tpdos = 3;
  c.shutdown.ramp_ms = 10;
  c.telemetry.decimation = 1;
  c.canopen.master_heartbeat_ms = 0;  // the BusCycleMasterHeartbeat tests turn it on
  for (int i = 0; i < axes; ++i) {
    AxisConfig a;
    a.node_id = static_cast<std::uint8_t>(i + 1);
    a.scaling.rated_torque_nm = 100.0;
    a.scaling.torque_limit_nm = 50.0;
    a.scaling.sensor_nm_per_lsb = 0.01;
    c.axes.push_back(a);
  }
  return c;
}

struct Rig {
  // sync_counter_overflow > 0: SYNC with counter and every axis' sample counter mapped (0x2111:00).
  explicit Rig(int n_axes = 1, std::uint8_t sync_counter_overflow = 0) : cfg(make_config(n_axes)) {
    cfg.cycle.sync_counter_overflow = sync_counter_overflow;
    if (sync_counter_overflow)
      for (auto& a : cfg.axes) a.pdo.sample_counter_index = 0x2111;
    std::vector<std::unique_ptr<AxisLaw>> laws;
    for (int i = 0; i < n_axes; ++i) {
      auto l = std::make_unique<ConstLaw>();
      law.push_back(l.get());
      laws.push_back(std::move(l));
      drive.push_back(std::make_unique<FakeDrive>());
      drive.back()->node = static_cast<std::uint8_t>(i + 1);
      drive.back()->sample_counter = sync_counter_overflow != 0;
      io.drives.push_back(drive.back().get());
    }
    ring = std::make_unique<TelemetryRing>();
    stats = std::make_unique<CycleStats>();
    cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(cfg), std::move(laws), io, *ring, *stats);
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) {
      const std::int64_t d = next;
      io.sleep_until_ns(d);
      cycle->cycle_from_rt(d, io.now_ns());
      next += 1'000'000;
    }
  }
  DaemonConfig cfg;
  FakeIo io;
  std::vector<ConstLaw*> law;
  std::vector<std::unique_ptr<FakeDrive>> drive;
  std::unique_ptr<TelemetryRing> ring;
  std::unique_ptr<CycleStats> stats;
  std::unique_ptr<BusCycle> cycle;
  std::int64_t next = 2'000'000'000;
};

}  // namespace

TEST(BusCycle, enables_the_drive_with_shutdown_switch_on_enable_operation_then_applies_torque) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  const auto& cw = r.drive[0]->controlwords;
  ASSERT_GE(cw.size(), 4u);
  EXPECT_EQ(cw[0], 0x0006);
  EXPECT_EQ(cw[1], 0x0007);
  EXPECT_EQ(cw[2], 0x000F);
  EXPECT_EQ(r.drive[0]->sw, 0x0227);
  // 5 Nm of 100 Nm rated = 50 per mille, only once operation enabled was reported.
  EXPECT_EQ(r.drive[0]->last_target_permille, 50);
  EXPECT_EQ(r.law[0]->resets, 1);
  EXPECT_TRUE(r.cycle->axis(0).controlling.load());
}

TEST(BusCycle, axis_that_is_off_gets_no_rpdo_while_the_other_runs) {
  Rig r(2);
  r.cycle->axis(1).request = AxisRequest::run;
  r.run(6);
  EXPECT_EQ(r.io.count(0x080), 6u);
  EXPECT_EQ(r.io.count(0x201), 0u);
  EXPECT_EQ(r.io.count(0x202), 6u);
  EXPECT_EQ(r.drive[1]->last_target_permille, 50);
  EXPECT_EQ(r.stats->missed_tpdos.load(), 0u);
}

TEST(BusCycle, sends_sync_first_and_one_rpdo_per_axis_sharing_the_sync) {
  Rig r(2);
  r.cycle->axis(0).request = AxisRequest::enable;
  r.cycle->axis(1).request = AxisRequest::enable;
  r.run(3);
  ASSERT_EQ(r.io.sent.size(), 9u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(r.io.sent[static_cast<std::size_t>(3 * k)].id, 0x080u);
    EXPECT_EQ(r.io.sent[static_cast<std::size_t>(3 * k)].len, 0);
    EXPECT_EQ(r.io.sent[static_cast<std::size_t>(3 * k + 1)].id, 0x201u);
    EXPECT_EQ(r.io.sent[static_cast<std::size_t>(3 * k + 2)].id, 0x202u);
  }
  EXPECT_EQ(r.stats->missed_tpdos.load(), 0u);
}

TEST(BusCycle, no_sync_and_no_rpdo_while_every_axis_is_off) {
  Rig r;
  r.run(3);
  EXPECT_EQ(r.io.count(0x080), 0u);
  EXPECT_EQ(r.cycle->sync_count(), 0u);
  EXPECT_EQ(r.io.count(0x201), 0u);
  EXPECT_EQ(r.stats->missed_tpdos.load(), 0u);
}

TEST(BusCycle, holds_the_command_for_max_missed_tpdos_then_goes_to_zero_torque) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  ASSERT_EQ(r.drive[0]->last_target_permille, 50);
  r.drive[0]->silent = true;
  r.run(3);  // 3 misses: within max_missed_tpdos = 3, command held
  EXPECT_EQ(r.drive[0]->last_target_permille, 50);
  r.run(1);  // 4th miss: stale
  EXPECT_EQ(r.drive[0]->last_target_permille, 0);
  EXPECT_TRUE(r.cycle->axis(0).stale.load());
  EXPECT_EQ(r.stats->missed_tpdos.load(), 4u);
  // Measurements back: the law is reset before it acts again.
  r.drive[0]->silent = false;
  const int resets = r.law[0]->resets;
  r.run(2);
  EXPECT_EQ(r.law[0]->resets, resets + 1);
  EXPECT_EQ(r.drive[0]->last_target_permille, 50);
}

TEST(BusCycle, tpdo_that_arrives_after_the_deadline_is_discarded_next_cycle_not_used) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  const int steps = r.law[0]->steps;
  r.io.tpdo_after_deadline = true;
  r.run(2);
  EXPECT_EQ(r.law[0]->steps, steps);  // no step on late data
  EXPECT_GE(r.cycle->axis(0).late_tpdos.load(), 1u);
  EXPECT_EQ(r.cycle->axis(0).missed_tpdos.load(), 2u);
}

TEST(BusCycle, ramp_down_reaches_zero_torque_within_the_configured_time) {
  Rig r;
  r.law[0]->u = 40.0;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  ASSERT_EQ(r.drive[0]->last_target_permille, 400);
  r.cycle->axis(0).request = AxisRequest::ramp_down;
  std::vector<int> seen;
  for (int i = 0; i < 12; ++i) {
    r.run(1);
    seen.push_back(r.drive[0]->last_target_permille);
  }
  for (std::size_t i = 1; i < seen.size(); ++i) EXPECT_LE(seen[i], seen[i - 1]);
  EXPECT_GT(seen[0], 300);                 // starts near the running value
  EXPECT_EQ(seen[10], 0);                  // 10 ms ramp at 1 ms
  EXPECT_TRUE(r.cycle->axis(0).ramp_done.load());
}

TEST(BusCycle, fault_statusword_zeroes_torque_and_fault_reset_sends_a_rising_edge) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  r.drive[0]->fault = true;
  r.run(2);
  EXPECT_EQ(r.drive[0]->last_target_permille, 0);
  EXPECT_FALSE(r.cycle->axis(0).controlling.load());
  r.drive[0]->controlwords.clear();
  r.cycle->axis(0).request = AxisRequest::fault_reset;
  r.run(4);
  const auto& cw = r.drive[0]->controlwords;
  bool low_then_high = false;
  for (std::size_t i = 1; i < cw.size(); ++i)
    if ((cw[i - 1] & 0x80) == 0 && (cw[i] & 0x80) != 0) low_then_high = true;
  EXPECT_TRUE(low_then_high);
  EXPECT_FALSE(r.drive[0]->fault);
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(5);
  EXPECT_EQ(r.drive[0]->last_target_permille, 50);
}

TEST(BusCycle, torque_is_clamped_to_the_limit_and_non_finite_commands_become_zero) {
  Rig r;
  r.law[0]->u = 500.0;  // limit 50 Nm
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  EXPECT_EQ(r.drive[0]->last_target_permille, 500);
  r.law[0]->u = std::nan("");
  r.run(1);
  EXPECT_EQ(r.drive[0]->last_target_permille, 0);
}

TEST(BusCycle, decodes_sensor_torque_and_position_into_the_law_input) {
  Rig r;
  r.drive[0]->sensor_lsb = -1234;   // -12.34 Nm
  r.drive[0]->counts = -7;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  ASSERT_FALSE(r.law[0]->inputs.empty());
  EXPECT_NEAR(r.law[0]->inputs.back().y_nm, -12.34, 1e-12);
  EXPECT_EQ(r.law[0]->inputs.back().counts, -7);
  EXPECT_NEAR(r.law[0]->inputs.back().t_s, 0.006, 1e-12);  // SYNC index x period
}

TEST(BusCycle, telemetry_is_decimated_and_a_full_ring_counts_drops_without_blocking) {
  Rig r;
  r.cfg.telemetry.decimation = 1;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(20000);  // ring holds 16383
  EXPECT_EQ(r.ring->size(), TelemetryRing::capacity());
  EXPECT_EQ(r.ring->drops(), 20000u - TelemetryRing::capacity());
  TelemetrySample s;
  ASSERT_TRUE(r.ring->try_pop(s));
  EXPECT_EQ(s.cycle, 1u);
}

TEST(BusCycle, run_time_commands_reach_the_law_in_order) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(6);
  LawCommand c;
  c.kind = LawCommand::Kind::reference_constant;
  c.a = 10.0;
  ASSERT_TRUE(r.cycle->axis(0).commands.try_push(c));
  c.a = 20.0;
  ASSERT_TRUE(r.cycle->axis(0).commands.try_push(c));
  r.run(1);
  EXPECT_EQ(r.drive[0]->last_target_permille, 200);
}

TEST(BusCycleRun, absolute_schedule_counts_wakeups_and_stops_on_request) {
  Rig r;
  std::atomic<bool> stop{false};
  struct StopIo : FakeIo {};
  // Run on the fake clock: stop after some cycles from a law side effect.
  r.cycle->axis(0).request = AxisRequest::run;
  r.law[0]->u = 1.0;
  std::thread t([&] { r.cycle->run_from_rt(stop); });
  while (r.stats->cycles.load() < 50) std::this_thread::yield();
  stop = true;
  t.join();
  EXPECT_GE(r.stats->cycles.load(), 50u);
  EXPECT_EQ(r.stats->wakeup.count(), r.stats->cycles.load());
}

// ---- sample counter: TPDOs sampled on an earlier SYNC -------------------------------------------

namespace {
// Runs cycles with the sensor value = cycle number, so that a law input tells which SYNC it came from.
void run_marked(Rig& r, int n) {
  for (int i = 0; i < n; ++i) {
    r.drive[0]->sensor_lsb = static_cast<std::int16_t>(r.cycle->sync_count() + 1);  // sampled on the next SYNC
    r.run(1);
  }
}
std::vector<std::uint8_t> sync_bytes(const FakeIo& io) {
  std::vector<std::uint8_t> v;
  for (const auto& f : io.sent)
    if (f.id == 0x080) v.push_back(f.len == 1 ? f.data[0] : 0);
  return v;
}
// Every SYNC sent so far had `len` data bytes (1: with counter, 0: without).
void expect_every_sync_has_length(const FakeIo& io, std::uint8_t len) {
  for (std::size_t i = 0; i < io.sent.size(); ++i)
    if (io.sent[i].id == 0x080) {
      EXPECT_EQ(io.sent[i].len, len) << "frame " << i;
    }
}
// Every law input's sensor value was sampled on the SYNC of the cycle that used it.
void expect_only_fresh_inputs(const Rig& r, std::size_t from) {
  for (std::size_t i = from; i < r.law[0]->inputs.size(); ++i) {
    const auto& in = r.law[0]->inputs[i];
    const double sync_no = std::round(in.t_s / 1e-3);  // t_s = k * period
    EXPECT_DOUBLE_EQ(in.y_nm, sync_no * 0.01) << "input " << i << " was sampled on another SYNC";
  }
}

// One axis with SYNC counter 1..overflow (0: plain SYNC) and the sample counter mapped, asked to run
// and run for `warm_up` marked cycles; the drive answers on time until `late_by()` delays it.
struct CounterRig : Rig {
  explicit CounterRig(std::uint8_t overflow, int warm_up = 8) : Rig(1, overflow) {
    cycle->axis(0).request = AxisRequest::run;
    run_marked(*this, warm_up);
  }
  AxisShared& axis() { return cycle->axis(0); }
  FakeDrive& dev() { return *drive[0]; }
  // From now on the drive answers each SYNC `k` SYNCs late; then `n` marked cycles.
  void late_by(std::uint32_t k, int n) {
    dev().delay = k;
    run_marked(*this, n);
  }
};
}  // namespace

TEST(BusCycleSampleCounter, sync_carries_the_counter_1_to_overflow_and_fresh_samples_drive_the_law) {
  CounterRig r(4, 10);
  EXPECT_EQ(sync_bytes(r.io), (std::vector<std::uint8_t>{1, 2, 3, 4, 1, 2, 3, 4, 1, 2}));
  expect_every_sync_has_length(r.io, 1);
  EXPECT_EQ(r.axis().late_tpdos.load(), 0u);
  EXPECT_EQ(r.axis().missed_tpdos.load(), 0u);
  EXPECT_TRUE(r.axis().controlling.load());
  EXPECT_GE(r.law[0]->steps, 6);
  expect_only_fresh_inputs(r, 0);
}

TEST(BusCycleSampleCounter, late_by_one_cycle_is_counted_with_k_1_never_fed_to_the_law_and_zeroes_torque) {
  CounterRig r(240);
  ASSERT_TRUE(r.axis().controlling.load());
  ASSERT_EQ(r.dev().last_target_permille, 50);
  const int steps = r.law[0]->steps;
  // Cycle 1: nothing (the sample is in the pipeline), cycles 2..: the sample of the previous SYNC.
  r.late_by(1, 3);
  EXPECT_EQ(r.axis().late_tpdos.load(), 2u);
  EXPECT_EQ(r.axis().last_lateness_cycles.load(), 1u);
  EXPECT_EQ(r.axis().max_lateness_cycles.load(), 1u);
  EXPECT_EQ(r.law[0]->steps, steps) << "a late sample reached the control law";
  EXPECT_EQ(r.dev().last_target_permille, 50) << "held for max_missed_tpdos = 3 cycles";
  run_marked(r, 1);  // 4th cycle without a fresh sample
  EXPECT_EQ(r.dev().last_target_permille, 0);
  EXPECT_TRUE(r.axis().stale.load());
  EXPECT_FALSE(r.axis().controlling.load());
  EXPECT_EQ(r.axis().missed_tpdos.load(), 4u) << "late samples count as missed";
  run_marked(r, 20);
  EXPECT_EQ(r.dev().last_target_permille, 0) << "never a command from K-cycle-old samples";
  EXPECT_EQ(r.law[0]->steps, steps);
  // On time again: control resumes (the law restarts from reset).
  r.late_by(0, 6);
  EXPECT_TRUE(r.axis().controlling.load());
  EXPECT_EQ(r.dev().last_target_permille, 50);
  EXPECT_EQ(r.law[0]->resets, 2);
  expect_only_fresh_inputs(r, 0);
}

TEST(BusCycleSampleCounter, a_late_sample_ahead_of_the_fresh_one_is_skipped_and_the_fresh_one_used_in_the_same_cycle) {
  CounterRig r(240);
  r.late_by(1, 2);  // one cycle without a sample, one with the sample of the previous SYNC
  ASSERT_EQ(r.axis().late_tpdos.load(), 1u);
  const int steps = r.law[0]->steps;
  // Back on time: this SYNC's answer brings the held-back sample first, then the fresh one.
  r.late_by(0, 1);
  EXPECT_EQ(r.axis().late_tpdos.load(), 2u) << "the held-back sample is counted";
  EXPECT_EQ(r.law[0]->steps, steps + 1) << "the fresh sample of this cycle is used";
  EXPECT_EQ(r.axis().missed_tpdos.load(), 2u);
  EXPECT_DOUBLE_EQ(r.law[0]->inputs.back().y_nm, static_cast<double>(r.cycle->sync_count()) * 0.01);
  EXPECT_EQ(r.dev().last_target_permille, 50);
  expect_only_fresh_inputs(r, 0);
}

TEST(BusCycleSampleCounter, late_by_k_cycles_reports_k_and_holds_then_zeroes_like_missed_tpdos) {
  for (std::uint32_t k : {2u, 5u, 12u}) {
    SCOPED_TRACE("K = " + std::to_string(k));
    CounterRig r(16);
    ASSERT_TRUE(r.axis().controlling.load());
    const int steps = r.law[0]->steps;
    std::vector<std::int16_t> targets;
    r.dev().delay = k;
    for (int i = 0; i < 30; ++i) {
      run_marked(r, 1);
      targets.push_back(r.dev().last_target_permille);
    }
    EXPECT_EQ(r.law[0]->steps, steps);
    EXPECT_EQ(r.axis().last_lateness_cycles.load(), k);
    EXPECT_EQ(r.axis().max_lateness_cycles.load(), k);
    EXPECT_EQ(r.axis().late_tpdos.load(), 30u - k);
    // Held for 3 cycles, zero from the 4th on.
    for (std::size_t i = 0; i < targets.size(); ++i) EXPECT_EQ(targets[i], i < 3 ? 50 : 0) << "cycle " << i;
  }
}

TEST(BusCycleSampleCounter, lateness_is_computed_across_the_counter_wrap) {
  // Overflow 4, the last SYNC before the delay carried 3; the late sample arrives after the wrap.
  struct Row {
    const char* what;
    std::uint32_t delay;
    int cycles;
    int counter_after;
  };
  for (const Row& row : {Row{"SYNC 4 (nothing), SYNC 1 carries the sample of SYNC 4: (1 - 4) mod 4 = 1", 1, 2, 1},
                         Row{"SYNC 4, 1 (nothing), 2 carries the sample of SYNC 4: (2 - 4) mod 4 = 2", 2, 3, 2}}) {
    SCOPED_TRACE(row.what);
    CounterRig r(4, 7);
    ASSERT_EQ(r.cycle->sync_counter(), 3);
    r.late_by(row.delay, row.cycles);
    EXPECT_EQ(r.cycle->sync_counter(), row.counter_after);
    EXPECT_EQ(r.axis().last_lateness_cycles.load(), row.delay);
    EXPECT_EQ(r.axis().late_tpdos.load(), 1u);
  }
}

TEST(BusCycleSampleCounter, lateness_of_a_whole_counter_period_aliases_to_fresh_which_is_why_overflow_must_be_large) {
  // Documents the limit: with overflow 4 a sample 4 SYNCs old carries the current counter value.
  CounterRig r(4);
  r.late_by(4, 8);
  EXPECT_EQ(r.axis().late_tpdos.load(), 0u);
  EXPECT_GT(r.law[0]->inputs.size(), 0u);
  CounterRig big(240);
  big.late_by(4, 8);
  EXPECT_EQ(big.axis().late_tpdos.load(), 4u);
  EXPECT_EQ(big.axis().last_lateness_cycles.load(), 4u);
}

TEST(BusCycleSampleCounter, tpdo1_without_its_counter_frame_is_not_fresh_and_counted_as_bad_counter) {
  CounterRig r(240);
  ASSERT_TRUE(r.axis().controlling.load());
  const int steps = r.law[0]->steps;
  r.dev().counter_frame = false;
  run_marked(r, 5);
  EXPECT_EQ(r.law[0]->steps, steps);
  EXPECT_EQ(r.axis().bad_sample_counters.load(), 5u);
  EXPECT_EQ(r.axis().late_tpdos.load(), 0u);
  EXPECT_EQ(r.dev().last_target_permille, 0);
}

TEST(BusCycleSampleCounter, plain_sync_without_counter_keeps_the_zero_byte_sync) {
  CounterRig r(0, 5);
  expect_every_sync_has_length(r.io, 0);
  EXPECT_EQ(r.io.count(0x281), 0u);
  EXPECT_TRUE(r.axis().controlling.load());
}

// ---- threads: what the control thread reads while the RT thread runs ------------------------------

TEST(BusCycleThreads, sync_count_is_read_by_another_thread_while_the_cycle_runs_without_a_data_race) {
  // The control socket's thread reads sync_count() (the time base of a reference step) while the RT
  // thread advances it. Run under ThreadSanitizer (tools/tsan.sh): a plain counter is a data race.
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  constexpr std::uint64_t kCycles = 20000;
  std::atomic<bool> done{false}, reading{false};
  std::thread rt([&] {
    // Start cycling only once the reader runs: on a loaded machine the 20000 cycles could
    // otherwise all pass before the reader's first look.
    while (!reading.load()) std::this_thread::yield();
    r.run(static_cast<int>(kCycles));
    done = true;
  });
  std::uint64_t last = 0, reads = 0;
  bool monotone = true;
  while (!done.load()) {
    const std::uint64_t k = r.cycle->sync_count();
    monotone = monotone && k >= last;
    last = k;
    ++reads;
    reading.store(true);
  }
  rt.join();
  EXPECT_TRUE(monotone) << "sync_count() went backwards as seen from another thread";
  EXPECT_GT(reads, 0u);
  EXPECT_EQ(r.cycle->sync_count(), kCycles);
}

// ---- cycles without a fresh sample: the law is told, and the next step knows how many passed -----

TEST(BusCycle, a_missed_tpdo_tells_the_law_the_held_command_and_the_next_step_the_elapsed_cycles) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.law[0]->u = 7.0;
  r.run(6);
  ASSERT_TRUE(r.cycle->axis(0).controlling.load());
  const std::size_t steps = r.law[0]->inputs.size();
  r.drive[0]->silent = true;
  r.run(2);  // two missed: the command 7 Nm is held and the law told so twice
  r.drive[0]->silent = false;
  r.run(1);
  ASSERT_EQ(r.law[0]->holds.size(), 2u);
  EXPECT_DOUBLE_EQ(r.law[0]->holds[0], 7.0);
  EXPECT_DOUBLE_EQ(r.law[0]->holds[1], 7.0);
  ASSERT_EQ(r.law[0]->inputs.size(), steps + 1);
  EXPECT_EQ(r.law[0]->inputs[steps - 1].elapsed_cycles, 1u);
  EXPECT_EQ(r.law[0]->inputs[steps].elapsed_cycles, 3u);  // the sample 3 cycles after the previous one
}

TEST(BusCycle, ramp_down_gives_the_law_a_bound_falling_from_the_applied_command_and_holds_adaptation) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  r.law[0]->u = 4.0;
  r.run(6);
  const std::size_t from = r.law[0]->inputs.size();
  r.cycle->axis(0).request = AxisRequest::ramp_down;
  r.run(12);
  for (std::size_t i = from; i < r.law[0]->inputs.size(); ++i) {
    const auto n = static_cast<double>(i - from);
    EXPECT_NEAR(r.law[0]->inputs[i].limit_nm, 4.0 * std::max(0.0, 1.0 - n / 10.0), 1e-12) << "ramp cycle " << n;
    EXPECT_TRUE(r.law[0]->inputs[i].hold_adaptation);
  }
  EXPECT_FALSE(std::isfinite(r.law[0]->inputs[from - 1].limit_nm));  // no bound before the ramp
}

TEST(BusCycle, without_sample_counter_after_a_missed_cycle_a_late_tpdo_ahead_of_the_fresh_one_is_skipped) {
  // The drive answers one SYNC late once: nothing in cycle j, then in cycle j + 1 the answer to SYNC j
  // followed by the one to SYNC j + 1. The first must not become the current sample.
  Rig r;
  r.cycle->axis(0).request = AxisRequest::run;
  run_marked(r, 8);
  const std::size_t from = r.law[0]->inputs.size();
  r.drive[0]->delay = 1;
  run_marked(r, 1);  // cycle j: missed
  r.drive[0]->delay = 0;
  run_marked(r, 4);  // cycle j + 1: late answer to j, then the fresh one
  EXPECT_EQ(r.cycle->axis(0).missed_tpdos.load(), 1u);
  EXPECT_EQ(r.cycle->axis(0).late_tpdos.load(), 1u);
  ASSERT_EQ(r.law[0]->inputs.size(), from + 4);
  expect_only_fresh_inputs(r, 0);
}

TEST(BusCycleMasterHeartbeat, the_rt_cycle_sends_it_every_period_while_axes_are_off_and_while_they_run) {
  DaemonConfig cfg = make_config(1);
  cfg.canopen.master_node_id = 0x7F;
  cfg.canopen.master_heartbeat_ms = 10;
  Rig r;
  r.cfg = cfg;
  std::vector<std::unique_ptr<AxisLaw>> laws;
  laws.push_back(std::make_unique<ConstLaw>());
  r.cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(r.cfg), std::move(laws), r.io, *r.ring, *r.stats);
  r.run(35);  // every axis off: no SYNC, but the heartbeat at 0, 10, 20, 30 ms
  EXPECT_EQ(r.io.count(0x080), 0u);
  ASSERT_EQ(r.io.count(0x77F), 4u);
  for (const auto& f : r.io.sent) {
    ASSERT_EQ(f.id, 0x77Fu);
    EXPECT_EQ(f.len, 1);
    EXPECT_EQ(f.data[0], 0x05);  // NMT operational
  }
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(30);  // 35..64 ms: 40, 50, 60
  EXPECT_EQ(r.io.count(0x77F), 7u);
  EXPECT_EQ(r.io.count(0x080), 30u);
}

TEST(BusCycleMasterHeartbeat, a_stalled_loop_sends_none_and_resumes_with_one_frame_not_a_burst) {
  DaemonConfig cfg = make_config(1);
  cfg.canopen.master_heartbeat_ms = 10;
  Rig r;
  r.cfg = cfg;
  std::vector<std::unique_ptr<AxisLaw>> laws;
  laws.push_back(std::make_unique<ConstLaw>());
  r.cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(r.cfg), std::move(laws), r.io, *r.ring, *r.stats);
  r.run(5);
  EXPECT_EQ(r.io.count(0x77F), 1u);
  // The loop does not run for 100 ms (stalled): nothing is sent meanwhile, since only the cycle
  // sends; its first cycle afterwards sends one heartbeat, the next one a period later.
  r.next += 100'000'000;
  r.run(1);
  EXPECT_EQ(r.io.count(0x77F), 2u);
  r.run(9);
  EXPECT_EQ(r.io.count(0x77F), 2u);
  r.run(1);
  EXPECT_EQ(r.io.count(0x77F), 3u);
}

// ---- going off ----------------------------------------------------------------------------------

namespace {
// RPDO1s of `id` sent from index `from` of the I/O's log, in order: {controlword, target torque ‰}.
std::vector<std::pair<std::uint16_t, std::int16_t>> rpdos(const FakeIo& io, std::uint32_t id, std::size_t from) {
  std::vector<std::pair<std::uint16_t, std::int16_t>> out;
  for (std::size_t i = from; i < io.sent.size(); ++i) {
    const auto& f = io.sent[i];
    if (f.id != id) continue;
    out.emplace_back(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)),
                     static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8)));
  }
  return out;
}

// The supervisor's actions as the service does them, recorded: the request goes to the cycle's axis.
struct CycleActions final : AxisSupervisor::Actions {
  AxisShared* axis = nullptr;
  std::vector<std::size_t> pre_op_at;  // the I/O log's size when NMT pre-operational was requested
  const FakeIo* io = nullptr;
  AxisSupervisor::BootResult boot_non_rt() override { return {true, 0}; }
  AxisSupervisor::ErrorCodeResult read_error_code_non_rt() override { return {0, true, 0x8110}; }
  void enter_pre_operational_non_rt() override { pre_op_at.push_back(io->sent.size()); }
  void set_request(AxisRequest r) override { axis->request = r; }
  void record_fault(const std::string&, std::uint16_t, const std::string&) override {}
  void log(AxisSupervisor::LogLevel, const std::string&) override {}
};
}  // namespace

TEST(BusCycle, an_axis_going_off_at_5_nm_gets_zero_torque_and_quick_stop_then_no_rpdo_and_is_put_pre_operational) {
  // Two axes on one bus, both running at 5 Nm; axis 0's heartbeat is lost (supervisor: off).
  Rig r(2);
  CycleActions act;
  act.axis = &r.cycle->axis(0);
  act.io = &r.io;
  AxisSupervisor::Config sc;
  sc.axis_name = "a0";
  sc.node_id = 1;
  AxisSupervisor sup(sc, act);
  std::int64_t t = 0;
  auto supervise = [&] {
    t += 10'000'000;
    sup.step_non_rt(t, AxisSupervisor::Inputs::from(r.cycle->axis(0)));
  };
  supervise();  // start-up (instant): run
  r.cycle->axis(1).request = AxisRequest::run;
  for (int k = 0; k < 10; ++k) {
    r.run(1);
    supervise();
  }
  ASSERT_EQ(sup.state().phase, AxisSupervisor::Phase::running);
  ASSERT_EQ(r.drive[0]->last_target_permille, 50);
  ASSERT_EQ(r.drive[0]->sw & 0x6F, 0x27);  // operation enabled
  ASSERT_TRUE(r.cycle->axis(0).rpdos_active.load());
  const std::size_t from = r.io.sent.size();
  sup.on_heartbeat_event_non_rt(t, canopen::HeartbeatConsumer::Event::timed_out);
  ASSERT_EQ(r.cycle->axis(0).request.load(), AxisRequest::off);
  for (int k = 0; k < 1000; ++k) {
    r.run(1);
    supervise();
  }
  // The 10 (safety.off_cycles) RPDOs after it carry torque 0 and quick stop 0x0002; then none.
  const auto off = rpdos(r.io, 0x201, from);
  ASSERT_EQ(off.size(), 10u);
  for (const auto& [cw, torque] : off) {
    EXPECT_EQ(cw, 0x0002);
    EXPECT_EQ(torque, 0);
  }
  EXPECT_EQ(r.io.count(0x080) - 10, 1000u);  // SYNC every cycle (axis 1 runs on)
  EXPECT_EQ(rpdos(r.io, 0x202, from).size(), 1000u);
  EXPECT_EQ(r.drive[0]->last_target_permille, 0);
  EXPECT_EQ(r.drive[0]->controlwords.back(), 0x0002);  // the last it received: quick stop
  EXPECT_FALSE(r.cycle->axis(0).rpdos_active.load());
  EXPECT_EQ(r.cycle->axis(0).off_sequences.load(), 1u);
  // NMT enter pre-operational once, after the last of them.
  ASSERT_EQ(act.pre_op_at.size(), 1u);
  std::size_t last_off = 0;
  for (std::size_t i = 0; i < r.io.sent.size(); ++i)
    if (r.io.sent[i].id == 0x201) last_off = i;
  EXPECT_GT(act.pre_op_at[0], last_off);
}

TEST(BusCycle, the_off_sequence_keeps_sync_alone_with_the_configured_controlword_and_cycles) {
  struct Case {
    OffControlword cw;
    std::uint32_t cycles;
    std::uint16_t expect;
  };
  for (const Case c : {Case{OffControlword::quick_stop, 10, 0x0002}, Case{OffControlword::disable_voltage, 3, 0x0000},
                       Case{OffControlword::shutdown, 1, 0x0006}}) {
    Rig r;
    r.cfg.safety.off_cycles = c.cycles;
    r.cfg.safety.off_controlword = c.cw;
    std::vector<std::unique_ptr<AxisLaw>> laws;
    auto law = std::make_unique<ConstLaw>();
    laws.push_back(std::move(law));
    r.cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(r.cfg), std::move(laws), r.io, *r.ring, *r.stats);
    r.cycle->axis(0).request = AxisRequest::run;
    r.run(6);
    ASSERT_EQ(r.drive[0]->last_target_permille, 50);
    const std::size_t from = r.io.sent.size();
    const std::size_t syncs = r.io.count(0x080);
    r.cycle->axis(0).request = AxisRequest::off;
    r.run(50);
    const auto off = rpdos(r.io, 0x201, from);
    ASSERT_EQ(off.size(), c.cycles);
    for (const auto& [cw, torque] : off) {
      EXPECT_EQ(cw, c.expect);
      EXPECT_EQ(torque, 0);
    }
    // One SYNC per off RPDO, so that the drive latches it; none after (no axis takes part).
    EXPECT_EQ(r.io.count(0x080) - syncs, c.cycles);
    EXPECT_EQ(r.stats->missed_tpdos.load(), 0u);  // no TPDO is waited for in the sequence
    EXPECT_EQ(r.cycle->axis(0).late_tpdos.load(), 0u);  // and the drive's answers are not "late"
    // Off again from off: nothing.
    r.cycle->axis(0).request = AxisRequest::off;
    r.run(5);
    EXPECT_EQ(rpdos(r.io, 0x201, from).size(), c.cycles);
  }
}

// ---- one law call per axis per cycle; the reference source around it ---------------------------

namespace {

// Records every call the cycle makes into the law and the reference source of one axis, in order.
class CallRecordingLaw : public AxisLaw {
 public:
  explicit CallRecordingLaw(std::vector<std::string>& log) : log_(log) {}
  double u = 80.0;  // beyond the axis' torque limit (50 Nm): the cycle's clamp cuts it
  std::vector<LawInput> inputs;
  LawOutput update_from_rt(const LawInput& in) noexcept override {
    log_.push_back("update");
    inputs.push_back(in);
    LawOutput o = in.held;
    if (in.controlling && in.fresh) o.u_nm = u;
    o.report.theta_m_rad = 1.25;
    return o;
  }
  void command_from_rt(const LawCommand&) noexcept override { log_.push_back("command"); }
  int harmonics(int*, double*, double*, int) const noexcept override { return 0; }

 private:
  std::vector<std::string>& log_;
};

class RecordingSource : public ReferenceSource {
 public:
  explicit RecordingSource(std::vector<std::string>& log) : log_(log) {}
  std::vector<ReferenceApplied> published;
  void read_from_rt() noexcept override { log_.push_back("read"); }
  void publish_from_rt(const ReferenceApplied& a) noexcept override {
    log_.push_back("publish");
    published.push_back(a);
  }

 private:
  std::vector<std::string>& log_;
};

struct CallRig {
  CallRig() {
    std::vector<std::unique_ptr<AxisLaw>> laws;
    for (int i = 0; i < 2; ++i) {
      auto l = std::make_unique<CallRecordingLaw>(log[i]);
      law[i] = l.get();
      laws.push_back(std::move(l));
      source[i] = std::make_unique<RecordingSource>(log[i]);
    }
    r.cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(r.cfg), std::move(laws), r.io, *r.ring, *r.stats,
                                         std::vector<ReferenceSource*>{source[0].get(), source[1].get()});
  }
  // One cycle; the calls each axis got in it.
  std::array<std::vector<std::string>, 2> cycle() {
    log[0].clear();
    log[1].clear();
    r.run(1);
    return {log[0], log[1]};
  }
  Rig r{2};
  std::vector<std::string> log[2];
  CallRecordingLaw* law[2] = {};
  std::unique_ptr<RecordingSource> source[2];
};

}  // namespace

TEST(BusCycleLawCalls, exactly_one_law_call_per_axis_per_cycle_controlled_missed_off_and_start) {
  CallRig c;
  const std::vector<std::string> one{"read", "update", "publish"};
  bool saw_off = false, saw_start = false, saw_fresh = false, saw_missed = false;
  auto check = [&](int cycles) {
    for (int k = 0; k < cycles; ++k) {
      const auto calls = c.cycle();
      for (int i = 0; i < 2; ++i) {
        ASSERT_EQ(calls[static_cast<std::size_t>(i)], one) << "axis " << i;
        const LawInput& in = c.law[i]->inputs.back();
        if (!in.controlling && c.r.cycle->axis(static_cast<std::size_t>(i)).request.load() == AxisRequest::off)
          saw_off = true;
        if (in.controlling && in.start) saw_start = true;
        if (in.controlling && !in.start && in.fresh) saw_fresh = true;
        if (in.controlling && !in.start && !in.fresh) saw_missed = true;
      }
    }
  };
  check(3);  // both off (no SYNC)
  c.r.cycle->axis(0).request = AxisRequest::run;
  check(6);  // axis 0: enable, start, controlled fresh; axis 1 off
  c.r.drive[0]->silent = true;
  check(2);  // controlled, missed: the command held
  c.r.drive[0]->silent = false;
  check(2);
  c.r.cycle->axis(0).request = AxisRequest::off;
  check(12);  // the off sequence, then off
  c.r.cycle->axis(0).request = AxisRequest::run;
  check(6);  // start after off
  EXPECT_TRUE(saw_off);
  EXPECT_TRUE(saw_start);
  EXPECT_TRUE(saw_fresh);
  EXPECT_TRUE(saw_missed);
  int starts = 0;
  for (const LawInput& in : c.law[0]->inputs) starts += in.start ? 1 : 0;
  EXPECT_EQ(starts, 2);  // the first control, and again after off
  for (const LawInput& in : c.law[1]->inputs) EXPECT_FALSE(in.controlling);
}

TEST(BusCycleLawCalls, the_source_is_read_before_the_update_and_published_after_it_with_the_clamped_u) {
  CallRig c;
  c.r.cycle->axis(0).request = AxisRequest::run;
  c.r.run(6);
  ASSERT_TRUE(c.r.cycle->axis(0).controlling.load());
  const auto calls = c.cycle();
  EXPECT_EQ(calls[0], (std::vector<std::string>{"read", "update", "publish"}));
  const ReferenceApplied& a = c.source[0]->published.back();
  EXPECT_DOUBLE_EQ(a.u_nm, 50.0);  // the law's 80 Nm, clamped to the axis' torque limit
  EXPECT_EQ(c.r.drive[0]->last_target_permille, 500);  // the same u in the RPDO
  EXPECT_EQ(a.fault_flags, 0u);
  EXPECT_DOUBLE_EQ(a.law.theta_m_rad, 1.25);  // the law's report of this update
  EXPECT_EQ(a.cycle, c.r.cycle->sync_count());
  // A held cycle: the same clamped u goes out, and reaches the law with the next update.
  c.r.drive[0]->silent = true;
  (void)c.cycle();
  EXPECT_DOUBLE_EQ(c.source[0]->published.back().u_nm, 50.0);
  c.r.drive[0]->silent = false;
  (void)c.cycle();
  EXPECT_DOUBLE_EQ(c.law[0]->inputs.back().applied_nm, 50.0);
  EXPECT_DOUBLE_EQ(c.law[0]->inputs[c.law[0]->inputs.size() - 2].held.u_nm, 80.0);  // the held command
  // Not controlled (the axis off): published with u = 0 and the flag.
  c.r.cycle->axis(0).request = AxisRequest::off;
  (void)c.cycle();
  EXPECT_DOUBLE_EQ(c.source[0]->published.back().u_nm, 0.0);
  EXPECT_EQ(c.source[0]->published.back().fault_flags, kLawFaultNotControlling);
}
