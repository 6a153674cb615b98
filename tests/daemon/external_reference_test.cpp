// An axis with `reference.type: external` in closed loop, in process: BusCycle + the product's
// TorqueLaw with an exchange Segment in ordinary memory, a test "client" writing the command block
// between cycles (in lockstep: after reading the state block of cycle k, before cycle k+1), and a
// CiA 402 drive around the simulated actuator on a virtual clock (the plant's resonances are 10 %
// off the controller's model unless a test says otherwise).
//
// What is proved here:
//  - a fresh client's reference is followed; the state block reports each cycle (number, y, u);
//  - the client's feedforward reaches the RPDO exactly one cycle after the state the client saw;
//  - a client that stops writing: held after hold_cycles, safe reference after fallback_cycles with
//    the ramp (no step above the ramp slope), |u| never above the torque limit, one event per switch;
//  - a new client (new pid, sequence from 0) is taken back after resume_cycles with the ramp;
//  - NaN, over-limit and unknown-flag commands are rejected, counted and never reach u;
//  - a drive fault gives zero torque in the RPDO whatever the client streams;
//  - the client's AFC request switches the AFC.
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <memory>
#include <new>
#include <thread>
#include <vector>

#include "daemon/exchange/exchange_segment.h"
#include "daemon/law/torque_law.h"
#include "daemon/cycle/cycle.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "tests/support/cia402_statusword.h"
#include "vcan_sim/plant/plant.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

constexpr double kT = 1e-3;
constexpr double kRatedNm = 35.0;
constexpr double kLimitNm = 98.0;
constexpr double kNmPerLsb = 0.01;
constexpr double kLsbNm = kRatedNm / 1000.0;  // RPDO resolution (per mille of the rated torque)

plant::PlantConfig test_plant(bool exact_quiet) {
  plant::PlantConfig p;
  p.locked = true;  // output held: the ripple (a function of the motor angle) is a constant
  if (exact_quiet) {
    p.noise_std_nm = 0.0;
    p.adc_bits = 0;
    p.ripple_scale = 0.0;
  } else {
    p.resonance_scale = {0.9, 1.1};
  }
  return p;
}

// TPDO1 (statusword, sensor torque, position) on every SYNC; the RPDO1's target torque is latched
// at the next SYNC. `fault` holds the statusword in Fault.
class PlantIo : public CycleIo {
 public:
  explicit PlantIo(bool exact_quiet) : plant(test_plant(exact_quiet), 7) {}
  plant::Plant plant;
  std::int64_t t = 1'000'000'000;
  std::uint16_t sw = 0x0240;
  bool fault = false;
  double received_nm = 0.0, applied_nm = 0.0;
  bool first_sync = true;
  std::deque<can::CanFrame> rx;

  std::int64_t now_ns() noexcept override { return t; }
  void sleep_until_ns(std::int64_t d) noexcept override { if (d > t) t = d; }
  bool send_from_rt(const can::CanFrame& f) noexcept override {
    if (f.id == 0x080) on_sync();
    if (f.id == 0x201) {
      apply_controlword(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)));
      received_nm = static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8)) * kRatedNm / 1000.0;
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
    if (!first_sync) plant.advance(applied_nm, kT);
    first_sync = false;
    if (fault) sw = 0x0228;
    const plant::PlantOutputs s = plant.sample();
    applied_nm = (sw & 0x6F) == 0x27 ? received_nm : 0.0;
    can::CanFrame f;
    f.id = 0x181;
    f.len = 8;
    f.data[0] = static_cast<std::uint8_t>(sw);
    f.data[1] = static_cast<std::uint8_t>(sw >> 8);
    const auto lsb = static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(s.sensor_torque_nm / kNmPerLsb)));
    f.data[2] = static_cast<std::uint8_t>(lsb);
    f.data[3] = static_cast<std::uint8_t>(lsb >> 8);
    const auto c = static_cast<std::uint32_t>(s.encoder_counts);
    for (int i = 0; i < 4; ++i) f.data[static_cast<std::size_t>(4 + i)] = static_cast<std::uint8_t>(c >> (8 * i));
    rx.push_back(f);
  }
  void apply_controlword(std::uint16_t cw) {
    if (fault) return;  // the fault of this drive is not reset
    sw = test::cia402_statusword_after(sw, cw);
  }
};

