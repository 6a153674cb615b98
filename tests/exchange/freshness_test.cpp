// Freshness policy (daemon/exchange/freshness.h): every transition of the state machine, the ramps,
// the counters and events, a client that is SIGKILLed (its sequence stops) and one that restarts
// (new pid, sequence from 0 again).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "daemon/exchange/freshness.h"

namespace ex = hdtorque::exchange;
using ex::Source;

namespace {

ex::FreshnessConfig config() {
  ex::FreshnessConfig c;
  c.hold_cycles = 3;
  c.fallback_cycles = 10;
  c.resume_cycles = 4;
  c.ramp_cycles = 5;
  return c;
}

// A scripted client: fresh() writes a new client_seq, stale() writes nothing new.
struct Driver {
  ex::FreshnessConfig cfg = config();
  ex::FreshnessState st = ex::freshness_init(cfg);
  std::uint32_t pid = 100;
  std::uint64_t seq = 0;
  double configured = 0.0;
  std::vector<ex::FreshnessEvent> events;

  ex::FreshnessOutput step(bool new_command, double ref, double ff = 0.0, bool afc = false) {
    ex::FreshnessInput in;
    in.new_command = new_command;
    in.command.reference_nm = ref;
    in.command.feedforward_nm = ff;
    in.command.flags = ex::kFlagFeedforward | (afc ? ex::kFlagAfcOn : 0u);
    in.command.client_pid = pid;
    in.command.client_seq = seq;
    in.configured_nm = configured;
    const ex::FreshnessOutput o = ex::freshness_step_from_rt(cfg, st, in);
    if (o.has_event) events.push_back(o.event);
    return o;
  }
  ex::FreshnessOutput fresh(double ref, double ff = 0.0, bool afc = false) {
    ++seq;
    return step(true, ref, ff, afc);
  }
  ex::FreshnessOutput stale() { return step(false, 0.0); }
  // Brings the machine onto external at `ref` (resume + ramp done).
  void go_external(double ref) {
    for (std::uint32_t i = 0; i < cfg.resume_cycles + cfg.ramp_cycles; ++i) fresh(ref);
    ASSERT_EQ(st.source, Source::external);
    ASSERT_EQ(st.out_ref, ref);
    events.clear();
  }
};

}  // namespace

TEST(Freshness, starts_on_zero_torque_fallback_without_any_client) {
  Driver d;
  for (int i = 0; i < 50; ++i) {
    const auto o = d.stale();
    EXPECT_EQ(o.source, Source::fallback);
    EXPECT_EQ(o.reference_nm, 0.0);
    EXPECT_FALSE(o.has_event);
  }
}

TEST(Freshness, starts_on_the_configured_generator_when_that_is_the_safe_reference) {
  Driver d;
  d.cfg.safe = ex::SafeReference::configured;
  d.st = ex::freshness_init(d.cfg);
  d.configured = 1.75;
  const auto o = d.stale();
  EXPECT_EQ(o.source, Source::configured);
  EXPECT_EQ(o.reference_nm, 1.75);
}

TEST(Freshness, external_only_after_resume_cycles_consecutive_fresh_commands) {
  Driver d;
  for (std::uint32_t i = 1; i < d.cfg.resume_cycles; ++i) EXPECT_EQ(d.fresh(5.0).source, Source::fallback) << i;
  d.stale();  // an interruption restarts the count
  for (std::uint32_t i = 1; i < d.cfg.resume_cycles; ++i) EXPECT_EQ(d.fresh(5.0).source, Source::fallback) << i;
  const auto o = d.fresh(5.0);
  EXPECT_EQ(o.source, Source::external);
  ASSERT_TRUE(o.has_event);
  EXPECT_EQ(o.event.from, Source::fallback);
  EXPECT_EQ(o.event.to, Source::external);
  EXPECT_EQ(o.event.client_pid, 100u);
  EXPECT_EQ(d.st.to_external, 1u);
}

