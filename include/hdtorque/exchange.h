// <hdtorque/exchange.h> — the shared-memory torque exchange: the one definition of the segment
// layout, a public header (installed as <prefix>/include/hdtorque/exchange.h, CMake target
// hdtorque::exchange), used by hdtorqued's RT side (daemon/exchange/exchange_rt.h), the segment
// set-up (daemon/exchange/exchange_segment.h) and the C++ client (<hdtorque/client.h>). The Python
// client (clients/python/hdtorque_client.py) describes the same bytes in one table; tests/exchange
// checks it against the offsetof()/sizeof values of this file.
//
// Self-contained on purpose: C++17, standard library only, no project headers.
//
// Two sealed memory files (memfd) per claimed axis, both of the one layout `Segment`:
//   the state file    created by the service at start-up; the service writes the header and, from
//                     the RT thread, the StateBlock; sealed against shrinking, growing, new writable
//                     mappings and hole punching before any client sees it; handed to clients over
//                     the control socket (SCM_RIGHTS), which map it read-only;
//   a command file    created by the client that claims the axis; the client writes the header and
//                     the CommandBlock through its own writable mapping, seals the file the same way
//                     and passes it with its claim; the service checks the seals and maps it
//                     read-only. Its StateBlock is unused.
//   offset   0  Header        written once by the creator before `magic` is published (release)
//   offset  64  CommandBlock  written by the client holding the claim (token)
//   offset 128  StateBlock    written by the RT thread once per cycle
//   offset 448  PreviewBlock  command files of layout version 4 only (CommandFileV4, 512 bytes):
//                             the slope of the client's reference, for the reference preview
// Each block starts on its own 64-byte cache line, so the two writer sides never share a line.
//
// Versions: the state file has the version-3 layout (kStateLayoutVersion, 448 bytes), unchanged, so
// that clients of version 3 and 4 map it alike. A command file is version 3 (448 bytes: no preview)
// or version 4 (CommandFileV4, 512 bytes; header version and size, and CommandBlock::layout_version,
// say which). The service serves both (a version-3 client's reference is followed without preview).
// Version 4 adds the PreviewBlock and kFlagReferenceRate: the client writes the preview block first
// (its client_seq equal to the command's), then the command; the service uses the slope only with
// the command of the same client_seq and otherwise follows that command without preview.
//
// Protection: each block is a seqlock. The writer makes `seq` odd, stores the payload words, makes
// `seq` even again (+2 per write); a reader loads `seq`, the payload, `seq` again, and accepts the
// copy only when both loads saw the same even value. Neither side ever waits for the other and the
// reader never writes to the block (so the RT side reads commands without trusting the client and
// clients read state without being able to disturb the RT side). Every shared word is a lock-free
// std::atomic (static_asserts below); payload stores are release and payload loads acquire, which
// orders them against the `seq` words without standalone fences (on x86-64 both are plain MOVs).
// See docs/architecture.md, "Torque exchange in shared memory", for the defence of this choice.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

