// Creation and mapping of the torque exchange's memory files (layout: hdtorque/exchange.h). Non-RT:
// called at start-up, on a claim over the control socket and at shutdown, never from the RT thread.
//
// Both files are memfds (memfd_create with MFD_ALLOW_SEALING | MFD_CLOEXEC): they have no name in
// any file system, so nobody can open, truncate or replace them by path; a process gets one only
// when its holder passes the descriptor (SCM_RIGHTS over the control socket).
//
// create_segment_non_rt(): the service's state file of an axis
//   1. memfd_create("hdtorque.<instance>.<axis>"), ftruncate(sizeof(Segment)), mmap(MAP_SHARED,
//      read-write), mlock (reported, not fatal);
//   2. the header is filled in and its magic published last (release), the blocks zeroed;
//   3. sealed kRequiredSeals (F_SEAL_SHRINK | F_SEAL_GROW | F_SEAL_FUTURE_WRITE | F_SEAL_SEAL) and
//      the seals read back: from here on ftruncate, fallocate(PUNCH_HOLE), madvise(MADV_REMOVE) and
//      any new writable mapping fail with EPERM for everyone, while the service's own mapping, made
//      before the seal, keeps writing. The descriptor is kept to be handed to clients.
// create_command_file_non_rt(): the client side of a claim (the C++ client does the same in
//   include/hdtorque/client.h): a memfd with the header filled in, mapped read-write, then
//   sealed alike; layout version 4 (CommandFileV4) unless told 3. Used by tests and tools; the
//   mapping stays writable.
// map_command_file_non_rt(): the service's check of a client's command file before the RT thread
//   reads it: a tmpfs file (a memfd), exactly command_file_size(version) bytes for the version of
//   its header (3: sizeof(Segment), 4: sizeof(CommandFileV4)), carrying at least
//   kRequiredSeals, a valid header for the axis; mapped read-only and locked. A file that fails any
//   check is refused with a message naming the check (the RT thread never sees it).
// ExchangeSegment unmaps on destruction and closes its descriptor.
#pragma once

#include <cstdint>
#include <string>

#include "hdtorque/exchange.h"

namespace hdtorque::exchange {

struct SegmentConfig {
  std::string instance = "default";  // [A-Za-z0-9_-], 1..31 characters
  std::string axis;                  // same rule
  std::uint64_t period_ns = 1'000'000;
  bool lock_memory = true;           // mlock the mapping (a failure is reported, see lock_message)
};

class ExchangeSegment {
 public:
  ExchangeSegment() = default;
  ExchangeSegment(const ExchangeSegment&) = delete;
  ExchangeSegment& operator=(const ExchangeSegment&) = delete;
  ExchangeSegment(ExchangeSegment&& o) noexcept;
  ExchangeSegment& operator=(ExchangeSegment&& o) noexcept;
  ~ExchangeSegment();

  Segment* get() const noexcept { return seg_; }
  // The preview block of a version-4 command file (nullptr for any other file).
  PreviewBlock* preview() const noexcept {
    return seg_ != nullptr && size_ == sizeof(CommandFileV4) ? &reinterpret_cast<CommandFileV4*>(seg_)->preview : nullptr;
  }
  std::size_t size() const noexcept { return size_; }  // bytes mapped
  bool valid() const noexcept { return seg_ != nullptr; }
  const std::string& name() const noexcept { return name_; }  // "/hdtorque.<instance>.<axis>"
  std::string path() const { return "memfd:" + name_; }      // as /proc/<pid>/fd shows it
  int fd() const noexcept { return fd_; }                     // the memfd (-1 once released)
  bool locked() const noexcept { return locked_; }
  bool writable() const noexcept { return writable_; }

 private:
  friend struct SegmentResult;
  friend struct SegmentFactory;
  Segment* seg_ = nullptr;
  std::size_t size_ = sizeof(Segment);
  std::string name_;
  int fd_ = -1;
  bool locked_ = false;
  bool writable_ = false;
};

struct SegmentResult {
  bool ok = false;
  std::string message;       // what was done, or why not ("exchange axis0: memfd_create(...): ...")
  std::string lock_message;  // mlock outcome when it failed but was not fatal; "" otherwise
  ExchangeSegment segment;
};

// The service's state file (see above). mlock failure is fatal only when the caller says so
// afterwards (segment.locked() false, lock_message says why).
SegmentResult create_segment_non_rt(const SegmentConfig& cfg);

// A client's command file for `axis`, mapped read-write and sealed (tests, tools).
SegmentResult create_command_file_non_rt(const std::string& instance, const std::string& axis,
                                         std::uint64_t period_ns = 1'000'000, std::uint32_t version = kLayoutVersion);

// The service's side of a claim: checks and maps `fd` (a client's command file) read-only. The
// descriptor is not taken over (the caller closes it).
SegmentResult map_command_file_non_rt(int fd, const std::string& axis, bool lock_memory);

// Fills in a zeroed, constructed Segment's header for `axis` and publishes its magic last (release).
// Used by both creators; tests and benchmarks use it on a Segment in ordinary memory.
// `version`: the header's layout version (its size field: command_file_size(version); the state
// file is kStateLayoutVersion).
void initialise_segment_non_rt(Segment& seg, const std::string& axis, std::uint64_t period_ns,
                               std::uint32_t version = kStateLayoutVersion);

// The seals of `fd` (F_GET_SEALS), or -1 with errno set.
int seals_of_non_rt(int fd);
// "F_SEAL_SHRINK|F_SEAL_GROW|..." for a seal mask (messages).
std::string seal_names(unsigned seals);

}  // namespace hdtorque::exchange
