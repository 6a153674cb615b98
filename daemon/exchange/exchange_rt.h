// RT side of the shared-memory torque exchange (layout: exchange_layout.h): once per cycle the RT
// thread reads and validates the client's command block and publishes the cycle's state block.
//
// read_command_from_rt():
//   1. header magic and layout version are checked every cycle (a foreign write into the segment
//      rejects the command: Reject::bad_magic / bad_version, counted every cycle it persists);
//   2. a command block whose seq word has not changed since the last cycle is not decoded again
//      (status unchanged: no new write — the freshness policy sees no fresh command);
//   3. a free claim (owner_pid 0) or a block never written (seq 0) is status no_client;
//   4. the copy is taken with the seqlock; a torn copy is retried ONCE, a second torn copy is
//      Reject::torn (the loop is bounded: at most two copies per cycle);
//   5. the copy is validated: layout_version, unknown flag bits, client_pid == owner_pid, finite
//      values, |r|, |ff| and |r + ff| within the configured torque limit. A rejected command never
//      reaches the drive; it is counted once per write (per seq value), by reason.
// publish_state_from_rt(): the seqlock write of the state block, with this reader's rejection
// counters and the current claim holder filled in.
//
// All of it is wait-free: no lock, no syscall, no allocation, no exception; bounded work per call.
// The object lives in the RT process (its counters are not in shared memory except as published).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "daemon/exchange/exchange_layout.h"

namespace hdtorque::exchange {

enum class ReadStatus : std::uint8_t {
  accepted,   // a new, valid command (in CommandRead::command)
  unchanged,  // no write since the last cycle (or the same rejected/torn write again)
  no_client,  // no claim, or nothing ever written
  rejected,   // a new write, or a broken header, rejected for CommandRead::reason
};

struct CommandRead {
  ReadStatus status = ReadStatus::no_client;
  Reject reason = Reject::count;  // valid when status == rejected
  Command command{};              // valid when status == accepted
};

// Runs on the RT thread (from read_command_from_rt; also the fuzz target): pure validation of one
// whole copy against the claim holder and the torque limit; Reject::count when it may be used.
inline Reject validate_command(const Command& c, std::uint32_t owner_pid, double torque_limit_nm) noexcept {
  if (c.layout_version != kLayoutVersion) return Reject::bad_version;
  if ((c.flags & ~kKnownFlags) != 0) return Reject::bad_flags;
  if (c.client_pid != owner_pid) return Reject::not_owner;
  const double ff = (c.flags & kFlagFeedforward) ? c.feedforward_nm : 0.0;
  if (!std::isfinite(c.reference_nm) || !std::isfinite(ff)) return Reject::non_finite;
  // Written so that a NaN limit rejects too (the comparisons are all false for NaN).
  if (!(std::fabs(c.reference_nm) <= torque_limit_nm) || !(std::fabs(ff) <= torque_limit_nm) ||
      !(std::fabs(c.reference_nm + ff) <= torque_limit_nm))
    return Reject::over_limit;
  return Reject::count;
}

class ExchangeRt {
 public:
  // `segment` is the mapped, initialised segment (ExchangeSegment::get()); torque_limit_nm > 0,
  // finite (checked by the configuration).
  ExchangeRt(Segment* segment, double torque_limit_nm) noexcept
      : seg_(segment), limit_(torque_limit_nm) {}

  CommandRead read_command_from_rt() noexcept {
    CommandRead r;
    const Header& h = seg_->header;
    if (h.magic.load(std::memory_order_relaxed) != kMagic) return header_reject_from_rt(Reject::bad_magic);
    if (h.version.load(std::memory_order_relaxed) != kLayoutVersion)
      return header_reject_from_rt(Reject::bad_version);

    CommandBlock& b = seg_->command;
    const std::uint64_t peek = b.seq.load(std::memory_order_relaxed);
    if (have_last_ && peek == last_seq_) {
      r.status = ReadStatus::unchanged;
      return r;
    }
    const std::uint32_t owner = b.owner_pid.load(std::memory_order_acquire);
    if (peek == 0 || owner == 0) {
      r.status = ReadStatus::no_client;
      return r;
    }
    Command c;
    std::uint64_t seq = 0;
    if (!try_read_command(b, c, seq) && !try_read_command(b, c, seq)) {
      // Counted once per seq value: a writer that died mid-write leaves seq odd for good.
      have_last_ = true;
      last_seq_ = seq;
      return reject_from_rt(Reject::torn);
    }
    have_last_ = true;
    last_seq_ = seq;
    const Reject why = validate_command(c, owner, limit_);
    if (why != Reject::count) return reject_from_rt(why);
    if (!(c.flags & kFlagFeedforward)) c.feedforward_nm = 0.0;
    ++accepted_;
    r.status = ReadStatus::accepted;
    r.command = c;
    return r;
  }

  // Publishes `s` with rejected[], writer_pid filled in from this reader. Wait-free.
  void publish_state_from_rt(State s) noexcept {
    for (std::size_t i = 0; i < kRejectCount; ++i) s.rejected[i] = rejected_[i];
    s.writer_pid = seg_->command.owner_pid.load(std::memory_order_relaxed);
    write_state(seg_->state, s);
  }

  std::uint64_t rejected(Reject r) const noexcept { return rejected_[static_cast<std::size_t>(r)]; }
  std::uint64_t accepted() const noexcept { return accepted_; }

 private:
  CommandRead reject_from_rt(Reject why) noexcept {
    ++rejected_[static_cast<std::size_t>(why)];
    CommandRead r;
    r.status = ReadStatus::rejected;
    r.reason = why;
    return r;
  }
  CommandRead header_reject_from_rt(Reject why) noexcept {
    have_last_ = false;  // decode the command again once the header is whole
    return reject_from_rt(why);
  }

  Segment* seg_;
  double limit_;
  bool have_last_ = false;
  std::uint64_t last_seq_ = 0;
  std::array<std::uint64_t, kRejectCount> rejected_{};
  std::uint64_t accepted_ = 0;
};

}  // namespace hdtorque::exchange
