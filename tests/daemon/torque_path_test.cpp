// The torque path in closed loop, in process: BusCycle (the RT loop) with the product's TorqueLaw,
// talking through an injected CycleIo to a drive that runs the simulated actuator (hdt_plant) on a
// virtual clock. CAN order: the drive samples y_k at SYNC k, the command computed in cycle k is
// latched at SYNC k+1 and applied over [k+1, k+2]. Scenario: quasi-constant speed (11.4 rps, load
// inertia 10 kg m^2), gravity-compensating reference r = -35.4 sin(theta_m / 50), DOB-based AFC on
// harmonics 2 and 4 (config/scenarios/quasi_constant.yaml).
//
// What is proved here:
//  - the stop ramp (AxisRequest::ramp_down): the applied torque falls monotonically and linearly to
//    zero over shutdown.ramp_ms, and the IMC output never winds up beyond the torque limit;
//  - missed samples (k = 1, 2, 3 TPDOs dropped every few revolutions): no speed-estimate spike, AFC
//    estimates barely move, the ripple after recovery equals the undisturbed run's;
//  - run-time reference changes: a step without `from` starts from the reference in force.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <set>
#include <vector>

#include "daemon/design/ripple_metrics.h"
#include "daemon/law/torque_law.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "daemon/rt/spsc_ring.h"
#include "tests/support/law_loop.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

constexpr double kT = 1e-3;
constexpr double kRatedNm = 35.0;
constexpr double kLimitNm = 98.0;
constexpr double kNmPerLsb = 0.01;

// quiet: no sensor noise and no ADC step (the effect of a disturbance on the AFC estimates and
// the ripple is then not buried in the estimates' noise-driven wander).
plant::PlantConfig quasi_constant_plant(bool quiet, double speed_offset_rps = 0.0) {
  plant::PlantConfig p;
  p.initial_speed_rps = 11.4 + speed_offset_rps;
  p.inertia_kg_m2 = 10.0;
  if (quiet) {
    p.noise_std_nm = 0.0;
    p.adc_bits = 0;
  }
  return p;
}

control::ControllerConfig quasi_constant_controller() {
  control::ControllerConfig c;  // defaults: IMC 200 rad/s order 4, DOB 180 Hz, DOB-AFC h = 2, 4
  c.period_s = kT;
  c.loop_delay_cycles = 1.0;
  c.torque_limit_nm = kLimitNm;
  return c;
}

control::ReferenceConfig gravity_reference() {
  control::ReferenceConfig r;
  r.type = control::ReferenceType::gravity;
  r.amplitude_nm = 35.4;
  r.gear_ratio = 50.0;
  return r;
}

// A CiA 402 drive around the simulated actuator: TPDO1 (statusword, sensor torque, position) on
// every SYNC unless dropped; the target torque of the last RPDO1 is latched at the next SYNC.
class PlantIo : public CycleIo {
 public:
  PlantIo(std::uint64_t seed, bool quiet, double speed_offset_rps)
      : plant(quasi_constant_plant(quiet, speed_offset_rps), seed) {}

