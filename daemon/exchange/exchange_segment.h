// Creation and opening of a torque-exchange segment (layout: exchange_layout.h). Non-RT: called at
// start-up and shutdown, never from the RT thread.
//
// create_segment_non_rt(): for /dev/shm/hdtorque.<instance>.<axis>
//   1. an existing segment of that name is unlinked when it is ours (same owner uid, our magic)
//      and its creator pid is gone; a live creator (another hdtorqued serving this axis) refuses;
//   2. shm_open(O_CREAT | O_EXCL | O_RDWR), ftruncate(sizeof(Segment)), fchown(-1, group),
//      fchmod(mode) (explicit, so the umask does not decide), mmap(MAP_SHARED), mlock;
//   3. the header is filled in and its magic published last (release), the blocks zeroed.
// Every syscall is checked; a failure names the step, the path, the errno text and a hint, and
// nothing is left behind (the half-created segment is unlinked).
// open_segment_non_rt(): the other side (tools, tests): shm_open(O_RDWR), fstat size, mmap, header
// check (magic, version, size, axis name).
// ExchangeSegment unmaps on destruction; the creator also unlinks (or earlier: unlink_non_rt()).
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <string>

#include "daemon/exchange/exchange_layout.h"

namespace hdtorque::exchange {

struct SegmentConfig {
  std::string instance = "default";  // [A-Za-z0-9_-], 1..31 characters
  std::string axis;                  // same rule
  std::string group = "hdtorque";    // group owning the segment; "" = keep the creator's group
  mode_t mode = 0660;                // permission bits (no setuid/setgid/sticky)
  std::uint64_t period_ns = 1'000'000;
  bool lock_memory = true;           // mlock the mapping (a failure is reported, see lock_message)
};

struct SegmentResult;
SegmentResult create_segment_non_rt(const SegmentConfig& cfg);
SegmentResult open_segment_non_rt(const std::string& instance, const std::string& axis);

class ExchangeSegment {
 public:
  ExchangeSegment() = default;
  ExchangeSegment(const ExchangeSegment&) = delete;
  ExchangeSegment& operator=(const ExchangeSegment&) = delete;
  ExchangeSegment(ExchangeSegment&& o) noexcept;
  ExchangeSegment& operator=(ExchangeSegment&& o) noexcept;
  ~ExchangeSegment();

  Segment* get() const noexcept { return seg_; }
  bool valid() const noexcept { return seg_ != nullptr; }
  const std::string& name() const noexcept { return name_; }  // "/hdtorque.<instance>.<axis>"
  std::string path() const { return "/dev/shm" + name_; }
  bool locked() const noexcept { return locked_; }
  // Unlinks the name now (creator only; idempotent). The mapping stays valid until destruction.
  bool unlink_non_rt(std::string* message = nullptr);

 private:
  friend SegmentResult create_segment_non_rt(const SegmentConfig& cfg);
  friend SegmentResult open_segment_non_rt(const std::string& instance, const std::string& axis);
  Segment* seg_ = nullptr;
  std::string name_;
  bool owner_ = false;
  bool linked_ = false;
  bool locked_ = false;
};

struct SegmentResult {
  bool ok = false;
  std::string message;  // what was done, or why not ("exchange axis0: fchown(/dev/shm/..., group hdtorque): ...")
  std::string lock_message;  // mlock outcome when it failed but was not fatal; "" otherwise
  ExchangeSegment segment;
};

// Creator side (the service). mlock failure is fatal only when the caller says so afterwards
// (segment.locked() false, lock_message says why).
SegmentResult create_segment_non_rt(const SegmentConfig& cfg);

// Fills in a zeroed, constructed Segment's header for `axis` and publishes its magic last (release).
// Used by create_segment_non_rt(); tests and benchmarks use it on a Segment in ordinary memory.
void initialise_segment_non_rt(Segment& seg, const std::string& axis, std::uint64_t period_ns);

// Opener side (tools, tests; clients use clients/cpp/hdtorque_client.h).
SegmentResult open_segment_non_rt(const std::string& instance, const std::string& axis);

}  // namespace hdtorque::exchange
