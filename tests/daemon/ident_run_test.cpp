// The identification run in the law layer (TorqueLaw + IdentRun) driven cycle by cycle through the
// real BusCycle against a simulated drive (first-order torque lag, CiA 402 state machine) on a virtual
// clock: no bus, no real time.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "daemon/law/torque_law.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/law_loop.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

constexpr double kRated = 100.0;     // Nm, target torque in per mille of it: 0.1 Nm steps
constexpr double kLsb = 0.01;        // sensor Nm per LSB
constexpr double kLimit = 50.0;

// One drive: applies the RPDO received in cycle k from SYNC k+1 on; y_{k+1} = a y_k + (1 − a) T.
// Logs (preallocated, so that the run itself allocates nothing): per cycle the sensor torque sent
// with that cycle's TPDO (NaN when none was sent) and the target torque received in that cycle.
class PlantIo final : public CycleIo {
 public:
  PlantIo() {
    sensor.reserve(200000);
    target.reserve(200000);
  }
  std::int64_t t = 1'000'000'000;
  std::uint16_t sw = 0x0240;
  bool fault = false;
  bool silent = false;
  double a = 0.9, y = 0.0, applied = 0.0, pending = 0.0;
  std::int32_t counts = 0, counts_per_cycle = 0;  // motor position (0x6064): 0 per cycle = output locked
  std::vector<double> sensor, target;

  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override { t = std::max(t, d); }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    if (f.id == 0x080) {
      applied = pending;
      y = a * y + (1.0 - a) * applied;
      if (silent) {
        sensor.push_back(std::nan(""));
        return true;
      }
      const auto lsb = static_cast<std::int16_t>(std::lround(y / kLsb));
      sensor.push_back(lsb * kLsb);
      rx = can::CanFrame{};
      rx.id = 0x181;
      rx.len = 8;
      const std::uint16_t s = fault ? 0x0208 : sw;
      rx.data[0] = static_cast<std::uint8_t>(s);
      rx.data[1] = static_cast<std::uint8_t>(s >> 8);
      rx.data[2] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(lsb));
      rx.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(lsb) >> 8);
      counts += counts_per_cycle;
      for (std::size_t b = 0; b < 4; ++b) rx.data[4 + b] = static_cast<std::uint8_t>(static_cast<std::uint32_t>(counts) >> (8 * b));
      have_rx = true;
    } else if (f.id == 0x201) {
      const auto cw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
      apply_controlword(cw);
      const auto pm = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8));
      const bool on = !fault && sw == 0x0227;
      pending = on ? pm * kRated / 1000.0 : 0.0;
      target.push_back(pm * kRated / 1000.0);
    }
    return true;
  }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    if (!have_rx) {
      t = std::max(t, deadline);
      return false;
    }
    f = rx;
    have_rx = false;
    t += 100'000;
    return true;
  }

 private:
  void apply_controlword(std::uint16_t cw) {
    sw = test::cia402_statusword_after(sw, cw, fault);
  }
  can::CanFrame rx;
  bool have_rx = false;
};

DaemonConfig make_config() {
  DaemonConfig c;
  c.cycle.period_us = 1000;
  c.cycle.tpdo_deadline_us = 700;
  c.cycle.max_missed_tpdos = 3;
  c.shutdown.ramp_ms = 10;
  AxisConfig a;
  a.node_id = 1;
  a.scaling.rated_torque_nm = kRated;
  a.scaling.torque_limit_nm = kLimit;
  a.scaling.sensor_nm_per_lsb = kLsb;
  c.axes.push_back(a);
  return c;
}

std::unique_ptr<TorqueLaw> constant_law(double reference_nm) {
  control::ControllerConfig cc;
  cc.torque_limit_nm = kLimit;
  control::ReferenceConfig rc;
  rc.type = control::ReferenceType::constant;
  rc.value_nm = reference_nm;
  return std::make_unique<TorqueLaw>(cc, rc);
}

