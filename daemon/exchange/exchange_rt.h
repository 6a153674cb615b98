// RT side of the shared-memory torque exchange (layout: hdtorque/exchange.h): once per cycle the RT
// thread reads and validates the claim holder's command block and publishes the cycle's state block.
//
// The command side is a Claim published by the non-RT side (publish_claim_non_rt): the claim
// holder's sealed command file, mapped read-only, and the claim's token. The RT thread picks up a
// new Claim at its next read and reports the generation it uses (seen_generation_from_any), so the
// non-RT side unmaps a replaced file only once the RT thread no longer reads it.
//
// read_command_from_rt():
//   1. no claim, or a released one: status no_client;
//   2. the command file's header magic and layout version (kMinLayoutVersion..kLayoutVersion) are
//      checked every cycle (a foreign write rejects the command: Reject::bad_magic / bad_version,
//      counted every cycle it persists);
//   3. a command block whose seq word has not changed since the last cycle is not decoded again
//      (status unchanged: no new write — the freshness policy sees no fresh command); seq 0
//      (never written) is no_client;
//   4. the copy is taken with the seqlock; a torn copy is retried ONCE, a second torn copy is
//      Reject::torn (the loop is bounded: at most two copies per cycle);
//   5. version 4 with kFlagReferenceRate: the preview block is copied (seqlock, one retry); its
//      slope belongs to the command when its client_seq is the command's, otherwise the flag is
//      cleared in the copy (the command is followed without preview);
//   6. the copy is validated: layout_version, unknown flag bits (kFlagReferenceRate is unknown to
//      version 3), token == the claim's token, finite values (the slope included), |r|, |ff| and
//      |r + ff| within the configured torque limit. A rejected command never reaches the drive; it
//      is counted once per write (per seq value), by reason.
// publish_state_from_rt(): the seqlock write of the state block, with this reader's rejection
// counters and the current claim holder's pid filled in.
//
// All of it is wait-free: no lock, no syscall, no allocation, no exception; bounded work per call.
// The object lives in the RT process (its counters are not in shared memory except as published).
#pragma once

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>

#include "hdtorque/exchange.h"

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

// The command side as the RT thread sees it. Immutable once published; the non-RT side keeps it
// (and the mapping `command` points into) alive until seen_generation_from_any() >= the
// generation of the Claim that replaced it.
struct Claim {
  const Segment* command = nullptr;  // the holder's command file; nullptr: released
  std::uint64_t token = 0;           // every command must carry it
  std::uint32_t pid = 0;             // the holder's pid (SO_PEERCRED), reported as writer_pid
  std::uint64_t generation = 0;      // > 0, +1 per published Claim
  const PreviewBlock* preview = nullptr;  // a version-4 command file's preview block (nullptr: none)
};

// Runs on the RT thread (from read_command_from_rt; also the fuzz target): pure validation of one
// whole copy against the claim's token and the torque limit; Reject::count when it may be used.
inline Reject validate_command(const Command& c, std::uint64_t token, double torque_limit_nm) noexcept {
  if (c.layout_version < kMinLayoutVersion || c.layout_version > kLayoutVersion) return Reject::bad_version;
  if ((c.flags & ~(c.layout_version >= 4 ? kKnownFlags : kKnownFlagsV3)) != 0) return Reject::bad_flags;
  if (c.token != token) return Reject::not_owner;
  const double ff = (c.flags & kFlagFeedforward) ? c.feedforward_nm : 0.0;
  if (!std::isfinite(c.reference_nm) || !std::isfinite(ff)) return Reject::non_finite;
  if ((c.flags & kFlagReferenceRate) && !std::isfinite(c.reference_rate_nm_s)) return Reject::non_finite;
  // Written so that a NaN limit rejects too (the comparisons are all false for NaN).
  if (!(std::fabs(c.reference_nm) <= torque_limit_nm) || !(std::fabs(ff) <= torque_limit_nm) ||
      !(std::fabs(c.reference_nm + ff) <= torque_limit_nm))
    return Reject::over_limit;
  return Reject::count;
}

