// RT side of the torque exchange (daemon/exchange/exchange_rt.h): what read_command_from_rt()
// accepts, what it rejects and under which counter, that each bad write is counted once, that a
// torn block is retried at most once, and that publish_state_from_rt() reaches a client reader.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <limits>
#include <memory>

#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/exchange/freshness.h"

namespace ex = hdtorque::exchange;

namespace {

constexpr double kLimit = 10.0;
constexpr std::uint32_t kOwner = 4242;
constexpr std::uint64_t kToken = 0x1234'5678'9abc'def0ull;

struct Fixture {
  std::unique_ptr<ex::Segment> seg = std::make_unique<ex::Segment>();
  ex::ExchangeRt rt{seg.get(), kLimit};
  ex::Claim claim{seg.get(), kToken, kOwner, 1};  // the state and the command file are one Segment here
  ex::Claim released{nullptr, 0, 0, 2};
  std::uint64_t seq = 0;
  Fixture() {
    ex::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
    rt.publish_claim_non_rt(&claim);
  }
  ex::Command cmd(double r, double ff = 0.0) {
    ex::Command c;
    c.reference_nm = r;
    c.feedforward_nm = ff;
    c.flags = ex::kFlagFeedforward;
    c.client_pid = kOwner;
    c.token = kToken;
    c.client_seq = seq++;
    c.client_time_ns = 1;
    return c;
  }
  void write(const ex::Command& c) { ex::write_command(seg->command, c); }
};

void expect_rejected_once(Fixture& f, const ex::Command& c, ex::Reject why) {
  f.write(c);
  const ex::CommandRead r = f.rt.read_command_from_rt();
  EXPECT_EQ(r.status, ex::ReadStatus::rejected);
  EXPECT_EQ(r.reason, why) << ex::reject_name(r.reason);
  EXPECT_EQ(f.rt.rejected(why), 1u);
  EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::unchanged) << "counted again without a new write";
  EXPECT_EQ(f.rt.rejected(why), 1u);
  for (std::size_t i = 0; i < ex::kRejectCount; ++i) {
    if (static_cast<ex::Reject>(i) != why) {
      EXPECT_EQ(f.rt.rejected(static_cast<ex::Reject>(i)), 0u) << i;
    }
  }
}

}  // namespace

TEST(ExchangeRt, no_client_before_any_claim_or_write) {
  Fixture f;
  EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::no_client);  // claimed, never written
  f.rt.publish_claim_non_rt(&f.released);
  f.write(f.cmd(1.0));
  EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::no_client);  // written, claim released
}

TEST(ExchangeRt, accepts_a_valid_command_once_then_reports_unchanged) {
  Fixture f;
  ex::Command c = f.cmd(2.5, -0.5);
  c.flags |= ex::kFlagAfcOn;
  f.write(c);
  const ex::CommandRead r = f.rt.read_command_from_rt();
  ASSERT_EQ(r.status, ex::ReadStatus::accepted);
  EXPECT_EQ(r.command.reference_nm, 2.5);
  EXPECT_EQ(r.command.feedforward_nm, -0.5);
  EXPECT_EQ(r.command.flags, ex::kFlagFeedforward | ex::kFlagAfcOn);
  EXPECT_EQ(r.command.client_seq, 0u);
  EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::unchanged);
  f.write(f.cmd(3.0));
  EXPECT_EQ(f.rt.read_command_from_rt().command.client_seq, 1u);
  EXPECT_EQ(f.rt.accepted(), 2u);
}

TEST(ExchangeRt, feedforward_without_its_flag_is_ignored_as_zero) {
  Fixture f;
  ex::Command c = f.cmd(1.0, 99.0);  // 99 would be over the limit if it were meant
  c.flags = 0;
  f.write(c);
  const ex::CommandRead r = f.rt.read_command_from_rt();
  ASSERT_EQ(r.status, ex::ReadStatus::accepted);
  EXPECT_EQ(r.command.feedforward_nm, 0.0);
}

TEST(ExchangeRt, nan_reference_is_rejected_as_non_finite) {
  Fixture f;
  expect_rejected_once(f, f.cmd(std::numeric_limits<double>::quiet_NaN()), ex::Reject::non_finite);
}

TEST(ExchangeRt, infinite_feedforward_is_rejected_as_non_finite) {
  Fixture f;
  expect_rejected_once(f, f.cmd(1.0, -std::numeric_limits<double>::infinity()), ex::Reject::non_finite);
}

TEST(ExchangeRt, reference_above_the_torque_limit_is_rejected_as_over_limit) {
  Fixture f;
  expect_rejected_once(f, f.cmd(-10.001), ex::Reject::over_limit);
}

TEST(ExchangeRt, reference_plus_feedforward_above_the_limit_is_rejected_although_each_is_within) {
  Fixture f;
  expect_rejected_once(f, f.cmd(6.0, 6.0), ex::Reject::over_limit);
}

TEST(ExchangeRt, reference_exactly_at_the_limit_is_accepted) {
  Fixture f;
  f.write(f.cmd(kLimit));
  EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::accepted);
}

TEST(ExchangeRt, command_of_another_layout_version_is_rejected_as_bad_version) {
  Fixture f;
  ex::Command c = f.cmd(1.0);
  c.layout_version = ex::kLayoutVersion + 1;
  expect_rejected_once(f, c, ex::Reject::bad_version);
}

TEST(ExchangeRt, command_without_the_claims_token_is_rejected_as_not_owner) {
  Fixture f;
  ex::Command c = f.cmd(1.0);
  c.token = kToken + 1;
  expect_rejected_once(f, c, ex::Reject::not_owner);
}