struct Rig : test::LawLoop<PlantIo> {
  explicit Rig(double reference_nm = 10.0)
      : LawLoop(make_config(), constant_law(reference_nm), 1'001'000'000) {}
  void run(int n) {
    run_cycles(n, [](const TelemetrySample&) {}, [] {});
  }
  // Enables the drive and runs the law until it controls.
  void enable() {
    run(50);
    ASSERT_TRUE(cycle->axis(0).controlling.load());
  }
  // Hands `plan` over and returns the cycle index (io.target index) of record sample 0.
  std::size_t start(IdentPlan& plan) {
    LawCommand c;
    EXPECT_TRUE(law->prepare_identification_non_rt(&plan, c));
    EXPECT_TRUE(cycle->axis(0).commands.try_push(c));
    return io.target.size();  // the next cycle takes the command and plays sample 0
  }
  void command(LawCommand::Kind k) {
    LawCommand c;
    c.kind = k;
    ASSERT_TRUE(cycle->axis(0).commands.try_push(c));
  }
};

// A table of N distinct values within ±amplitude.
IdentPlan make_plan(std::size_t n = 64, std::size_t settle_periods = 1, std::size_t periods = 3,
                    double amplitude = 5.0, double bias = 2.0) {
  IdentPlan p;
  p.id = 7;
  p.mode = IdentMode::locked;
  for (std::size_t k = 0; k < n; ++k)
    p.table.push_back(amplitude * std::sin(2.0 * M_PI * 3.0 * static_cast<double>(k) / static_cast<double>(n) + 0.3));
  p.settle_samples = settle_periods * n;
  p.total_samples = (settle_periods + periods) * n;
  p.bias_nm = bias;
  p.limit_nm = kLimit;
  p.max_output_nm = 0.9 * kLimit;
  p.max_saturation_share = 0.01;
  p.ramp_cycles = 40;
  p.max_missed = 3;
  p.allocate_record_non_rt();
  return p;
}

double quantised(double nm) { return std::round(nm / kRated * 1000.0) * kRated / 1000.0; }

}  // namespace

TEST(IdentRunLaw, locked_run_plays_the_table_exactly_and_records_every_cycle_aligned) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan();
  const std::size_t k0 = r.start(p);
  r.run(static_cast<int>(p.total_samples) + 60);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.state_from_any(), IdentState::done);
  EXPECT_EQ(run.stop_from_any(), IdentStop::completed);
  EXPECT_EQ(run.finished_id_from_any(), 7u);
  ASSERT_EQ(run.samples_from_any(), p.total_samples);
  for (std::size_t i = 0; i < p.total_samples; ++i) {
    const double e = p.table[i % p.table.size()];
    ASSERT_EQ(p.excitation_nm[i], e) << i;
    ASSERT_DOUBLE_EQ(p.u_nm[i], 2.0 + e) << i;
    ASSERT_EQ(p.saturated[i], 0) << i;
    // u[i] is the command sent in cycle k0 + i, y[i] the sensor torque received in that cycle.
    ASSERT_NEAR(r.io.target[k0 + i], quantised(p.u_nm[i]), 1e-9) << i;
    ASSERT_NEAR(r.io.sensor[k0 + i], p.y_nm[i], 1e-9) << i;
  }
  // The cycle before the run sent the law's own command, not the table.
  EXPECT_NE(r.io.target[k0 - 1], quantised(p.u_nm[0]));
}