  plant::Plant plant;
  std::int64_t t = 1'000'000'000;
  std::uint16_t sw = 0x0240;
  double received_nm = 0.0;   // target torque of the last RPDO1
  double applied_nm = 0.0;    // latched at SYNC, applied until the next one
  bool first_sync = true;
  std::uint64_t syncs = 0;
  std::set<std::uint64_t> drop;   // SYNC numbers (1-based) whose TPDO1 is not sent
  std::deque<can::CanFrame> rx;
  std::vector<double> true_omega;  // per SYNC: the plant's motor speed at the sample
  std::vector<double> true_y;      // per SYNC: the true output torque at the sample (no noise, no ADC)
  std::vector<double> applied;     // per SYNC: the torque applied from this SYNC on

  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override { if (d > t) t = d; }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    if (f.id == 0x080) on_sync();
    if (f.id == 0x201) {
      apply_controlword(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)));
      const auto permille = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8));
      received_nm = permille * kRatedNm / 1000.0;
    }
    return true;
  }
  bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline) noexcept override {
    if (rx.empty()) {
      if (deadline > t) t = deadline;
      return false;
    }
    f = rx.front();
    rx.pop_front();
    t += 100'000;
    return true;
  }

 private:
  void on_sync() {
    ++syncs;
    if (!first_sync) plant.advance(applied_nm, kT);
    first_sync = false;
    const plant::PlantOutputs s = plant.sample();
    true_omega.push_back(s.omega_m_rad_s);
    true_y.push_back(s.torque_nm);
    applied_nm = (sw & 0x6F) == 0x27 ? received_nm : 0.0;
    applied.push_back(applied_nm);
    if (drop.count(syncs)) return;
    can::CanFrame f;
    f.id = 0x181;
    f.len = 8;
    f.data[0] = static_cast<std::uint8_t>(sw);
    f.data[1] = static_cast<std::uint8_t>(sw >> 8);
    const auto lsb = static_cast<std::int16_t>(std::lround(s.sensor_torque_nm / kNmPerLsb));
    f.data[2] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(lsb));
    f.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(lsb) >> 8);
    const auto c = static_cast<std::uint32_t>(s.encoder_counts);
    for (int i = 0; i < 4; ++i) f.data[static_cast<std::size_t>(4 + i)] = static_cast<std::uint8_t>(c >> (8 * i));
    rx.push_back(f);
  }
  void apply_controlword(std::uint16_t cw) { sw = test::cia402_statusword_after(sw, cw); }
};

DaemonConfig one_axis_config(std::uint32_t ramp_ms) {
  DaemonConfig c;
  c.cycle.period_us = 1000;
  c.cycle.tpdo_deadline_us = 700;
  c.cycle.max_missed_tpdos = 3;
  c.shutdown.ramp_ms = ramp_ms;
  c.telemetry.decimation = 1;
  AxisConfig a;
  a.node_id = 1;
  a.scaling.rated_torque_nm = kRatedNm;
  a.scaling.max_torque_permille = 2800;
  a.scaling.torque_limit_nm = kLimitNm;
  a.scaling.sensor_nm_per_lsb = kNmPerLsb;
  c.axes.push_back(a);
  return c;
}

// BusCycle + TorqueLaw + PlantIo, one cycle per period on the virtual clock; telemetry kept.
struct Loop : test::LawLoop<PlantIo> {
  // speed_offset_rps: added to the plant's initial motor speed.
  explicit Loop(std::uint32_t ramp_ms = 200, bool quiet = false, double speed_offset_rps = 0.0,
                const control::ReferenceConfig& ref = gravity_reference())
      : LawLoop(one_axis_config(ramp_ms),
                std::make_unique<TorqueLaw>(quasi_constant_controller(), ref),
                2'000'000'000, std::uint64_t{1}, quiet, speed_offset_rps) {}
  void run(int n) {
    run_cycles(n, [this](const TelemetrySample& s) { tel.push_back(s); }, [this] { x.push_back(afc()); });
  }
  // AFC estimates (cos, sin) per harmonic, in harmonic order.
  std::vector<double> afc() const {
    int orders[8];
    double c[8], s[8];
    const int n = law->harmonics(orders, c, s, 8);
    std::vector<double> v;
    for (int i = 0; i < n; ++i) {
      v.push_back(c[i]);
      v.push_back(s[i]);
    }
    return v;
  }
  std::vector<TelemetrySample> tel;
  std::vector<std::vector<double>> x;  // AFC estimates after each cycle
};

}  // namespace

// ---- 1. stop ramp ------------------------------------------------------------------------------