TEST(Freshness, resume_ramps_linearly_from_the_safe_value_to_the_moving_client_reference) {
  Driver d;
  for (std::uint32_t i = 1; i < d.cfg.resume_cycles; ++i) d.fresh(0.0);
  // ramp_cycles = 5 from 0: out_i = (i/5) x_i, with the client reference x_i moving.
  const double xs[] = {10.0, 8.0, 6.0, 4.0, 2.0, 1.0, 1.0};
  const double want[] = {2.0, 3.2, 3.6, 3.2, 2.0, 1.0, 1.0};
  for (int i = 0; i < 7; ++i) {
    const auto o = d.fresh(xs[i]);
    EXPECT_EQ(o.source, Source::external);
    EXPECT_NEAR(o.reference_nm, want[i], 1e-12) << i;
    EXPECT_EQ(o.ramping, i < 5) << i;
  }
}

TEST(Freshness, a_ramp_preview_is_the_value_the_ramp_outputs_n_cycles_later) {
  // Both ways: onto a client's constant reference (resume) and from it to zero (fallback); the
  // preview taken at each ramping cycle, for every n, against the output actually produced then.
  Driver d;
  d.cfg.ramp_cycles = 12;
  d.st = ex::freshness_init(d.cfg);
  for (std::uint32_t i = 1; i < d.cfg.resume_cycles; ++i) d.fresh(-14.0);
  std::vector<ex::FreshnessOutput> out;
  for (int k = 0; k < 40; ++k) out.push_back(d.fresh(-14.0));
  d.cfg.fallback_cycles = 10;
  for (int k = 0; k < 60; ++k) out.push_back(d.stale());
  int previewed = 0;
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k].has_ramp, out[k].ramping) << k;
    if (!out[k].has_ramp) continue;
    for (std::size_t n = 0; k + n < out.size() && n < 20; ++n) {
      const double x_then = out[k + n].ramping ? out[k + n].ramp.target_nm : out[k + n].reference_nm;
      EXPECT_NEAR(ex::ramp_preview_nm(out[k].ramp, static_cast<double>(n), x_then), out[k + n].reference_nm, 1e-12)
          << "cycle " << k << " n " << n;
      ++previewed;
    }
  }
  EXPECT_GE(previewed, 2 * 12 * 10) << "both ramps were previewed";
}

TEST(Freshness, a_ramp_carries_the_clients_slope_only_while_the_client_is_followed) {
  Driver d;
  for (std::uint32_t i = 1; i < d.cfg.resume_cycles; ++i) d.fresh(3.0);
  ex::FreshnessInput in;
  in.new_command = true;
  in.command.reference_nm = 3.0;
  in.command.flags = ex::kFlagReferenceRate;
  in.command.reference_rate_nm_s = 40.0;
  in.command.client_pid = d.pid;
  in.command.client_seq = ++d.seq;
  const ex::FreshnessOutput o = ex::freshness_step_from_rt(d.cfg, d.st, in);
  ASSERT_TRUE(o.has_ramp);
  EXPECT_FALSE(o.has_rate) << "the ramp, not the client, sets the slope while ramping";
  EXPECT_TRUE(o.ramp.target_has_rate);
  EXPECT_EQ(o.ramp.target_rate_nm_s, 40.0);
  EXPECT_EQ(o.ramp.step, 1u);
  // Going to the safe reference: the target is zero, no slope.
  for (std::uint32_t i = 0; i + 1 < d.cfg.fallback_cycles; ++i) d.stale();
  const auto f = d.stale();
  ASSERT_EQ(f.source, Source::fallback);
  ASSERT_TRUE(f.has_ramp);
  EXPECT_FALSE(f.ramp.target_has_rate);
  EXPECT_EQ(f.ramp.target_nm, 0.0);
}

TEST(Freshness, a_slew_limited_ramp_is_not_previewed) {
  Driver d;
  d.cfg.ref_slew_nm_per_cycle = 0.5;
  for (std::uint32_t i = 1; i < d.cfg.resume_cycles; ++i) d.fresh(10.0);
  const auto o = d.fresh(10.0);  // ramp step 1 of 5: 2 Nm, cut to 0.5
  EXPECT_TRUE(o.ramping);
  EXPECT_TRUE(o.slew_limited);
  EXPECT_FALSE(o.has_ramp);
}