TEST(IdentRunLaw, abort_ramps_to_the_bias_then_to_zero_and_holds_zero_until_fault_reset) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan();
  const std::size_t k0 = r.start(p);
  r.run(100);
  r.command(LawCommand::Kind::ident_abort);
  r.run(static_cast<int>(p.ramp_cycles) + 200);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.state_from_any(), IdentState::aborted);
  EXPECT_EQ(run.stop_from_any(), IdentStop::abort_requested);
  EXPECT_EQ(run.finished_id_from_any(), 7u);
  EXPECT_TRUE(r.law->ident_hold_from_any());
  const std::size_t n = run.samples_from_any();
  EXPECT_EQ(n, 100u);
  // After the last sample: leg 1 towards the bias (|u − bias| never grows), leg 2 towards zero
  // (|u| never grows, never changes sign), then zero; |u| <= limit throughout.
  const std::size_t ramp0 = k0 + n;
  const double u_stop = p.u_nm[n - 1];
  double prev_dev = std::abs(u_stop - p.bias_nm);
  std::size_t k = ramp0;
  for (; k < ramp0 + (p.ramp_cycles + 1) / 2; ++k) {
    const double dev = std::abs(r.io.target[k] - p.bias_nm);
    EXPECT_LE(dev, prev_dev + 0.1 + 1e-9) << k;  // 0.1 Nm: the per mille quantisation
    prev_dev = dev;
  }
  EXPECT_NEAR(r.io.target[k - 1], p.bias_nm, 0.051);
  double prev = std::abs(r.io.target[k - 1]);
  for (; k < ramp0 + p.ramp_cycles; ++k) {
    EXPECT_LE(std::abs(r.io.target[k]), prev + 1e-9) << k;
    EXPECT_GE(r.io.target[k], 0.0) << k;
    prev = std::abs(r.io.target[k]);
  }
  for (; k < r.io.target.size(); ++k) ASSERT_EQ(r.io.target[k], 0.0) << "hold broken at cycle " << k;
  for (double u : r.io.target) ASSERT_LE(std::abs(u), kLimit);
  // fault reset releases the hold: the law (reset) follows its reference of 10 Nm again.
  r.command(LawCommand::Kind::ident_release);
  r.run(300);
  EXPECT_FALSE(r.law->ident_hold_from_any());
  EXPECT_GT(r.io.target.back(), 5.0);
}

TEST(IdentRunLaw, drive_fault_mid_run_stops_at_zero_torque_at_once_and_holds_after_the_reset) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan();
  r.start(p);
  r.run(80);
  r.io.fault = true;
  const std::size_t kf = r.io.target.size();
  r.run(5);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.state_from_any(), IdentState::aborted);
  EXPECT_EQ(run.stop_from_any(), IdentStop::drive_fault);
  for (std::size_t k = kf; k < r.io.target.size(); ++k) EXPECT_EQ(r.io.target[k], 0.0) << k;
  // Fault reset of the drive, as the supervisor does it: the axis is enabled and controlled again,
  // but the law holds zero torque (no stale state, no resumed excitation) until released.
  r.cycle->axis(0).request = AxisRequest::fault_reset;
  r.run(20);
  r.cycle->axis(0).request = AxisRequest::run;
  r.run(200);
  EXPECT_TRUE(r.cycle->axis(0).controlling.load());
  EXPECT_TRUE(r.law->ident_hold_from_any());
  for (std::size_t k = kf; k < r.io.target.size(); ++k) ASSERT_EQ(r.io.target[k], 0.0) << k;
  EXPECT_EQ(run.samples_from_any(), 80u);
}

TEST(IdentRunLaw, completion_ramps_to_zero_then_the_law_runs_its_reference_again) {
  Rig r(10.0);
  r.enable();
  r.run(300);
  ASSERT_GT(r.io.target.back(), 5.0);  // the IMC follows r = 10 Nm before the run
  const int afc_before = static_cast<int>(r.law->afc_mode_from_any());
  IdentPlan p = make_plan();
  const std::size_t k0 = r.start(p);
  r.run(static_cast<int>(p.total_samples) + static_cast<int>(p.ramp_cycles));
  EXPECT_EQ(static_cast<int>(r.law->afc_mode_from_any()), afc_before);
  EXPECT_EQ(r.law->identification().state_from_any(), IdentState::done);
  EXPECT_FALSE(r.law->ident_hold_from_any());
  EXPECT_EQ(r.io.target[k0 + p.total_samples + p.ramp_cycles - 1], 0.0);  // the ramp's last cycle
  r.run(300);
  EXPECT_GT(r.io.target.back(), 5.0);
}