namespace hdtorque::exchange {

inline constexpr std::uint64_t kMagic = 0x31484358'51544448ull;  // bytes "HDTQXCH1" (little-endian)
inline constexpr std::uint32_t kLayoutVersion = 4;       // the newest layout (what this file's clients write)
inline constexpr std::uint32_t kMinLayoutVersion = 3;    // the oldest command layout the service serves
inline constexpr std::uint32_t kStateLayoutVersion = 3;  // the state file's layout (unchanged in 4)
inline constexpr std::size_t kCacheLine = 64;
inline constexpr std::size_t kMaxHarmonics = 8;  // AFC harmonics reported in the state block
inline constexpr std::size_t kAxisNameBytes = 32;  // including the terminating NUL

// The seals both memory files carry before the other side maps them (values of F_SEAL_* in
// <fcntl.h>): no shrinking (a read beyond the end would be SIGBUS), no growing, no new writable
// mapping and no hole punching (fallocate PUNCH_HOLE, madvise MADV_REMOVE: EPERM), no seal change.
// Existing writable mappings keep writing (F_SEAL_FUTURE_WRITE, Linux 5.1).
inline constexpr unsigned kSealSeal = 0x0001, kSealShrink = 0x0002, kSealGrow = 0x0004,
                          kSealWrite = 0x0008, kSealFutureWrite = 0x0010;
inline constexpr unsigned kRequiredSeals = kSealSeal | kSealShrink | kSealGrow | kSealFutureWrite;

// CommandBlock::flags bits.
inline constexpr std::uint32_t kFlagAfcOn = 1u << 0;        // client requests AFC on
inline constexpr std::uint32_t kFlagFeedforward = 1u << 1;  // feedforward_nm is meant (else ignored as 0)
// Version 4: the PreviewBlock of the same client_seq carries the reference's slope.
inline constexpr std::uint32_t kFlagReferenceRate = 1u << 2;
inline constexpr std::uint32_t kKnownFlagsV3 = kFlagAfcOn | kFlagFeedforward;
inline constexpr std::uint32_t kKnownFlags = kKnownFlagsV3 | kFlagReferenceRate;

// Which reference the axis is following (StateBlock::source).
enum class Source : std::uint32_t {
  configured = 0,  // the axis's configured reference generator (safe reference "configured")
  external = 1,    // the client's streamed reference
  held = 2,        // the client's last reference, held: no fresh command for hold_cycles
  fallback = 3,    // the safe reference zero torque (ramped to from the last value)
};

// Why a command block was rejected (index into StateBlock::rejected).
enum class Reject : std::uint32_t {
  torn = 0,         // seq odd or changed during the copy, twice in one cycle
  bad_magic = 1,    // header magic overwritten
  bad_version = 2,  // header or command layout_version outside kMinLayoutVersion..kLayoutVersion
  non_finite = 3,   // NaN or infinity in reference_nm, feedforward_nm or the reference rate
  over_limit = 4,   // |reference|, |feedforward| or |reference + feedforward| above the torque limit
  not_owner = 5,    // token is not the token of the claim
  bad_flags = 6,    // unknown flag bits set
  count = 7,
};
inline constexpr std::size_t kRejectCount = static_cast<std::size_t>(Reject::count);

inline const char* reject_name(Reject r) noexcept {
  switch (r) {
    case Reject::torn: return "torn";
    case Reject::bad_magic: return "bad_magic";
    case Reject::bad_version: return "bad_version";
    case Reject::non_finite: return "non_finite";
    case Reject::over_limit: return "over_limit";
    case Reject::not_owner: return "not_owner";
    case Reject::bad_flags: return "bad_flags";
    case Reject::count: break;
  }
  return "unknown";
}

inline const char* source_name(Source s) noexcept {
  switch (s) {
    case Source::configured: return "configured";
    case Source::external: return "external";
    case Source::held: return "held";
    case Source::fallback: return "fallback";
  }
  return "unknown";
}

// ---- the shared blocks ----------------------------------------------------------------------------

struct alignas(kCacheLine) Header {
  std::atomic<std::uint64_t> magic;    // kMagic, stored last (release) by the creator
  std::atomic<std::uint32_t> version;  // kLayoutVersion
  std::uint32_t size;                  // sizeof(Segment)
  std::uint64_t period_ns;             // the bus period T
  std::uint32_t creator_pid;           // hdtorqued's pid
  std::uint32_t reserved0;
  char axis_name[kAxisNameBytes];      // NUL-terminated
};

struct alignas(kCacheLine) CommandBlock {
  std::atomic<std::uint64_t> seq;             // seqlock word: odd while a write is in progress
  std::atomic<std::uint32_t> reserved1;       // 0
  std::atomic<std::uint32_t> layout_version;  // the client's kLayoutVersion
  std::atomic<double> reference_nm;           // torque reference r
  std::atomic<double> feedforward_nm;         // optional feedforward (kFlagFeedforward)
  std::atomic<std::uint32_t> flags;           // kFlag*
  std::atomic<std::uint32_t> client_pid;      // writer's pid (informational)
  std::atomic<std::uint64_t> client_seq;      // the client's own counter, +1 per command (restart: 0)
  std::atomic<std::uint64_t> client_time_ns;  // CLOCK_MONOTONIC at the write
  std::atomic<std::uint64_t> token;           // the claim's token (from the service); must match
};

struct alignas(kCacheLine) StateBlock {
  std::atomic<std::uint64_t> seq;                // seqlock word
  std::atomic<std::uint64_t> cycle;              // RT cycle number k (the word clients poll)
  std::atomic<std::uint64_t> sync_time_ns;       // CLOCK_MONOTONIC of SYNC k
  std::atomic<double> sensor_torque_nm;          // y_k
  std::atomic<double> motor_position_rad;        // θ (estimator)
  std::atomic<double> motor_speed_rad_s;         // ω (estimator)
  std::atomic<double> applied_torque_nm;         // u_k sent to the drive
  std::atomic<double> u_ff_nm;                   // AFC feedforward part of u_k
  std::atomic<double> reference_nm;              // the reference in use (after the freshness policy)
  std::atomic<double> afc_amplitude_nm[kMaxHarmonics];   // per AFC harmonic, |a|
  std::atomic<std::uint32_t> afc_harmonic[kMaxHarmonics];  // harmonic orders (0 = unused slot)
  std::atomic<std::uint32_t> afc_count;          // used slots
  std::atomic<std::uint32_t> statusword;         // CiA 402 0x6041
  std::atomic<std::uint32_t> fault_flags;        // the daemon's fault bits
  std::atomic<std::uint32_t> source;             // Source
  std::atomic<std::uint32_t> writer_pid;         // pid holding the claim (0 = none)
  std::atomic<std::uint32_t> afc_on;             // AFC in use (0/1)
  std::atomic<std::uint64_t> rejected[kRejectCount];  // rejected commands by Reject
  std::atomic<std::uint64_t> stale_switches;     // switches external -> held and held -> safe reference
  std::atomic<std::uint64_t> resume_switches;    // switches back to external
  std::atomic<std::uint64_t> client_seq_seen;    // client_seq of the last accepted command
  std::atomic<double> torque_limit_nm;           // the axis' torque limit: commands beyond it are over_limit
};

struct Segment {
  Header header;
  CommandBlock command;
  StateBlock state;
};

// Version 4: the client's reference slope dr/dt, for the service's reference preview (the IMC then
// follows r + (dr/dt) n T, n the axis' preview in cycles). Its own seqlock; client_seq ties it to
// the command it belongs to.
struct alignas(kCacheLine) PreviewBlock {
  std::atomic<std::uint64_t> seq;                  // seqlock word
  std::atomic<std::uint64_t> client_seq;           // = CommandBlock::client_seq of its command
  std::atomic<double> reference_rate_nm_s;         // dr/dt [Nm/s]
};

// A command file of layout version 4: the version-3 layout followed by the preview block.
struct CommandFileV4 {
  Segment segment;
  PreviewBlock preview;
};

// The size of a command file of layout version v (0: not a served version).
constexpr std::size_t command_file_size(std::uint32_t v) noexcept {
  return v == 3 ? sizeof(Segment) : v == 4 ? sizeof(CommandFileV4) : 0;
}

// ---- checks: the layout is what the Python table and other-language clients rely on -------------

static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "shared words must be lock-free (address-free)");
static_assert(std::atomic<std::uint32_t>::is_always_lock_free, "shared words must be lock-free (address-free)");
static_assert(std::atomic<double>::is_always_lock_free, "shared words must be lock-free (address-free)");
static_assert(sizeof(std::atomic<std::uint64_t>) == 8 && sizeof(std::atomic<double>) == 8 &&
              sizeof(std::atomic<std::uint32_t>) == 4, "atomics must have the size of their value");