TEST(Freshness, rewriting_the_same_client_sequence_is_stale_and_held_after_hold_cycles) {
  Driver d;
  d.go_external(3.0);
  // The client keeps writing but its sequence does not advance (a stuck loop).
  for (std::uint32_t i = 1; i < d.cfg.hold_cycles; ++i) EXPECT_EQ(d.step(true, 9.0).source, Source::external) << i;
  const auto o = d.step(true, 9.0);
  EXPECT_EQ(o.source, Source::held);
  EXPECT_EQ(o.reference_nm, 3.0) << "a write with an old sequence must not change the reference";
  ASSERT_TRUE(o.has_event);
  EXPECT_EQ(o.event.from, Source::external);
  EXPECT_EQ(o.event.to, Source::held);
  EXPECT_EQ(d.st.to_held, 1u);
}

TEST(Freshness, held_returns_to_external_on_one_fresh_command_without_a_ramp) {
  Driver d;
  d.go_external(3.0);
  for (std::uint32_t i = 0; i < d.cfg.hold_cycles; ++i) d.stale();
  ASSERT_EQ(d.st.source, Source::held);
  const std::uint64_t before = d.st.to_external;
  const auto o = d.fresh(3.5);
  EXPECT_EQ(o.source, Source::external);
  EXPECT_EQ(o.reference_nm, 3.5);
  EXPECT_FALSE(o.ramping);
  EXPECT_EQ(d.st.to_external, before + 1);
}

TEST(Freshness, client_sigkill_stops_the_sequence_then_held_then_zero_fallback_with_a_linear_ramp) {
  Driver d;
  d.go_external(4.0);
  d.fresh(4.0, 1.0, true);
  // SIGKILL: nothing new from here on.
  std::vector<ex::FreshnessOutput> out;
  for (int i = 0; i < 30; ++i) out.push_back(d.stale());
  for (std::uint32_t i = 0; i + 1 < d.cfg.hold_cycles; ++i) EXPECT_EQ(out[i].source, Source::external) << i;
  for (std::uint32_t i = d.cfg.hold_cycles - 1; i + 1 < d.cfg.fallback_cycles; ++i) {
    EXPECT_EQ(out[i].source, Source::held) << i;
    EXPECT_EQ(out[i].reference_nm, 4.0) << i;
    EXPECT_EQ(out[i].feedforward_nm, 1.0) << i;
    EXPECT_TRUE(out[i].afc_on) << i;
  }
  const std::size_t k = d.cfg.fallback_cycles - 1;  // the cycle of the switch
  EXPECT_EQ(out[k].source, Source::fallback);
  for (std::uint32_t i = 0; i < d.cfg.ramp_cycles; ++i) {
    const double a = static_cast<double>(i + 1) / d.cfg.ramp_cycles;
    EXPECT_NEAR(out[k + i].reference_nm, 4.0 * (1.0 - a), 1e-12) << i;
    EXPECT_NEAR(out[k + i].feedforward_nm, 1.0 * (1.0 - a), 1e-12) << i;
    EXPECT_FALSE(out[k + i].afc_on);
  }
  for (std::size_t i = k + d.cfg.ramp_cycles; i < out.size(); ++i) EXPECT_EQ(out[i].reference_nm, 0.0) << i;
  ASSERT_EQ(d.events.size(), 2u);
  EXPECT_EQ(d.events[0].to, Source::held);
  EXPECT_EQ(d.events[1].from, Source::held);
  EXPECT_EQ(d.events[1].to, Source::fallback);
  EXPECT_EQ(d.st.to_held, 1u);
  EXPECT_EQ(d.st.to_safe, 1u);
}

TEST(Freshness, fallback_to_the_configured_generator_ramps_onto_its_moving_value) {
  Driver d;
  d.cfg.safe = ex::SafeReference::configured;
  d.st = ex::freshness_init(d.cfg);
  d.go_external(5.0);
  for (std::uint32_t i = 0; i + 1 < d.cfg.fallback_cycles; ++i) d.stale();
  d.configured = -1.0;
  const auto first = d.stale();
  EXPECT_EQ(first.source, Source::configured);
  EXPECT_NEAR(first.reference_nm, 5.0 + 0.2 * (-1.0 - 5.0), 1e-12);
  for (std::uint32_t i = 1; i < d.cfg.ramp_cycles; ++i) d.stale();
  d.configured = -1.5;
  EXPECT_EQ(d.stale().reference_nm, -1.5);
}