TEST(TorquePathRamp, stop_ramp_falls_linearly_to_zero_over_ramp_ms_and_the_imc_output_stays_within_the_limit) {
  constexpr std::uint32_t kRampMs = 200;
  Loop lp(kRampMs);
  lp.run(1500);  // AFC converged, holding ~35 Nm against gravity
  const double u0 = lp.tel.back().u_nm;
  ASSERT_GT(std::abs(u0), 5.0) << "not holding the load before the ramp";
  // The ramp's starting bound: the largest |u| of the last ramp_ms.
  double b0 = 0.0;
  for (std::size_t i = lp.tel.size() - kRampMs; i < lp.tel.size(); ++i) b0 = std::max(b0, std::abs(lp.tel[i].u_nm));
  const std::size_t start = lp.tel.size();
  lp.cycle->axis(0).request = AxisRequest::ramp_down;
  lp.run(static_cast<int>(kRampMs) + 50);
  ASSERT_TRUE(lp.cycle->axis(0).ramp_done.load());

  // Never above the bound b0 (1 - n / N); from the cycle the command reaches it (the law asks for
  // more: it holds the load), it follows the bound linearly and |u| never rises.
  double over = 0.0, lin_err = 0.0, max_ufb = 0.0, rise = 0.0;
  std::size_t joined = 0;
  for (std::size_t i = start; i < lp.tel.size(); ++i) {
    const auto n = static_cast<double>(i - start);
    const double bound = b0 * std::max(0.0, 1.0 - n / kRampMs);
    over = std::max(over, std::abs(lp.tel[i].u_nm) - bound);
    if (joined == 0 && std::abs(std::abs(lp.tel[i].u_nm) - bound) < 1e-6) joined = i;
    if (joined != 0) {
      lin_err = std::max(lin_err, std::abs(std::abs(lp.tel[i].u_nm) - bound));
      if (i > joined) rise = std::max(rise, std::abs(lp.tel[i].u_nm) - std::abs(lp.tel[i - 1].u_nm));
    }
    max_ufb = std::max(max_ufb, std::abs(lp.tel[i].u_fb_nm));
  }
  // Applied at the drive (after the per-mille quantisation) at the end: zero.
  const double applied_end = lp.io.applied.back();
  std::printf("ramp: u0 %.3f Nm, starting bound (envelope) %.3f Nm, at the bound from ramp cycle %zu, then max "
              "| |u| - bound | %.4f Nm, largest rise of |u| %.4f Nm, above the bound %.2e Nm, max |u_fb| %.3f Nm "
              "(limit %.0f), applied at the end %.4f Nm\n",
              u0, b0, joined - start, lin_err, rise, over, max_ufb, kLimitNm, applied_end);
  ASSERT_NE(joined, 0u) << "the command never reached the bound";
  EXPECT_LE(joined - start, static_cast<std::size_t>(kRampMs / 2));
  constexpr double kTolNm = 0.02 * 35.4;  // 2 % of the held gravity torque
  EXPECT_LE(over, 1e-9) << "|u| above the ramp's bound";
  EXPECT_LE(lin_err, kTolNm);
  EXPECT_LE(rise, 1e-9) << "|u| rose once at the bound";
  EXPECT_LE(max_ufb, kLimitNm);
  EXPECT_EQ(applied_end, 0.0);
  EXPECT_EQ(lp.tel.back().u_nm, 0.0);
}

// With a zero reference the command is the AFC's ripple cancellation alone, u = −u_ff, crossing
// zero four times per motor revolution (harmonic 2). A ramp that starts at such a crossing must not
// cut the ripple cancellation at once: its bound starts from the envelope of |u| (the largest |u|
// of the last ramp_ms), not from the one sample |u(ramp start)| ≈ 0. Compared with the same loop
// without a ramp (identical up to the ramp's start), the command may have lost at most what the
// bound has fallen since the start, u_env n / N (before: the whole ripple within 11 cycles).
TEST(TorquePathRamp, a_ramp_starting_at_a_zero_crossing_of_the_ripple_fades_the_ripple_instead_of_cutting_it) {
  constexpr std::uint32_t kRampMs = 200;
  auto make = [] {
    return std::make_unique<Loop>(200u, true, 0.0, control::ReferenceConfig{});  // r = 0
  };
  auto ramped = make();
  auto unramped = make();
  ramped->run(1500);  // AFC converged
  unramped->run(1500);
  // Up to the next zero crossing of u (the two loops are identical so far).
  double prev = ramped->tel.back().u_nm;
  int to_crossing = 0;
  for (; to_crossing < 100; ++to_crossing) {
    ramped->run(1);
    unramped->run(1);
    const double u = ramped->tel.back().u_nm;
    if ((u > 0.0) != (prev > 0.0)) break;
    prev = u;
  }
  ASSERT_LT(to_crossing, 100) << "no zero crossing of u";
  double envelope = 0.0;
  for (std::size_t i = ramped->tel.size() - kRampMs; i < ramped->tel.size(); ++i)
    envelope = std::max(envelope, std::abs(ramped->tel[i].u_nm));
  ASSERT_GT(envelope, 0.5) << "no ripple cancellation to ramp";
  const std::size_t start = ramped->tel.size();
  const double u_start = std::abs(ramped->tel.back().u_nm);
  ramped->cycle->axis(0).request = AxisRequest::ramp_down;
  ramped->run(static_cast<int>(kRampMs) / 2);
  unramped->run(static_cast<int>(kRampMs) / 2);
  double worst = 0.0, worst_lost = 0.0;  // largest loss beyond the bound's fall, and the loss there
  for (std::size_t i = start; i < ramped->tel.size(); ++i) {
    const auto n = static_cast<double>(i - start);
    const double lost = std::abs(ramped->tel[i].u_nm - unramped->tel[i].u_nm);
    const double excess = lost - envelope * n / kRampMs;
    if (excess > worst) {
      worst = excess;
      worst_lost = lost;
    }
  }
  std::printf("ramp at a zero crossing: |u| at the start %.4f Nm, envelope %.3f Nm, largest loss of the command "
              "against the loop without ramp beyond the bound's fall %.4f Nm (loss %.3f Nm)\n",
              u_start, envelope, worst, worst_lost);
  EXPECT_LE(worst, 0.05 * envelope);
}