class ExchangeRt {
 public:
  // `segment` is the mapped, initialised state file (ExchangeSegment::get()); torque_limit_nm > 0,
  // finite (checked by the configuration).
  ExchangeRt(Segment* segment, double torque_limit_nm) noexcept
      : seg_(segment), limit_(torque_limit_nm) {}

  // Non-RT: makes `c` (or no claim: nullptr) the command side from the RT thread's next read on.
  // `c` must stay valid until seen_generation_from_any() reaches the generation of its successor.
  void publish_claim_non_rt(const Claim* c) noexcept { claim_.store(c, std::memory_order_release); }
  // Any thread: the generation of the Claim the RT thread read last (0: none yet).
  std::uint64_t seen_generation_from_any() const noexcept { return seen_gen_.load(std::memory_order_acquire); }

  CommandRead read_command_from_rt() noexcept {
    CommandRead r;
    const Claim* cl = claim_.load(std::memory_order_acquire);
    const std::uint64_t gen = cl != nullptr ? cl->generation : 0;
    if (gen != gen_) {  // another claim: its command file is decoded afresh
      gen_ = gen;
      have_last_ = false;
      seen_gen_.store(gen, std::memory_order_release);
    }
    holder_pid_ = cl != nullptr && cl->command != nullptr ? cl->pid : 0;
    if (cl == nullptr || cl->command == nullptr) {
      r.status = ReadStatus::no_client;
      return r;
    }
    const Segment& cs = *cl->command;
    const Header& h = cs.header;
    if (h.magic.load(std::memory_order_relaxed) != kMagic) return header_reject_from_rt(Reject::bad_magic);
    const std::uint32_t hv = h.version.load(std::memory_order_relaxed);
    if (hv < kMinLayoutVersion || hv > kLayoutVersion) return header_reject_from_rt(Reject::bad_version);

    const CommandBlock& b = cs.command;
    const std::uint64_t peek = b.seq.load(std::memory_order_relaxed);
    if (have_last_ && peek == last_seq_) {
      r.status = ReadStatus::unchanged;
      return r;
    }
    if (peek == 0) {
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
    c.reference_rate_nm_s = 0.0;
    if (c.flags & kFlagReferenceRate) {
      Preview p;
      std::uint64_t pseq = 0;
      const bool got = cl->preview != nullptr && c.layout_version >= 4 &&
                       (detail::seqlock_try_read(*cl->preview, p, pseq) || detail::seqlock_try_read(*cl->preview, p, pseq));
      if (got && p.client_seq == c.client_seq) {
        c.reference_rate_nm_s = p.reference_rate_nm_s;
      } else if (c.layout_version >= 4) {
        c.flags &= ~kFlagReferenceRate;  // no slope of this command: followed without preview
      }
    }
    const Reject why = validate_command(c, cl->token, limit_);
    if (why != Reject::count) return reject_from_rt(why);
    if (!(c.flags & kFlagFeedforward)) c.feedforward_nm = 0.0;
    ++accepted_;
    r.status = ReadStatus::accepted;
    r.command = c;
    return r;
  }

  // Publishes `s` with rejected[], writer_pid and torque_limit_nm filled in from this reader. Wait-free.
  void publish_state_from_rt(State s) noexcept {
    for (std::size_t i = 0; i < kRejectCount; ++i) s.rejected[i] = rejected_[i];
    s.writer_pid = holder_pid_;
    s.torque_limit_nm = limit_;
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
  std::atomic<const Claim*> claim_{nullptr};
  std::atomic<std::uint64_t> seen_gen_{0};
  std::uint64_t gen_ = 0;
  std::uint32_t holder_pid_ = 0;
  bool have_last_ = false;
  std::uint64_t last_seq_ = 0;
  std::array<std::uint64_t, kRejectCount> rejected_{};
  std::uint64_t accepted_ = 0;
};

}  // namespace hdtorque::exchange