exchange::FreshnessConfig freshness() {
  exchange::FreshnessConfig f;
  f.hold_cycles = 3;
  f.fallback_cycles = 20;
  f.resume_cycles = 5;
  f.ramp_cycles = 50;
  return f;
}

// The state segment in memory shared with fork()ed children (the two-process test), zeroed.
struct Unmap {
  void operator()(exchange::Segment* s) const noexcept { ::munmap(s, sizeof(exchange::Segment)); }
};
exchange::Segment* shared_segment() {
  void* p = ::mmap(nullptr, sizeof(exchange::Segment), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::bad_alloc();
  return new (p) exchange::Segment{};
}

struct Cycle {  // what one cycle showed
  exchange::State st;
  double rpdo_nm = 0.0;  // target torque of this cycle's RPDO1
};

struct ExternalLoop {
  explicit ExternalLoop(bool exact_quiet = false) : io(exact_quiet) {
    cfg.cycle.period_us = 1000;
    cfg.cycle.tpdo_deadline_us = 700;
    cfg.cycle.max_missed_tpdos = 3;
    AxisConfig a;
    a.name = "axis0";
    a.node_id = 1;
    a.scaling.rated_torque_nm = kRatedNm;
    a.scaling.max_torque_permille = 2800;
    a.scaling.torque_limit_nm = kLimitNm;
    a.scaling.sensor_nm_per_lsb = kNmPerLsb;
    cfg.axes.push_back(a);
    control::ControllerConfig c;
    c.period_s = kT;
    c.loop_delay_cycles = 1.0;
    c.torque_limit_nm = kLimitNm;
    c.afc.mode = control::AfcMode::dob;
    exchange::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
    auto l = std::make_unique<TorqueLaw>(c, control::ReferenceConfig{});
    l->attach_external_non_rt(seg.get(), freshness());
    law = l.get();
    std::vector<std::unique_ptr<AxisLaw>> laws;
    laws.push_back(std::move(l));
    cycle = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(cfg), std::move(laws), io, ring, stats,
                                       std::vector<ReferenceSource*>{law->external()});
    cycle->axis(0).request = AxisRequest::run;
  }

  // The client: claim with `pid` (a new sealed command file; the previous claim, if any, is given
  // back first), write one command (client_seq + 1).
  void claim(std::uint32_t p) {
    if (token != 0) {
      EXPECT_EQ(law->external()->release_non_rt(token).kind, ClaimOutcome::Kind::ok);
    }
    pid = p;
    seq = 0;
    auto f = exchange::create_command_file_non_rt("default", "axis0");
    ASSERT_TRUE(f.ok) << f.message;
    const ClaimOutcome o = law->external()->claim_non_rt(f.segment.fd(), p, 0, "axis0");
    ASSERT_EQ(o.kind, ClaimOutcome::Kind::ok) << o.message;
    token = o.token;
    files.push_back(std::move(f.segment));
    cmd = files.back().get();
  }
  void write(double r, double ff = 0.0, std::uint32_t flags = exchange::kFlagFeedforward) {
    exchange::Command c;
    c.reference_nm = r;
    c.feedforward_nm = ff;
    c.flags = flags;
    c.client_pid = pid;
    c.token = token;
    c.client_seq = ++seq;
    exchange::write_command(cmd->command, c);
  }
  Cycle step() {
    io.sleep_until_ns(next);
    cycle->cycle_from_rt(next, io.now_ns());
    next += 1'000'000;
    TelemetrySample s;
    while (ring.try_pop(s)) {
    }
    Cycle c;
    EXPECT_TRUE(exchange::try_read_state(seg->state, c.st));
    c.rpdo_nm = io.received_nm;
    return c;
  }
  // Until the drive is enabled and the law runs.
  void enable() {
    for (int i = 0; i < 50; ++i) step();
    ASSERT_TRUE(cycle->axis(0).controlling.load());
  }

  DaemonConfig cfg;
  PlantIo io;
  std::unique_ptr<exchange::Segment, Unmap> seg{shared_segment()};
  TorqueLaw* law = nullptr;
  TelemetryRing ring;
  CycleStats stats;
  std::unique_ptr<BusCycle> cycle;
  std::int64_t next = 2'000'000'000;
  std::uint32_t pid = 0;
  std::uint64_t seq = 0;
  std::uint64_t token = 0;
  std::vector<exchange::ExchangeSegment> files;  // the client's command files (writable mappings)
  exchange::Segment* cmd = nullptr;
};