// ---- 2. missed samples -------------------------------------------------------------------------

namespace {

struct DropRun {
  double max_speed_error = 0.0;   // |omega estimate - true motor speed| after the first drop
  double max_afc_move = 0.0;      // max over drops and harmonics |X(after) - X(before)| / |X(before)|
  double ripple_db[2] = {0, 0};   // h = 2, 4: ripple after recovery vs the undisturbed run
};

// Largest relative move of an AFC estimate from the cycle before each drop to `after` cycles past it.
double afc_move(const Loop& lp, const std::vector<std::uint64_t>& starts, std::uint64_t after) {
  double worst = 0.0;
  for (const std::uint64_t s : starts) {
    const auto& a = lp.x[s - 2];  // after cycle s - 1 (x[i]: after cycle i + 1)
    const auto& b = lp.x[s - 2 + after];
    for (std::size_t h = 0; h + 1 < a.size(); h += 2)
      worst = std::max(worst, std::hypot(b[h] - a[h], b[h + 1] - a[h + 1]) / std::hypot(a[h], a[h + 1]));
  }
  return worst;
}

// Runs `cycles`; from `first` on, `k` consecutive TPDOs are dropped every `every` cycles until `last`.
Loop& run_with_drops(Loop& lp, int cycles, std::uint32_t k, std::uint64_t first, std::uint64_t every,
                     std::uint64_t last) {
  if (k > 0)
    for (std::uint64_t s = first; s < last; s += every)
      for (std::uint32_t j = 0; j < k; ++j) lp.io.drop.insert(s + j);
  lp.run(cycles);
  return lp;
}

// Ripple windows of the true torque error y − r (the sensor's noise and ADC step are not in it).
std::vector<control::RippleWindow> windows(const Loop& lp, int h, double from_s) {
  std::vector<double> t, th, e;
  for (const auto& s : lp.tel) {
    if (s.t_s < from_s || !(s.flags & 1)) continue;
    t.push_back(s.t_s);
    th.push_back(s.theta_m_rad);
    e.push_back(lp.io.true_y[s.cycle - 1] - s.r_nm);
  }
  return control::ripple_windows(t, th, e, h);
}

}  // namespace

