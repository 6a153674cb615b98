// Fuzz target exchange_command: the RT-side decoder of the shared-memory command block
// (daemon/exchange/exchange_rt.h: ExchangeRt::read_command_from_rt, validate_command), fed blocks
// a client process — buggy, hostile or killed mid-write — could leave in the segment.
//
// Input: byte 0 picks the torque limit (0.5, 10, 1000 Nm or DBL_MAX); then one record per cycle:
//   op byte: bit 0 write a command this cycle; bit 1 leave it mid-write (seq odd, as a writer killed
//   between its stores); bit 2 header magic overwritten this cycle; bit 3 header version
//   overwritten; bit 4 no claim (released); bit 5 the command's token is not the claim's;
//   with bit 0: 8 bytes reference bits, 8 bytes feedforward bits, 4 bytes flags, 4 bytes
//   layout_version XOR kLayoutVersion, 4 bytes client_seq.
// Properties besides "no crash, no UB":
//   - an accepted command is finite, within the limit (|r|, |ff|, |r + ff|), carries only known
//     flags, the claim holder's pid and this layout version, and is bit for bit the last whole write,
//     taken at most once (again only after a cycle with a broken header);
//   - a whole write with a valid header and claim is accepted exactly when validate_command() says so;
//   - a rejection raises exactly its own counter by one, anything else raises none;
//   - a broken header always rejects (bad_magic / bad_version).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>

#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"
#include "tests/fuzz/fuzz_input.h"

namespace ex = hdtorque::exchange;

namespace {

double bits_to_double(std::uint64_t b) {
  double d;
  std::memcpy(&d, &b, sizeof d);
  return d;
}
std::uint64_t double_bits(double d) {
  std::uint64_t b;
  std::memcpy(&b, &d, sizeof b);
  return b;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  static constexpr double kLimits[] = {0.5, 10.0, 1000.0, std::numeric_limits<double>::max()};
  const double limit = kLimits[in.u8() & 3u];
  constexpr std::uint32_t kOwner = 1000;
  constexpr std::uint64_t kToken = 0xfeedface12345678ull;

  auto seg = std::make_unique<ex::Segment>();
  ex::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
  ex::ExchangeRt rt(seg.get(), limit);
  const ex::Claim owned{seg.get(), kToken, kOwner, 1};
  const ex::Claim released{nullptr, 0, 0, 2};
  bool was_owned = false;
  std::uint64_t before[ex::kRejectCount] = {};
  ex::Command last_whole{};
  bool have_whole = false;
  bool pending = false;  // a whole write the decoder has not yet taken (or must take again)

  for (int cycle = 0; cycle < 256 && !in.empty(); ++cycle) {
    const std::uint8_t op = in.u8();
    const bool write = (op & 1u) != 0, mid_write = (op & 2u) != 0;
    const bool bad_magic = (op & 4u) != 0, bad_version = (op & 8u) != 0;
    const bool no_owner = (op & 16u) != 0, foreign_pid = (op & 32u) != 0;
    seg->header.magic.store(bad_magic ? ex::kMagic ^ 1u : ex::kMagic);
    seg->header.version.store(bad_version ? ex::kLayoutVersion + 1 : ex::kLayoutVersion);
    rt.publish_claim_non_rt(no_owner ? &released : &owned);
    if (!no_owner && !was_owned) pending = have_whole;  // another claim: its block is decoded afresh
    was_owned = !no_owner;

    ex::Command c;
    if (write) {
      c.reference_nm = bits_to_double(static_cast<std::uint64_t>(in.u32()) | (static_cast<std::uint64_t>(in.u32()) << 32));
      c.feedforward_nm = bits_to_double(static_cast<std::uint64_t>(in.u32()) | (static_cast<std::uint64_t>(in.u32()) << 32));
      c.flags = in.u32();
      c.layout_version = in.u32() ^ ex::kLayoutVersion;
      c.client_seq = in.u32();
      c.client_pid = kOwner;
      c.token = foreign_pid ? kToken ^ 1u : kToken;
      ex::write_command(seg->command, c);
      if (mid_write) {
        seg->command.seq.fetch_add(1);  // odd: a writer killed between its two seq stores
        have_whole = false;
        pending = false;
      } else {
        last_whole = c;
        have_whole = true;
        pending = true;
      }
    }

    const ex::CommandRead r = rt.read_command_from_rt();
    if (no_owner) FUZZ_CHECK(r.status == ex::ReadStatus::no_client);
    if ((bad_magic || bad_version) && !no_owner) {
      FUZZ_CHECK(r.status == ex::ReadStatus::rejected);
      FUZZ_CHECK(r.reason == (bad_magic ? ex::Reject::bad_magic : ex::Reject::bad_version));
    }
    if (r.status == ex::ReadStatus::accepted) {
      const ex::Command& a = r.command;
      FUZZ_CHECK(have_whole && pending);
      FUZZ_CHECK(std::isfinite(a.reference_nm) && std::isfinite(a.feedforward_nm));
      FUZZ_CHECK(std::fabs(a.reference_nm) <= limit && std::fabs(a.feedforward_nm) <= limit &&
                 std::fabs(a.reference_nm + a.feedforward_nm) <= limit);
      FUZZ_CHECK((a.flags & ~ex::kKnownFlags) == 0);
      FUZZ_CHECK(a.token == kToken && !no_owner);
      FUZZ_CHECK(a.layout_version >= ex::kMinLayoutVersion && a.layout_version <= ex::kLayoutVersion);
      FUZZ_CHECK(double_bits(a.reference_nm) == double_bits(last_whole.reference_nm));
      FUZZ_CHECK(a.client_seq == last_whole.client_seq);
    }
    if (write && !mid_write && !bad_magic && !bad_version && !no_owner) {
      const bool valid = ex::validate_command(c, kToken, limit) == ex::Reject::count;
      FUZZ_CHECK(valid == (r.status == ex::ReadStatus::accepted));
      if (!valid) FUZZ_CHECK(r.reason == ex::validate_command(c, kToken, limit));
    }
    if (no_owner) {
      // nothing read
    } else if (bad_magic || bad_version) {
      pending = have_whole;  // decoded again once the header is whole
    } else if (r.status == ex::ReadStatus::accepted || r.status == ex::ReadStatus::rejected) {
      pending = false;
    }
    for (std::size_t i = 0; i < ex::kRejectCount; ++i) {
      const auto why = static_cast<ex::Reject>(i);
      const std::uint64_t want = before[i] + ((r.status == ex::ReadStatus::rejected && r.reason == why) ? 1u : 0u);
      FUZZ_CHECK(rt.rejected(why) == want);
      before[i] = rt.rejected(why);
    }
  }
  return 0;
}