static_assert(std::is_standard_layout_v<Header> && std::is_standard_layout_v<CommandBlock> &&
              std::is_standard_layout_v<StateBlock> && std::is_standard_layout_v<Segment>,
              "offsetof() and other languages need standard layout");
static_assert(sizeof(Header) == 64 && offsetof(Header, axis_name) == 32);
static_assert(sizeof(CommandBlock) == 64);
static_assert(offsetof(CommandBlock, reference_nm) == 16 && offsetof(CommandBlock, client_time_ns) == 48 &&
              offsetof(CommandBlock, token) == 56);
static_assert(offsetof(StateBlock, afc_amplitude_nm) == 72 && offsetof(StateBlock, afc_harmonic) == 136);
static_assert(offsetof(StateBlock, rejected) == 192 && offsetof(StateBlock, client_seq_seen) == 264 &&
              offsetof(StateBlock, torque_limit_nm) == 272);
static_assert(sizeof(StateBlock) == 320);
static_assert(offsetof(Segment, command) == 64 && offsetof(Segment, state) == 128);
static_assert(sizeof(Segment) == 448);
static_assert(std::is_standard_layout_v<PreviewBlock> && std::is_standard_layout_v<CommandFileV4>);
static_assert(sizeof(PreviewBlock) == 64 && offsetof(PreviewBlock, reference_rate_nm_s) == 16);
static_assert(offsetof(CommandFileV4, preview) == 448 && sizeof(CommandFileV4) == 512);

// ---- values (trivially copyable copies of the payloads) -------------------------------------------

struct Command {
  double reference_nm = 0.0;
  double feedforward_nm = 0.0;
  std::uint32_t flags = 0;
  std::uint32_t client_pid = 0;
  std::uint64_t client_seq = 0;
  std::uint64_t client_time_ns = 0;
  std::uint32_t layout_version = kLayoutVersion;
  std::uint64_t token = 0;
  // Not a CommandBlock word: from the PreviewBlock of the same client_seq (version 4,
  // kFlagReferenceRate); the reader clears the flag when there is none.
  double reference_rate_nm_s = 0.0;
};