exchange::Source source(const Cycle& c) { return static_cast<exchange::Source>(c.st.source); }

}  // namespace

TEST(ExternalAxis, fresh_client_reference_is_followed_and_each_cycle_is_published) {
  ExternalLoop L;
  L.enable();
  L.claim(1001);
  std::vector<Cycle> cs;
  for (int k = 0; k < 600; ++k) {
    L.write(10.0 + 5.0 * std::sin(2 * M_PI * 0.5 * k * kT));
    cs.push_back(L.step());
  }
  for (std::size_t k = 1; k < cs.size(); ++k) EXPECT_EQ(cs[k].st.cycle, cs[k - 1].st.cycle + 1);
  EXPECT_EQ(cs.back().st.cycle, L.cycle->sync_count());
  double worst = 0.0;
  for (std::size_t k = 100; k < cs.size(); ++k) {
    ASSERT_EQ(source(cs[k]), exchange::Source::external) << "cycle " << k;
    if (k < 200) continue;  // the resume ramp (50 cycles from cycle 5) and its transient
    EXPECT_NEAR(cs[k].st.applied_torque_nm, cs[k].rpdo_nm, kLsbNm / 2 + 1e-9) << "state u is the RPDO's";
    EXPECT_EQ(cs[k].st.writer_pid, 1001u);
    // y follows r through Q_im (wc = 200 rad/s, lag about 4/wc = 20 ms): at 0.5 Hz, 5 Nm, about
    // 0.3 Nm, plus the sensor's noise and 0.2 Nm ADC step.
    worst = std::max(worst, std::fabs(cs[k].st.sensor_torque_nm - cs[k].st.reference_nm));
  }
  EXPECT_LT(worst, 0.7) << "largest |y - r| while following the client";
  EXPECT_NEAR(cs.back().st.reference_nm, 10.0 + 5.0 * std::sin(2 * M_PI * 0.5 * 599 * kT), 1e-12);
}

TEST(ExternalAxis, client_feedforward_reaches_the_rpdo_one_cycle_after_the_state_it_answers) {
  ExternalLoop L(true);  // the plant the controller models, no noise, no ripple: u = ff
  L.enable();
  L.claim(1002);
  // Chirp 2 -> 60 Hz, 5 Nm, as feedforward on reference 0; ff[j] is written after the state of
  // cycle j was read.
  std::vector<double> ff, u;
  std::vector<std::uint64_t> seen;
  Cycle c = L.step();
  for (int j = 0; j < 1500; ++j) {
    const double t = j * kT;
    const double f = 5.0 * std::sin(2 * M_PI * (2.0 * t + 0.5 * (58.0 / 1.5) * t * t));
    L.write(0.0, f);
    ff.push_back(f);
    seen.push_back(c.st.cycle);
    c = L.step();
    u.push_back(c.rpdo_nm);  // RPDO of cycle seen[j] + 1
  }
  // rms(u[j + L] - ff[j]) for lags 0..4 (in cycles after the state the client saw: L + 1).
  double best = 1e9, second = 1e9;
  int best_lag = -1;
  for (int lag = 0; lag <= 4; ++lag) {
    double e2 = 0.0;
    int n = 0;
    for (std::size_t j = 300; j + 4 < ff.size(); ++j) {
      const double e = u[j + static_cast<std::size_t>(lag)] - ff[j];
      e2 += e * e;
      ++n;
    }
    const double rms = std::sqrt(e2 / n);
    std::printf("lag %d cycle(s) after the state seen: rms(u - ff) = %.4f Nm\n", lag + 1, rms);
    if (rms < best) {
      second = best;
      best = rms;
      best_lag = lag;
    } else {
      second = std::min(second, rms);
    }
  }
  EXPECT_EQ(best_lag + 1, 1) << "the feedforward must be in the RPDO of the cycle after the state seen";
  EXPECT_LT(best, 0.05) << "u = ff up to the RPDO resolution " << kLsbNm << " Nm";
  EXPECT_GT(second, 10 * best);
}