TEST(TorquePathMissedSamples, dropped_tpdos_cause_no_speed_spike_barely_move_the_afc_and_leave_the_ripple_as_undisturbed) {
  // Sensor without noise and ADC step. 16 s; drops from 0.8 s every 0.35 s (about 4 motor
  // revolutions) until 2.2 s; ripple compared from 2.5 s on (about 150 revolutions: the window
  // amplitudes of the converged AFC scatter by ±100 %, their mean over 300 windows by a few %).
  constexpr int kCycles = 16000;
  constexpr std::uint64_t kFirst = 800, kEvery = 350, kLast = 2200, kAfter = 30;
  constexpr double kRippleFrom = 2.5;
  std::vector<std::uint64_t> starts;
  for (std::uint64_t s = kFirst; s < kLast; s += kEvery) starts.push_back(s);
  Loop ref_run(200, true);
  run_with_drops(ref_run, kCycles, 0, 0, 1, 0);
  const double ref_move = afc_move(ref_run, starts, kAfter);
  // The undisturbed ripple level: the mean over three runs whose initial speeds differ by 1e-6 and
  // 1e-4 rps (the level of one run scatters by about ±0.5 dB with such a change: the residual of the
  // converged AFC is a wander, not a fixed ripple).
  double ref_ripple[2] = {0, 0};
  for (const double dv : {0.0, 1e-6, 1e-4}) {
    Loop u(200, true, dv);
    if (dv != 0.0) u.run(kCycles);
    const Loop& w = dv == 0.0 ? ref_run : u;
    for (int i = 0; i < 2; ++i) {
      const double a = control::mean_amplitude(windows(w, 2 + 2 * i, kRippleFrom), 0, 1000);
      std::printf("undisturbed (initial speed %+g rps): ripple h%d %.4f Nm\n", dv, 2 + 2 * i, a);
      ref_ripple[i] += a / 3.0;
    }
  }
  for (std::uint32_t k = 1; k <= 3; ++k) {
    Loop lp(200, true);
    run_with_drops(lp, kCycles, k, kFirst, kEvery, kLast);
    DropRun r;
    // Speed estimate vs the plant's motor speed at the same sample, on every controlled cycle.
    for (const auto& s : lp.tel) {
      if (s.cycle < kFirst || !(s.flags & 1) || (s.flags & 2)) continue;
      r.max_speed_error = std::max(r.max_speed_error, std::abs(s.omega_m_rad_s - lp.io.true_omega[s.cycle - 1]));
    }
    double ref_err = 0.0;
    for (const auto& s : ref_run.tel)
      if (s.cycle >= kFirst && (s.flags & 1))
        ref_err = std::max(ref_err, std::abs(s.omega_m_rad_s - ref_run.io.true_omega[s.cycle - 1]));
    r.max_afc_move = afc_move(lp, starts, kAfter);
    for (int i = 0; i < 2; ++i) {
      const double a = control::mean_amplitude(windows(lp, 2 + 2 * i, kRippleFrom), 0, 1000);
      r.ripple_db[i] = 20.0 * std::log10(a / ref_ripple[i]);
    }
    std::printf("k = %u dropped: max speed error %.3f rad/s (undisturbed %.3f), AFC estimates moved up to %.1f %% "
                "in %llu cycles from a drop (undisturbed %.1f %%), ripple after recovery h2 %+.2f dB h4 %+.2f dB "
                "vs undisturbed (%.4f / %.4f Nm); missed %llu\n",
                k, r.max_speed_error, ref_err, 100.0 * r.max_afc_move, static_cast<unsigned long long>(kAfter),
                100.0 * ref_move, r.ripple_db[0], r.ripple_db[1], ref_ripple[0], ref_ripple[1],
                static_cast<unsigned long long>(lp.stats->missed_tpdos.load()));
    EXPECT_EQ(lp.stats->missed_tpdos.load(), k * starts.size());
    EXPECT_LE(r.max_speed_error, ref_err + 1.0) << "speed spike after " << k << " dropped samples";
    EXPECT_LE(r.max_afc_move, ref_move + 0.05) << k << " dropped";  // 5 % more than undisturbed
    EXPECT_LE(std::abs(r.ripple_db[0]), 1.0) << k << " dropped";
    EXPECT_LE(std::abs(r.ripple_db[1]), 1.0) << k << " dropped";
  }
}


// ---- 3. run-time reference changes -------------------------------------------------------------

namespace {
control::ReferenceConfig constant_reference(double v) {
  control::ReferenceConfig r;
  r.type = control::ReferenceType::constant;
  r.value_nm = v;
  return r;
}
LawInput input_at(std::uint64_t k) {
  LawInput in;
  in.controlling = true;  // a controlled cycle with a fresh sample: the law steps
  in.fresh = true;
  in.t_s = static_cast<double>(k) * kT;
  return in;
}
}  // namespace