struct Preview {
  std::uint64_t client_seq = 0;
  double reference_rate_nm_s = 0.0;
};

struct State {
  std::uint64_t cycle = 0;
  std::uint64_t sync_time_ns = 0;
  double sensor_torque_nm = 0.0;
  double motor_position_rad = 0.0;
  double motor_speed_rad_s = 0.0;
  double applied_torque_nm = 0.0;
  double u_ff_nm = 0.0;
  double reference_nm = 0.0;
  double afc_amplitude_nm[kMaxHarmonics] = {};
  std::uint32_t afc_harmonic[kMaxHarmonics] = {};
  std::uint32_t afc_count = 0;
  std::uint32_t statusword = 0;
  std::uint32_t fault_flags = 0;
  std::uint32_t source = 0;
  std::uint32_t writer_pid = 0;
  std::uint32_t afc_on = 0;
  std::uint64_t rejected[kRejectCount] = {};
  std::uint64_t stale_switches = 0;
  std::uint64_t resume_switches = 0;
  std::uint64_t client_seq_seen = 0;
  double torque_limit_nm = 0.0;
};

static_assert(std::is_trivially_copyable_v<Command> && std::is_trivially_copyable_v<State> &&
              std::is_trivially_copyable_v<Preview>);

// ---- seqlock writer and reader halves (wait-free, no syscall, no allocation) ---------------------

namespace detail {
// Starts a write: seq becomes odd. A seq left odd by a writer that died mid-write is reused as is,
// so the next write completes it to an even value.
inline std::uint64_t begin_write(std::atomic<std::uint64_t>& seq) noexcept {
  const std::uint64_t odd = seq.load(std::memory_order_relaxed) | 1u;
  seq.store(odd, std::memory_order_relaxed);
  return odd;
}
inline void end_write(std::atomic<std::uint64_t>& seq, std::uint64_t odd) noexcept {
  seq.store(odd + 1, std::memory_order_release);
}
constexpr auto kStore = std::memory_order_release;  // orders the odd seq before each payload word
constexpr auto kLoad = std::memory_order_acquire;   // orders each payload word before the second seq load

// Payload<Block>::visit(block, value, f) calls f(shared word, value field) for every payload word of
// the block, in layout order; `seq` (and the command block's reserved word) are not payload.
template <class Block>
struct Payload;

template <>
struct Payload<CommandBlock> {
  template <class B, class V, class F>
  static void visit(B& b, V& v, F&& f) noexcept {
    f(b.layout_version, v.layout_version);
    f(b.reference_nm, v.reference_nm);
    f(b.feedforward_nm, v.feedforward_nm);
    f(b.flags, v.flags);
    f(b.client_pid, v.client_pid);
    f(b.client_seq, v.client_seq);
    f(b.client_time_ns, v.client_time_ns);
    f(b.token, v.token);
  }
};

template <>
struct Payload<StateBlock> {
  template <class B, class V, class F>
  static void visit(B& b, V& v, F&& f) noexcept {
    f(b.cycle, v.cycle);
    f(b.sync_time_ns, v.sync_time_ns);
    f(b.sensor_torque_nm, v.sensor_torque_nm);
    f(b.motor_position_rad, v.motor_position_rad);
    f(b.motor_speed_rad_s, v.motor_speed_rad_s);
    f(b.applied_torque_nm, v.applied_torque_nm);
    f(b.u_ff_nm, v.u_ff_nm);
    f(b.reference_nm, v.reference_nm);
    for (std::size_t i = 0; i < kMaxHarmonics; ++i) {
      f(b.afc_amplitude_nm[i], v.afc_amplitude_nm[i]);
      f(b.afc_harmonic[i], v.afc_harmonic[i]);
    }
    f(b.afc_count, v.afc_count);
    f(b.statusword, v.statusword);
    f(b.fault_flags, v.fault_flags);
    f(b.source, v.source);
    f(b.writer_pid, v.writer_pid);
    f(b.afc_on, v.afc_on);
    for (std::size_t i = 0; i < kRejectCount; ++i) f(b.rejected[i], v.rejected[i]);
    f(b.stale_switches, v.stale_switches);
    f(b.resume_switches, v.resume_switches);
    f(b.client_seq_seen, v.client_seq_seen);
    f(b.torque_limit_nm, v.torque_limit_nm);
  }
};

template <>
struct Payload<PreviewBlock> {
  template <class B, class V, class F>
  static void visit(B& b, V& v, F&& f) noexcept {
    f(b.client_seq, v.client_seq);
    f(b.reference_rate_nm_s, v.reference_rate_nm_s);
  }
};

// The writer half: seq odd (relaxed), every payload word (release), seq even (release).
template <class Block, class Value>
inline void seqlock_write(Block& b, const Value& v) noexcept {
  const std::uint64_t odd = begin_write(b.seq);
  Payload<Block>::visit(b, v, [](auto& word, const auto& value) noexcept { word.store(value, kStore); });
  end_write(b.seq, odd);
}

// The reader half: seq (acquire), every payload word (acquire), seq again (relaxed); true when both
// seq loads saw the same even value. `seq_out` gets the first seq value seen.
template <class Block, class Value>
inline bool seqlock_try_read(const Block& b, Value& out, std::uint64_t& seq_out) noexcept {
  const std::uint64_t s0 = b.seq.load(std::memory_order_acquire);
  seq_out = s0;
  if (s0 & 1u) return false;
  Payload<Block>::visit(b, out, [](const auto& word, auto& value) noexcept { value = word.load(kLoad); });
  return b.seq.load(std::memory_order_relaxed) == s0;
}
}  // namespace detail