TEST(Freshness, restarted_client_with_new_pid_and_sequence_from_zero_is_accepted_and_resumes) {
  Driver d;
  d.go_external(2.0);
  for (int i = 0; i < 40; ++i) d.stale();  // killed
  ASSERT_EQ(d.st.source, Source::fallback);
  const std::uint64_t before = d.st.to_external;
  // Restart: another pid, client_seq starts at 0 again (lower than the last one seen).
  d.pid = 200;
  d.seq = 0;
  ex::FreshnessOutput o{};
  for (std::uint32_t i = 0; i < d.cfg.resume_cycles; ++i) {
    o = d.step(true, -2.0);
    ++d.seq;
  }
  EXPECT_EQ(o.source, Source::external);
  ASSERT_TRUE(o.has_event);
  EXPECT_EQ(o.event.client_pid, 200u);
  EXPECT_NEAR(o.reference_nm, -2.0 / d.cfg.ramp_cycles, 1e-12);  // first ramp step from 0
  EXPECT_EQ(d.st.to_external, before + 1);
}

TEST(Freshness, restarted_client_reusing_the_pid_with_sequence_from_zero_is_fresh) {
  Driver d;
  d.go_external(2.0);
  const std::uint64_t last = d.seq;
  ASSERT_GT(last, 3u);
  for (int i = 0; i < 40; ++i) d.stale();
  d.seq = 0;  // same pid (reused), counter restarted
  for (std::uint32_t i = 0; i < d.cfg.resume_cycles; ++i) {
    d.step(true, 1.0);
    ++d.seq;
  }
  EXPECT_EQ(d.st.source, Source::external);
}

TEST(Freshness, stale_during_the_resume_ramp_still_goes_held_then_fallback_to_zero) {
  Driver d;
  for (std::uint32_t i = 0; i < d.cfg.resume_cycles; ++i) d.fresh(10.0);  // external, ramp 1/5 -> 2.0
  ASSERT_NEAR(d.st.out_ref, 2.0, 1e-12);
  for (int i = 0; i < 40; ++i) d.stale();
  EXPECT_EQ(d.st.source, Source::fallback);
  EXPECT_EQ(d.st.out_ref, 0.0);
  EXPECT_EQ(d.st.to_held, 1u);
  EXPECT_EQ(d.st.to_safe, 1u);
}

TEST(Freshness, zero_ramp_cycles_switches_in_one_step) {
  Driver d;
  d.cfg.ramp_cycles = 0;
  for (std::uint32_t i = 0; i < d.cfg.resume_cycles; ++i) d.fresh(7.0);
  EXPECT_EQ(d.st.out_ref, 7.0);
  for (std::uint32_t i = 0; i < d.cfg.fallback_cycles; ++i) d.stale();
  EXPECT_EQ(d.st.source, Source::fallback);
  EXPECT_EQ(d.st.out_ref, 0.0);
}

TEST(Freshness, config_check_names_the_bad_key) {
  ex::FreshnessConfig c = config();
  EXPECT_EQ(ex::check_freshness_config(c), "");
  c.hold_cycles = 0;
  EXPECT_NE(ex::check_freshness_config(c).find("hold_cycles"), std::string::npos);
  c = config();
  c.fallback_cycles = c.hold_cycles;
  EXPECT_NE(ex::check_freshness_config(c).find("fallback_cycles"), std::string::npos);
  c = config();
  c.resume_cycles = 0;
  EXPECT_NE(ex::check_freshness_config(c).find("resume_cycles"), std::string::npos);
}

TEST(Freshness, ramp_ms_converts_to_whole_cycles_of_the_period) {
  EXPECT_EQ(ex::ramp_cycles_for(100.0, 1'000'000), 100u);
  EXPECT_EQ(ex::ramp_cycles_for(2.6, 1'000'000), 3u);
  EXPECT_EQ(ex::ramp_cycles_for(100.0, 500'000), 200u);
  EXPECT_EQ(ex::ramp_cycles_for(0.0, 1'000'000), 0u);
  EXPECT_EQ(ex::ramp_cycles_for(std::nan(""), 1'000'000), 0u);
}