TEST(ExternalAxis, silent_client_is_held_then_ramped_to_zero_within_the_torque_limit) {
  ExternalLoop L;
  L.enable();
  L.claim(1003);
  for (int k = 0; k < 300; ++k) {
    L.write(20.0);
    L.step();
  }
  ExternalEvent start[8];
  ASSERT_EQ(L.law->external()->poll_events_non_rt(start, 8), 1);  // the axis starts on the safe reference
  EXPECT_EQ(start[0].from, exchange::Source::fallback);
  EXPECT_EQ(start[0].to, exchange::Source::external);
  EXPECT_EQ(start[0].stale_cycles, 5u) << "resume_cycles fresh commands";
  // The client stops: the last fresh command was read in the previous cycle.
  std::vector<Cycle> cs;
  for (int k = 0; k < 200; ++k) cs.push_back(L.step());
  auto first = [&](exchange::Source s) {
    for (std::size_t k = 0; k < cs.size(); ++k)
      if (source(cs[k]) == s) return static_cast<int>(k) + 1;  // stale cycles at that point
    return -1;
  };
  EXPECT_EQ(first(exchange::Source::held), 3) << "held after hold_cycles";
  EXPECT_EQ(first(exchange::Source::fallback), 20) << "safe reference after fallback_cycles";
  double max_step = 0.0, max_u = 0.0;
  double prev = 20.0;
  for (const Cycle& c : cs) {
    max_step = std::max(max_step, std::fabs(c.st.reference_nm - prev));
    prev = c.st.reference_nm;
    max_u = std::max(max_u, std::fabs(c.rpdo_nm));
  }
  const double slope = 20.0 / 50.0;
  std::printf("safe ramp: max reference step %.4f Nm/cycle (slope 20 Nm / 50 cycles = %.4f), max |u| %.3f Nm\n",
              max_step, slope, max_u);
  EXPECT_LE(max_step, slope + 1e-9);
  EXPECT_GT(max_step, 0.99 * slope) << "the ramp is linear over ramp_cycles";
  EXPECT_DOUBLE_EQ(cs[19 + 50 - 1].st.reference_nm, 0.0) << "zero after ramp_cycles";
  EXPECT_GT(cs[19 + 50 - 2].st.reference_nm, 0.0);
  EXPECT_LE(max_u, kLimitNm);
  // On the zero reference u only cancels the (constant: output locked) ripple, about 1 Nm here.
  EXPECT_LT(std::fabs(cs.back().rpdo_nm), 2.0);
  ExternalEvent ev[8];
  const int n = L.law->external()->poll_events_non_rt(ev, 8);
  ASSERT_EQ(n, 2);
  EXPECT_EQ(ev[0].from, exchange::Source::external);
  EXPECT_EQ(ev[0].to, exchange::Source::held);
  EXPECT_EQ(ev[0].stale_cycles, 3u);
  EXPECT_EQ(ev[1].to, exchange::Source::fallback);
  EXPECT_EQ(ev[1].stale_cycles, 20u);
  EXPECT_NE(describe_external_event("axis0", ev[1]).find("axis axis0: torque exchange source held -> fallback after 20 "
                                                          "stale cycle(s) (client pid 1003"),
            std::string::npos)
      << describe_external_event("axis0", ev[1]);
  const ExternalCounters xc = L.law->external()->counters_from_any();
  EXPECT_EQ(xc.to_held, 1u);
  EXPECT_EQ(xc.to_safe, 1u);
}