TEST(ExchangeRt, unknown_flag_bits_are_rejected_as_bad_flags) {
  Fixture f;
  ex::Command c = f.cmd(1.0);
  c.flags |= 0x80;
  expect_rejected_once(f, c, ex::Reject::bad_flags);
}

TEST(ExchangeRt, overwritten_header_magic_rejects_every_cycle_until_restored) {
  Fixture f;
  f.write(f.cmd(1.0));
  f.seg->header.magic.store(0x1234);
  for (int i = 0; i < 3; ++i) {
    const ex::CommandRead r = f.rt.read_command_from_rt();
    EXPECT_EQ(r.status, ex::ReadStatus::rejected);
    EXPECT_EQ(r.reason, ex::Reject::bad_magic);
  }
  EXPECT_EQ(f.rt.rejected(ex::Reject::bad_magic), 3u);
  f.seg->header.magic.store(ex::kMagic);
  EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::accepted);
}

TEST(ExchangeRt, header_of_another_layout_version_is_rejected_as_bad_version) {
  Fixture f;
  f.write(f.cmd(1.0));
  f.seg->header.version.store(ex::kLayoutVersion + 7);
  const ex::CommandRead r = f.rt.read_command_from_rt();
  EXPECT_EQ(r.status, ex::ReadStatus::rejected);
  EXPECT_EQ(r.reason, ex::Reject::bad_version);
}

TEST(ExchangeRt, block_left_mid_write_is_rejected_as_torn_once_and_the_next_write_is_accepted) {
  Fixture f;
  f.write(f.cmd(1.0));
  ASSERT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::accepted);
  // A writer that dies between its two seq stores: seq stays odd, the payload half new.
  f.seg->command.seq.store(f.seg->command.seq.load() + 1);
  f.seg->command.reference_nm.store(9.0);
  const ex::CommandRead r = f.rt.read_command_from_rt();
  EXPECT_EQ(r.status, ex::ReadStatus::rejected);
  EXPECT_EQ(r.reason, ex::Reject::torn);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(f.rt.read_command_from_rt().status, ex::ReadStatus::unchanged);
  EXPECT_EQ(f.rt.rejected(ex::Reject::torn), 1u);
  // The next client (after a claim takeover) completes the odd seq with its first write.
  f.write(f.cmd(-2.0));
  EXPECT_EQ(f.seg->command.seq.load() % 2, 0u);
  const ex::CommandRead ok = f.rt.read_command_from_rt();
  ASSERT_EQ(ok.status, ex::ReadStatus::accepted);
  EXPECT_EQ(ok.command.reference_nm, -2.0);
}

TEST(ExchangeRt, rejected_command_never_replaces_the_reference_in_use) {
  Fixture f;
  ex::FreshnessConfig fc;
  fc.resume_cycles = 1;
  fc.ramp_cycles = 0;
  ex::FreshnessState fs = ex::freshness_init(fc);
  auto cycle = [&] {
    const ex::CommandRead r = f.rt.read_command_from_rt();
    ex::FreshnessInput in;
    in.new_command = r.status == ex::ReadStatus::accepted;
    in.command = r.command;
    return ex::freshness_step_from_rt(fc, fs, in);
  };
  f.write(f.cmd(4.0));
  EXPECT_EQ(cycle().reference_nm, 4.0);
  f.write(f.cmd(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(cycle().reference_nm, 4.0);
  f.write(f.cmd(50.0));
  EXPECT_EQ(cycle().reference_nm, 4.0);
  f.write(f.cmd(-3.0));
  EXPECT_EQ(cycle().reference_nm, -3.0);
}

TEST(ExchangeRt, published_state_carries_counters_and_claim_holder_to_a_reader) {
  Fixture f;
  ex::Command bad = f.cmd(1.0);
  bad.flags |= 0x100;
  f.write(bad);
  f.rt.read_command_from_rt();
  ex::State s;
  s.cycle = 77;
  s.sensor_torque_nm = 1.25;
  s.afc_count = 2;
  s.afc_harmonic[0] = 2;
  s.afc_harmonic[1] = 4;
  s.afc_amplitude_nm[1] = 0.3;
  s.source = static_cast<std::uint32_t>(ex::Source::held);
  s.rejected[0] = 999;  // overwritten by the reader's own counters
  f.rt.publish_state_from_rt(s);
  ex::State got;
  ASSERT_TRUE(ex::try_read_state(f.seg->state, got));
  EXPECT_EQ(got.cycle, 77u);
  EXPECT_EQ(got.sensor_torque_nm, 1.25);
  EXPECT_EQ(got.afc_harmonic[1], 4u);
  EXPECT_EQ(got.afc_amplitude_nm[1], 0.3);
  EXPECT_EQ(got.source, static_cast<std::uint32_t>(ex::Source::held));
  EXPECT_EQ(got.writer_pid, kOwner);
  EXPECT_EQ(got.rejected[static_cast<std::size_t>(ex::Reject::bad_flags)], 1u);
  EXPECT_EQ(got.rejected[static_cast<std::size_t>(ex::Reject::torn)], 0u);
  EXPECT_EQ(f.seg->state.seq.load(), 2u);
}

TEST(ExchangeRt, state_block_mid_write_is_refused_by_the_reader) {
  Fixture f;
  f.rt.publish_state_from_rt(ex::State{});
  ex::State got;
  ASSERT_TRUE(ex::try_read_state(f.seg->state, got));
  f.seg->state.seq.store(3);
  EXPECT_FALSE(ex::try_read_state(f.seg->state, got));
}