TEST(IdentRunLaw, saturation_share_above_the_limit_after_the_settle_period_stops_the_run) {
  Rig r;
  r.enable();
  // bias 2 + 5 Nm peak against a 5 Nm limit: about a third of the samples saturate.
  IdentPlan p = make_plan(64, 1, 20);
  p.limit_nm = 5.0;
  r.start(p);
  r.run(static_cast<int>(p.total_samples) + 100);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.stop_from_any(), IdentStop::saturation);
  const std::size_t n = run.samples_from_any();
  ASSERT_GT(n, p.settle_samples);  // saturation in the settle period is not judged
  std::size_t sat_settle = 0, sat_after = 0;
  for (std::size_t i = 0; i < n; ++i) (i < p.settle_samples ? sat_settle : sat_after) += p.saturated[i];
  EXPECT_GT(sat_settle, 10u);
  const double allowed = 0.01 * static_cast<double>(p.total_samples - p.settle_samples);
  EXPECT_EQ(sat_after, static_cast<std::size_t>(std::floor(allowed)) + 1);
  for (std::size_t i = 0; i < n; ++i) ASSERT_LE(std::abs(p.u_nm[i]), 5.0);
}

TEST(IdentRunLaw, output_above_max_output_stops_the_run_and_ramps_down) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan(64, 1, 3, 5.0, 6.0);
  p.max_output_nm = 4.0;  // the response to a 6 Nm bias passes 4 Nm after a few cycles
  r.start(p);
  r.run(static_cast<int>(p.total_samples) + 100);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.stop_from_any(), IdentStop::output_limit);
  const std::size_t n = run.samples_from_any();
  EXPECT_LT(n, p.table.size());
  for (std::size_t i = 0; i < n; ++i) EXPECT_LE(std::abs(p.y_nm[i]), 4.0) << i;
  EXPECT_EQ(run.state_from_any(), IdentState::aborted);
  EXPECT_EQ(r.io.target.back(), 0.0);
}

TEST(IdentRunLaw, one_missed_tpdo_keeps_the_timing_more_in_a_row_than_allowed_stop_the_run) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan();
  p.max_missed = 1;
  const std::size_t k0 = r.start(p);
  r.run(30);
  r.io.silent = true;
  r.run(1);
  r.io.silent = false;
  r.run(30);
  // Sample 30 was taken on time, with the held y, and sent from the table.
  EXPECT_EQ(r.law->identification().state_from_any(), IdentState::running);
  EXPECT_NEAR(r.io.target[k0 + 30], quantised(p.bias_nm + p.table[30]), 1e-9);
  EXPECT_EQ(p.y_nm[30], p.y_nm[29]);
  EXPECT_NEAR(r.io.target[k0 + 45], quantised(p.bias_nm + p.table[45]), 1e-9);
  r.io.silent = true;
  r.run(2);  // two in a row: within the cycle's max_missed_tpdos (3), above the run's (1)
  r.io.silent = false;
  r.run(100);
  EXPECT_EQ(r.law->identification().stop_from_any(), IdentStop::tpdo_missed);
  EXPECT_EQ(r.law->identification().missed_from_any(), 3u);
}

TEST(IdentRunLaw, start_while_the_axis_is_not_controlled_is_aborted_without_torque) {
  Rig r;
  r.cycle->axis(0).request = AxisRequest::enable;  // operation enabled, zero torque, law not applied
  r.run(50);
  IdentPlan p = make_plan();
  const std::size_t k0 = r.start(p);
  r.run(50);
  EXPECT_EQ(r.law->identification().state_from_any(), IdentState::aborted);
  EXPECT_EQ(r.law->identification().stop_from_any(), IdentStop::request_changed);
  EXPECT_EQ(r.law->identification().samples_from_any(), 0u);
  for (std::size_t k = k0; k < r.io.target.size(); ++k) EXPECT_EQ(r.io.target[k], 0.0);
}

TEST(IdentRunLaw, a_second_plan_is_not_taken_while_the_first_waits_in_the_ring) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan(), q = make_plan();
  LawCommand c;
  EXPECT_TRUE(r.law->prepare_identification_non_rt(&p, c));
  EXPECT_FALSE(r.law->prepare_identification_non_rt(&q, c));
}