TEST(ExternalAxis, new_client_is_taken_back_after_resume_cycles_with_the_ramp) {
  ExternalLoop L;
  L.enable();
  L.claim(1004);
  for (int k = 0; k < 100; ++k) {
    L.write(15.0);
    L.step();
  }
  for (int k = 0; k < 100; ++k) L.step();  // gone: safe reference 0
  L.claim(2004);                           // a new process: new pid, sequence from 0
  std::vector<Cycle> cs;
  for (int k = 0; k < 200; ++k) {
    L.write(-10.0);
    cs.push_back(L.step());
  }
  int first_ext = -1;
  for (std::size_t k = 0; k < cs.size() && first_ext < 0; ++k)
    if (source(cs[k]) == exchange::Source::external) first_ext = static_cast<int>(k) + 1;
  EXPECT_EQ(first_ext, 5) << "external after resume_cycles fresh commands";
  double max_step = 0.0, prev = 0.0;
  for (const Cycle& c : cs) {
    max_step = std::max(max_step, std::fabs(c.st.reference_nm - prev));
    prev = c.st.reference_nm;
  }
  EXPECT_LE(max_step, 10.0 / 50.0 + 1e-9);
  EXPECT_DOUBLE_EQ(cs[4 + 49].st.reference_nm, -10.0);
  EXPECT_EQ(cs.back().st.writer_pid, 2004u);
  EXPECT_NEAR(cs.back().st.sensor_torque_nm, -10.0, 0.5);
  EXPECT_EQ(L.law->external()->counters_from_any().to_external, 2u);  // the first client, then this one
}

TEST(ExternalAxis, nan_over_limit_and_unknown_flag_commands_are_rejected_and_never_reach_u) {
  ExternalLoop L;
  L.enable();
  L.claim(1005);
  for (int k = 0; k < 200; ++k) {
    L.write(3.0);
    L.step();
  }
  struct Bad {
    double r, ff;
    std::uint32_t flags;
    exchange::Reject why;
  };
  const Bad bad[] = {{std::nan(""), 0.0, exchange::kFlagFeedforward, exchange::Reject::non_finite},
                     {3.0, std::numeric_limits<double>::infinity(), exchange::kFlagFeedforward, exchange::Reject::non_finite},
                     {500.0, 0.0, exchange::kFlagFeedforward, exchange::Reject::over_limit},
                     {60.0, 60.0, exchange::kFlagFeedforward, exchange::Reject::over_limit},
                     {3.0, 0.0, 0x40u, exchange::Reject::bad_flags}};
  for (const Bad& b : bad) {
    const std::uint64_t before = L.law->external()->counters_from_any().rejected[static_cast<std::size_t>(b.why)];
    L.write(b.r, b.ff, b.flags);
    const Cycle c = L.step();
    EXPECT_EQ(c.st.rejected[static_cast<std::size_t>(b.why)], before + 1) << exchange::reject_name(b.why);
    EXPECT_DOUBLE_EQ(c.st.reference_nm, 3.0) << "the last valid reference stays in use";
    EXPECT_TRUE(std::isfinite(c.rpdo_nm));
    EXPECT_LT(std::fabs(c.rpdo_nm - 3.0), 2.0) << exchange::reject_name(b.why) << ": u " << c.rpdo_nm;
    L.write(3.0);
    L.step();
  }
}

TEST(ExternalAxis, drive_fault_gives_zero_torque_whatever_the_client_streams) {
  ExternalLoop L;
  L.enable();
  L.claim(1006);
  for (int k = 0; k < 100; ++k) {
    L.write(20.0, 10.0);
    L.step();
  }
  ASSERT_GT(std::fabs(L.io.received_nm), 10.0);
  L.io.fault = true;
  for (int k = 0; k < 100; ++k) {
    L.write(20.0, 10.0);
    const Cycle c = L.step();
    if (k >= 1) {  // the fault is seen in the TPDO of the SYNC after it was set
      EXPECT_EQ(c.rpdo_nm, 0.0) << "cycle " << k << " after the fault";
      EXPECT_EQ(c.st.applied_torque_nm, 0.0);
      EXPECT_NE(c.st.fault_flags & kLawFaultDrive, 0u);
    }
  }
}