// Writer of the command block (the client holding the claim).
inline void write_command(CommandBlock& b, const Command& c) noexcept { detail::seqlock_write(b, c); }

// Runs on the RT thread (read_command_from_rt). One read attempt of the command block: true when `out` is a whole, consistent copy; `seq_out`
// gets the seq value the copy belongs to (or the odd/changing value seen).
inline bool try_read_command(const CommandBlock& b, Command& out, std::uint64_t& seq_out) noexcept {
  return detail::seqlock_try_read(b, out, seq_out);
}

// Writer of the preview block (version 4): before the command of the same client_seq.
inline void write_preview(PreviewBlock& b, const Preview& p) noexcept { detail::seqlock_write(b, p); }

// Runs on the RT thread (read_command_from_rt). One read attempt of the preview block.
inline bool try_read_preview(const PreviewBlock& b, Preview& out) noexcept {
  std::uint64_t seq = 0;
  return detail::seqlock_try_read(b, out, seq);
}

// Runs on the RT thread (publish_state_from_rt): the writer of the state block.
inline void write_state(StateBlock& b, const State& s) noexcept { detail::seqlock_write(b, s); }

// One read attempt of the state block (clients): true when `out` is a whole copy of one publication.
inline bool try_read_state(const StateBlock& b, State& out) noexcept {
  std::uint64_t seq = 0;
  return detail::seqlock_try_read(b, out, seq);
}

// ---- names and header checks (non-RT) ------------------------------------------------------------

// Instance and axis names: 1..31 characters of [A-Za-z0-9_-].
inline bool valid_name(const std::string& s) noexcept {
  if (s.empty() || s.size() >= kAxisNameBytes) return false;
  for (const char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

// The memfd name "/hdtorque.<instance>.<axis>" of an axis' state file (shown as
// "/memfd:/hdtorque.<instance>.<axis>" in /proc/<pid>/fd), or "" when a name is not valid_name().
inline std::string segment_name(const std::string& instance, const std::string& axis) {
  if (!valid_name(instance) || !valid_name(axis)) return {};
  return "/hdtorque." + instance + "." + axis;
}

// nullptr when the header is a published, matching one; otherwise what is wrong with it. The state
// file (clients' check): version kStateLayoutVersion, sizeof(Segment). A command file (the
// service's check, command_file = true): a version in kMinLayoutVersion..kLayoutVersion and the
// size of that version's layout.
inline const char* check_header(const Header& h, const std::string& axis, bool command_file = false) noexcept {
  if (h.magic.load(std::memory_order_acquire) != kMagic) return "wrong magic (not an hdtorque exchange segment, or not yet initialised)";
  const std::uint32_t v = h.version.load(std::memory_order_relaxed);
  if (command_file ? (v < kMinLayoutVersion || v > kLayoutVersion) : v != kStateLayoutVersion)
    return "layout version differs from this program's";
  if (h.size != (command_file ? command_file_size(v) : sizeof(Segment)))
    return "segment size field differs from this program's layout";
  if (h.axis_name[kAxisNameBytes - 1] != '\0' || std::strncmp(h.axis_name, axis.c_str(), kAxisNameBytes) != 0)
    return "axis name in the header differs";
  return nullptr;
}

}  // namespace hdtorque::exchange