TEST(IdentRunLaw, the_run_allocates_nothing_on_the_rt_side) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan(64, 1, 4);
  p.mode = IdentMode::free;  // the controller in the loop as well
  LawCommand c;
  ASSERT_TRUE(r.law->prepare_identification_non_rt(&p, c));
  ASSERT_TRUE(r.cycle->axis(0).commands.try_push(c));
  EXPECT_GT(hdtorque::test::allocations_so_far(), 0);
  const hdtorque::test::AllocationCount rt;
  r.run(static_cast<int>(p.total_samples) / 2);
  LawCommand ab;
  ab.kind = LawCommand::Kind::ident_abort;
  (void)r.cycle->axis(0).commands.try_push(ab);
  r.run(static_cast<int>(p.ramp_cycles) + 20);
  EXPECT_EQ(rt.count(), 0);
  EXPECT_EQ(r.law->identification().state_from_any(), IdentState::aborted);
  EXPECT_EQ(r.law->identification().samples_from_any(), p.total_samples / 2);
}

TEST(IdentRunLaw, free_mode_follows_bias_plus_table_through_the_imc_and_records_its_command) {
  Rig r(0.0);
  r.enable();
  IdentPlan p = make_plan(64, 1, 3, 2.0, 8.0);
  p.mode = IdentMode::free;
  const std::size_t k0 = r.start(p);
  r.run(static_cast<int>(p.total_samples) + 60);
  ASSERT_EQ(r.law->identification().state_from_any(), IdentState::done);
  // u is the controller's command (not bias + table) and is what was sent.
  double diff = 0.0, mean_y = 0.0;
  for (std::size_t i = 0; i < p.total_samples; ++i) {
    ASSERT_NEAR(r.io.target[k0 + i], quantised(p.u_nm[i]), 1e-9) << i;
    diff = std::max(diff, std::abs(p.u_nm[i] - (p.bias_nm + p.excitation_nm[i])));
    if (i >= p.settle_samples) mean_y += p.y_nm[i];
  }
  mean_y /= static_cast<double>(p.total_samples - p.settle_samples);
  EXPECT_GT(diff, 0.5);
  EXPECT_NEAR(mean_y, 8.0, 1.0);  // the IMC brings y to the bias on average
}

TEST(IdentRunLaw, heartbeat_loss_request_off_mid_run_ends_the_run_with_zero_torque_then_no_rpdo) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan();
  r.start(p);
  r.run(50);
  r.cycle->axis(0).request = AxisRequest::off;  // what the supervisor does on heartbeat loss
  const std::size_t sent = r.io.target.size();
  r.run(30);
  // The off sequence (safety.off_cycles = 10: torque 0 and quick stop), then nothing.
  ASSERT_EQ(r.io.target.size(), sent + 10);
  for (std::size_t i = sent; i < r.io.target.size(); ++i) EXPECT_EQ(r.io.target[i], 0.0) << i;
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.state_from_any(), IdentState::aborted);
  EXPECT_EQ(run.stop_from_any(), IdentStop::request_changed);
  EXPECT_EQ(run.finished_id_from_any(), 7u);
  EXPECT_EQ(run.samples_from_any(), 50u);
}

TEST(IdentRunLaw, tpdos_stale_beyond_the_cycle_limit_end_the_run_at_zero_torque) {
  Rig r;
  r.enable();
  IdentPlan p = make_plan();
  p.max_missed = 50;  // the run would tolerate them; the cycle (max_missed_tpdos 3) does not
  r.start(p);
  r.run(50);
  r.io.silent = true;
  r.run(6);
  r.io.silent = false;
  r.run(20);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.state_from_any(), IdentState::aborted);
  EXPECT_EQ(run.stop_from_any(), IdentStop::tpdo_stale);
  EXPECT_TRUE(r.law->ident_hold_from_any());
  EXPECT_EQ(r.io.target.back(), 0.0);
}