TEST(ExternalAxis, client_afc_request_switches_the_afc) {
  ExternalLoop L;
  L.enable();
  L.claim(1007);
  Cycle c;
  for (int k = 0; k < 10; ++k) {  // external after resume_cycles: until then the safe request (off)
    L.write(5.0, 0.0, exchange::kFlagAfcOn);
    c = L.step();
    if (k == 2) {
      EXPECT_EQ(L.law->afc_mode_from_any(), control::AfcMode::off) << "safe_afc_on is false";
    }
  }
  EXPECT_EQ(L.law->afc_mode_from_any(), control::AfcMode::dob);
  EXPECT_EQ(c.st.afc_on, 1u);
  EXPECT_EQ(c.st.afc_count, 2u);
  EXPECT_EQ(c.st.afc_harmonic[0], 2u);
  EXPECT_EQ(c.st.afc_harmonic[1], 4u);
  L.write(5.0, 0.0, 0);
  c = L.step();
  EXPECT_EQ(L.law->afc_mode_from_any(), control::AfcMode::off);
  EXPECT_EQ(c.st.afc_on, 0u);
}

namespace {

// The largest |y − r| over cycles [from, to) of a client process streaming
// r = 10 + 5 sin(2π 2 t) (a fork()ed child writing the shared command file of the claim in lockstep:
// after the state of cycle k, the command for cycle k + 1), with its slope (layout version 4) when
// `with_rate`. The law runs in this process; nothing but the shared memory passes between the two.
double client_process_tracking(bool with_rate, std::uint64_t* accepted) {
  ExternalLoop L(true);
  L.enable();
  L.claim(1001);
  exchange::Segment* cmd = L.cmd;
  exchange::PreviewBlock* pv = L.files.back().preview();
  EXPECT_NE(pv, nullptr);  // create_command_file_non_rt makes version-4 files
  const exchange::Segment* state = L.seg.get();
  const std::uint64_t token = L.token;
  constexpr int kCycles = 700;
  auto r_of = [](double t) { return 10.0 + 5.0 * std::sin(2 * M_PI * 2.0 * t); };
  auto rate_of = [](double t) { return 5.0 * 2 * M_PI * 2.0 * std::cos(2 * M_PI * 2.0 * t); };
  const std::uint64_t first_cycle = L.cycle->sync_count();
  const pid_t child = ::fork();
  if (child == 0) {  // the client process: only the layout's writers, as the clients use them
    std::uint64_t seen = first_cycle, seq = 0;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (seq < static_cast<std::uint64_t>(kCycles) && std::chrono::steady_clock::now() < give_up) {
      exchange::State s;
      if (!exchange::try_read_state(state->state, s) || s.cycle == seen) {
        std::this_thread::yield();
        continue;
      }
      seen = s.cycle;
      const double t = static_cast<double>(s.cycle + 1) * kT;  // the cycle this command is for
      exchange::Command c;
      c.reference_nm = r_of(t);
      c.flags = exchange::kFlagFeedforward | (with_rate ? exchange::kFlagReferenceRate : 0u);
      c.client_pid = 1001;
      c.token = token;
      c.client_seq = ++seq;
      exchange::Preview p;
      p.client_seq = c.client_seq;
      p.reference_rate_nm_s = rate_of(t);
      exchange::write_preview(*pv, p);
      exchange::write_command(cmd->command, c);
    }
    ::_exit(0);
  }
  EXPECT_GT(child, 0);
  double worst = 0.0;
  std::uint64_t answered = 0;
  for (int k = 0; k < kCycles; ++k) {
    const Cycle c = L.step();
    // Lockstep: wait until the client has answered this cycle's state.
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (cmd->command.client_seq.load() < answered + 1 && std::chrono::steady_clock::now() < give_up)
      std::this_thread::yield();
    ++answered;
    if (k >= 300) worst = std::max(worst, std::fabs(c.st.sensor_torque_nm - c.st.reference_nm));
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  *accepted = L.law->external()->counters_from_any().accepted;
  return worst;
}

}  // namespace

TEST(ExternalAxis, a_client_process_reference_slope_reaches_the_law_as_the_preview) {
  // 2 Hz, 5 Nm: r changes at up to 63 Nm/s. Without the slope y lags r by Q_im's delay and the
  // bus cycle (about 21 ms: |y − r| up to 1.3 Nm); with it the IMC follows r + (dr/dt) 21 T, left
  // with the curvature the slope does not tell: ½ |r''| (21 T)² = 0.17 Nm at the peaks.
  std::uint64_t acc_with = 0, acc_without = 0;
  const double with = client_process_tracking(true, &acc_with);
  const double without = client_process_tracking(false, &acc_without);
  std::printf("client process: largest |y - r| %.4f Nm with the slope, %.4f Nm without (%llu / %llu accepted)\n", with,
              without, static_cast<unsigned long long>(acc_with), static_cast<unsigned long long>(acc_without));
  EXPECT_GE(acc_with, 690u);
  EXPECT_GT(without, 1.0);
  EXPECT_LT(with, 0.2);
  EXPECT_LT(with * 5.0, without);
}

TEST(ExternalAxis, the_take_in_ramp_is_previewed_so_y_follows_it_without_the_filters_lag) {
  // A client takes the axis from its safe reference (0 Nm) with a constant −10 Nm: the ramp of 50
  // cycles changes r at 200 Nm/s. Followed as r(k) alone, y lags it by Q_im's delay and the bus
  // cycle (about 21 ms: 4.2 Nm; measured without the ramp's preview 4.28 Nm largest, 1.92 Nm rms);
  // previewed as the ramp it is, what is left is Q_im's rounding of the ramp's two corners (the
  // spread of its impulse response about its mean delay, about 1.7 Nm at this slope).
  ExternalLoop L(true);
  L.enable();
  L.claim(1005);
  double worst = 0.0, sum_sq = 0.0;
  int followed = 0;
  for (int k = 0; k < 200; ++k) {
    L.write(-10.0);
    const Cycle c = L.step();
    if (source(c) != exchange::Source::external) continue;
    const double e = c.st.sensor_torque_nm - c.st.reference_nm;
    worst = std::max(worst, std::fabs(e));
    sum_sq += e * e;
    ++followed;
  }
  const double rms = std::sqrt(sum_sq / std::max(1, followed));
  std::printf("take-in ramp 0 -> -10 Nm in 50 cycles: largest |y - r| %.3f Nm, rms %.3f Nm over %d cycles\n", worst, rms,
              followed);
  EXPECT_GE(followed, 190);
  EXPECT_LT(worst, 0.5 * 200.0 * 0.021) << "at most half the lag of r(k) alone";
  EXPECT_LT(rms, 0.8);
}

TEST(ExternalAxis, a_version_3_client_is_still_served_without_preview) {
  ExternalLoop L(true);
  L.enable();
  // An old client: a 448-byte command file of layout version 3, commands of version 3.
  L.pid = 1001;
  auto f = exchange::create_command_file_non_rt("default", "axis0", 1'000'000, 3);
  ASSERT_TRUE(f.ok) << f.message;
  EXPECT_EQ(f.segment.size(), sizeof(exchange::Segment));
  EXPECT_EQ(f.segment.preview(), nullptr);
  const ClaimOutcome o = L.law->external()->claim_non_rt(f.segment.fd(), 1001, 0, "axis0");
  ASSERT_EQ(o.kind, ClaimOutcome::Kind::ok) << o.message;
  L.token = o.token;
  L.files.push_back(std::move(f.segment));
  L.cmd = L.files.back().get();
  auto write_v3 = [&](double r, std::uint32_t flags) {
    exchange::Command c;
    c.layout_version = 3;
    c.reference_nm = r;
    c.flags = flags;
    c.client_pid = 1001;
    c.token = L.token;
    c.client_seq = ++L.seq;
    exchange::write_command(L.cmd->command, c);
  };
  Cycle c;
  for (int k = 0; k < 300; ++k) {
    write_v3(5.0, exchange::kFlagFeedforward);
    c = L.step();
  }
  EXPECT_EQ(source(c), exchange::Source::external);
  EXPECT_NEAR(c.st.reference_nm, 5.0, 1e-12);
  EXPECT_NEAR(c.st.sensor_torque_nm, 5.0, 0.05);
  EXPECT_EQ(c.st.rejected[static_cast<std::size_t>(exchange::Reject::bad_version)], 0u);
  // The slope flag is not part of version 3: such a command is rejected (bad_flags), not followed.
  write_v3(7.0, exchange::kFlagFeedforward | exchange::kFlagReferenceRate);
  c = L.step();
  c = L.step();
  EXPECT_EQ(c.st.rejected[static_cast<std::size_t>(exchange::Reject::bad_flags)], 1u);
  EXPECT_NEAR(c.st.reference_nm, 5.0, 1e-12);
}