TEST(TorquePathReference, a_reference_change_whose_command_cannot_be_queued_gives_its_slot_back) {
  TorqueLaw law(quasi_constant_controller(), constant_reference(0.0));
  rt::SpscRing<LawCommand, 64> ring;
  LawCommand filler;
  filler.kind = LawCommand::Kind::afc_reset;
  while (ring.try_push(filler)) {
  }
  EXPECT_EQ(law.queue_reference_non_rt(constant_reference(5.0), false, ring), TorqueLaw::QueueResult::queue_full);
  LawCommand c;
  while (ring.try_pop(c)) law.command_from_rt(c);
  // The queue has room again: the change goes through (the slot was given back), and is taken.
  ASSERT_EQ(law.queue_reference_non_rt(constant_reference(5.0), false, ring), TorqueLaw::QueueResult::queued);
  // A second change before the loop took the first is refused, not lost.
  EXPECT_EQ(law.queue_reference_non_rt(constant_reference(6.0), false, ring),
            TorqueLaw::QueueResult::previous_pending);
  while (ring.try_pop(c)) law.command_from_rt(c);
  EXPECT_DOUBLE_EQ(law.update_from_rt(input_at(1)).r_nm, 5.0);
  EXPECT_EQ(law.queue_reference_non_rt(constant_reference(6.0), false, ring), TorqueLaw::QueueResult::queued);
}

TEST(TorquePathReference, a_step_without_from_starts_from_the_reference_in_force_when_the_loop_takes_it) {
  TorqueLaw law(quasi_constant_controller(), constant_reference(10.0));
  rt::SpscRing<LawCommand, 64> ring;
  std::uint64_t k = 0;
  for (; k < 5; ++k) law.update_from_rt(input_at(k));
  // The reference changes on the RT side (a new constant value), after any snapshot a non-RT reader
  // may have taken: 20 Nm is in force.
  LawCommand set;
  set.kind = LawCommand::Kind::reference_constant;
  set.a = 20.0;
  law.command_from_rt(set);
  for (; k < 10; ++k) EXPECT_DOUBLE_EQ(law.update_from_rt(input_at(k)).r_nm, 20.0);
  // "reference step 30 at +5 ms", no start value: built non-RT with a placeholder start (0) and
  // rebased when taken.
  control::ReferenceConfig step = constant_reference(0.0);
  const double t_step = static_cast<double>(k + 5) * kT;
  step.steps = {{t_step, 30.0}};
  ASSERT_EQ(law.queue_reference_non_rt(step, true, ring), TorqueLaw::QueueResult::queued);
  LawCommand c;
  while (ring.try_pop(c)) law.command_from_rt(c);
  for (int i = 0; i < 10; ++i, ++k) {
    const double r = law.update_from_rt(input_at(k)).r_nm;
    EXPECT_DOUBLE_EQ(r, static_cast<double>(k) * kT >= t_step - 1e-12 ? 30.0 : 20.0) << "cycle " << k;
  }
}

TEST(TorquePathHeldCommand, a_command_after_a_held_cycle_acts_after_the_held_command_entered_the_model) {
  // Law a: held cycle, command (reset), next update with the held cycle's applied u. Law b: the
  // same with the applied u given first by an update of its own, then the command: the order in
  // which the controller sees them (hold, then reset) is the same, and so are the commands after.
  TorqueLaw a(quasi_constant_controller(), constant_reference(5.0));
  TorqueLaw b(quasi_constant_controller(), constant_reference(5.0));
  std::uint64_t k = 0;
  for (; k < 20; ++k) {
    LawInput in = input_at(k);
    in.y_nm = 0.1 * static_cast<double>(k);
    (void)a.update_from_rt(in);
    (void)b.update_from_rt(in);
  }
  LawInput held = input_at(k++);
  held.fresh = false;
  const double applied = a.update_from_rt(held).u_nm - 1.5;  // a cycle's clamp cut it
  (void)b.update_from_rt(held);
  LawCommand reset;
  reset.kind = LawCommand::Kind::reset;
  a.command_from_rt(reset);
  LawInput give = input_at(k);
  give.controlling = false;
  give.applied_nm = applied;
  (void)b.update_from_rt(give);
  b.command_from_rt(reset);
  for (int i = 0; i < 10; ++i, ++k) {
    LawInput in = input_at(k);
    in.y_nm = 2.0;
    in.applied_nm = i == 0 ? applied : 0.0;
    EXPECT_DOUBLE_EQ(a.update_from_rt(in).u_nm, b.update_from_rt(in).u_nm) << "cycle " << k;
  }
}