// The motion guard of a locked run (estimator: 6000 counts per motor revolution, 1 ms cycle).
TEST(IdentRunLaw, locked_run_on_a_turning_output_stops_on_motor_speed_and_ramps_straight_to_zero) {
  Rig r;
  r.io.counts_per_cycle = 100;  // 2 pi 100 / 6000 per ms = 104.7 rad/s at the motor
  r.enable();
  r.run(100);                   // the speed estimate has settled
  IdentPlan p = make_plan();
  p.max_speed_rad_s = 10.0;
  const std::size_t k0 = r.start(p);
  r.run(static_cast<int>(p.total_samples) + 100);
  const IdentRun& run = r.law->identification();
  EXPECT_EQ(run.state_from_any(), IdentState::aborted);
  ASSERT_EQ(run.stop_from_any(), IdentStop::motion_speed);
  EXPECT_NEAR(run.stop_value_from_any(), 2.0 * M_PI * 100.0 / 6000.0 / 1e-3, 2.0);
  EXPECT_NE(std::string(to_string(run.stop_from_any())).find("locked_max_speed_rad_s"), std::string::npos);
  EXPECT_TRUE(r.law->ident_hold_from_any());
  // Stopped in the first sample: nothing of the table was played; the ramp from the law's last
  // command goes straight to zero (|u| never grows: no leg towards the 2 Nm bias), then zero is held.
  EXPECT_EQ(run.samples_from_any(), 0u);
  double prev = std::abs(r.io.target[k0 - 1]);
  for (std::size_t k = k0; k < k0 + p.ramp_cycles; ++k) {
    EXPECT_LE(std::abs(r.io.target[k]), prev + 1e-9) << k;
    prev = std::abs(r.io.target[k]);
  }
  for (std::size_t k = k0 + p.ramp_cycles; k < r.io.target.size(); ++k) ASSERT_EQ(r.io.target[k], 0.0) << k;
}

TEST(IdentRunLaw, locked_run_stops_when_the_motor_angle_travelled_exceeds_the_limit_free_mode_is_not_guarded) {
  {
    Rig r;
    r.io.counts_per_cycle = 1;  // 1.05 rad/s (below the speed limit), 1.05 mrad per cycle
    r.enable();
    r.run(100);
    IdentPlan p = make_plan(64, 1, 10);
    p.max_speed_rad_s = 10.0;
    p.max_travel_rad = 0.5;
    const std::size_t k0 = r.start(p);
    r.run(static_cast<int>(p.total_samples) + 100);
    const IdentRun& run = r.law->identification();
    ASSERT_EQ(run.stop_from_any(), IdentStop::motion_travel);
    // 0.5 rad / (2 pi / 6000 rad per cycle) = 477.5 cycles after sample 0.
    EXPECT_NEAR(static_cast<double>(run.samples_from_any()), 478.0, 2.0);
    EXPECT_GT(run.stop_value_from_any(), 0.5);
    EXPECT_LT(run.stop_value_from_any(), 0.51);
    const std::size_t n = run.samples_from_any();
    // From the last command straight to zero over the ramp: |u| never grows.
    double prev = std::abs(r.io.target[k0 + n - 1]);
    for (std::size_t k = k0 + n; k < k0 + n + p.ramp_cycles; ++k) {
      EXPECT_LE(std::abs(r.io.target[k]), prev + 0.1 + 1e-9) << k;  // 0.1 Nm: the per mille quantisation
      prev = std::abs(r.io.target[k]);
    }
    EXPECT_EQ(r.io.target.back(), 0.0);
  }
  {
    Rig r(0.0);
    r.io.counts_per_cycle = 100;  // free mode: the output is meant to move
    r.enable();
    IdentPlan p = make_plan(64, 1, 3, 2.0, 8.0);
    p.mode = IdentMode::free;
    r.start(p);
    r.run(static_cast<int>(p.total_samples) + 60);
    EXPECT_EQ(r.law->identification().state_from_any(), IdentState::done);
    EXPECT_EQ(r.law->identification().stop_from_any(), IdentStop::completed);
  }
}
