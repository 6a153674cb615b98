// Creation and mapping of the torque exchange's memory files (see exchange_segment.h).
#include "daemon/exchange/exchange_segment.h"

#include <fcntl.h>
#include <linux/magic.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/vfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <new>
#include <utility>

#ifndef F_SEAL_FUTURE_WRITE
#define F_SEAL_FUTURE_WRITE 0x0010
#endif

namespace hdtorque::exchange {

static_assert(F_SEAL_SEAL == kSealSeal && F_SEAL_SHRINK == kSealShrink && F_SEAL_GROW == kSealGrow &&
              F_SEAL_WRITE == kSealWrite && F_SEAL_FUTURE_WRITE == kSealFutureWrite);

struct SegmentFactory {
  static void adopt(ExchangeSegment& s, void* p, std::string name, int fd, bool writable,
                    std::size_t size = sizeof(Segment)) {
    s.seg_ = static_cast<Segment*>(p);
    s.size_ = size;
    s.name_ = std::move(name);
    s.fd_ = fd;
    s.writable_ = writable;
  }
  static void set_locked(ExchangeSegment& s) { s.locked_ = true; }
};

namespace {

std::string errno_text(int e) { return std::string(std::strerror(e)); }

void close_keep_errno(int fd) {
  const int e = errno;
  ::close(fd);
  errno = e;
}

// memfd + size + read-write mapping + header; sealed. false with `msg` on failure (nothing left).
bool make_file(const std::string& name, const std::string& axis, std::uint64_t period_ns, bool lock_memory,
               SegmentResult& r, const std::string& ctx, std::uint32_t version = kStateLayoutVersion) {
  const std::size_t bytes = command_file_size(version);  // the state file: version 3, sizeof(Segment)
  const int fd = ::memfd_create(name.c_str() + 1, MFD_CLOEXEC | MFD_ALLOW_SEALING);
  if (fd < 0) {
    r.message = ctx + "memfd_create(" + name + "): " + errno_text(errno);
    return false;
  }
  auto fail = [&](const std::string& what) {
    r.message = ctx + what + ": " + errno_text(errno);
    close_keep_errno(fd);
    return false;
  };
  if (::ftruncate(fd, static_cast<off_t>(bytes)) != 0)
    return fail("ftruncate(memfd:" + name + ", " + std::to_string(bytes) + ")");
  void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (p == MAP_FAILED) return fail("mmap(memfd:" + name + ")");
  ExchangeSegment& s = r.segment;
  SegmentFactory::adopt(s, p, name, fd, true, bytes);
  if (lock_memory) {
    if (::mlock(p, bytes) == 0) {
      SegmentFactory::set_locked(s);
    } else {
      r.lock_message = ctx + "mlock(memfd:" + name + "): " + errno_text(errno) +
                       " (raise RLIMIT_MEMLOCK or grant CAP_IPC_LOCK)";
    }
  }
  // The fresh mapping is zero-filled, i.e. every atomic word already holds 0; construct the objects
  // in place and publish the header.
  if (bytes == sizeof(CommandFileV4)) new (p) CommandFileV4{};
  else new (p) Segment{};
  initialise_segment_non_rt(*static_cast<Segment*>(p), axis, period_ns, version);
  if (::fcntl(fd, F_ADD_SEALS, static_cast<int>(kRequiredSeals)) != 0) {
    r.message = ctx + "fcntl(memfd:" + name + ", F_ADD_SEALS, " + seal_names(kRequiredSeals) + "): " +
                errno_text(errno) + (errno == EINVAL ? " (F_SEAL_FUTURE_WRITE needs Linux 5.1 or later)" : "");
    r.segment = ExchangeSegment{};
    return false;
  }
  const int got = seals_of_non_rt(fd);
  if (got < 0 || (static_cast<unsigned>(got) & kRequiredSeals) != kRequiredSeals) {
    r.message = ctx + "memfd:" + name + " carries seals " + seal_names(got < 0 ? 0u : static_cast<unsigned>(got)) +
                " after F_ADD_SEALS, needs " + seal_names(kRequiredSeals);
    r.segment = ExchangeSegment{};
    return false;
  }
  return true;
}

}  // namespace

ExchangeSegment::ExchangeSegment(ExchangeSegment&& o) noexcept
    : seg_(std::exchange(o.seg_, nullptr)), size_(o.size_), name_(std::move(o.name_)), fd_(std::exchange(o.fd_, -1)),
      locked_(std::exchange(o.locked_, false)), writable_(std::exchange(o.writable_, false)) {}

ExchangeSegment& ExchangeSegment::operator=(ExchangeSegment&& o) noexcept {
  if (this != &o) {
    this->~ExchangeSegment();
    new (this) ExchangeSegment(std::move(o));
  }
  return *this;
}

ExchangeSegment::~ExchangeSegment() {
  if (seg_ != nullptr) {
    if (locked_) ::munlock(seg_, size_);
    ::munmap(seg_, size_);
  }
  if (fd_ >= 0) ::close(fd_);
  seg_ = nullptr;
  fd_ = -1;
}

void initialise_segment_non_rt(Segment& seg, const std::string& axis, std::uint64_t period_ns,
                               std::uint32_t version) {
  seg.header.version.store(version, std::memory_order_relaxed);
  seg.header.size = static_cast<std::uint32_t>(command_file_size(version));
  seg.header.period_ns = period_ns;
  seg.header.creator_pid = static_cast<std::uint32_t>(::getpid());
  std::memset(seg.header.axis_name, 0, kAxisNameBytes);
  std::memcpy(seg.header.axis_name, axis.data(), std::min(axis.size(), kAxisNameBytes - 1));
  seg.header.magic.store(kMagic, std::memory_order_release);
}

int seals_of_non_rt(int fd) { return ::fcntl(fd, F_GET_SEALS); }

std::string seal_names(unsigned seals) {
  static const std::pair<unsigned, const char*> names[] = {
      {kSealSeal, "F_SEAL_SEAL"},   {kSealShrink, "F_SEAL_SHRINK"}, {kSealGrow, "F_SEAL_GROW"},
      {kSealWrite, "F_SEAL_WRITE"}, {kSealFutureWrite, "F_SEAL_FUTURE_WRITE"}};
  std::string s;
  for (const auto& [bit, name] : names)
    if (seals & bit) s += (s.empty() ? "" : "|") + std::string(name);
  return s.empty() ? "none" : s;
}

SegmentResult create_segment_non_rt(const SegmentConfig& cfg) {
  SegmentResult r;
  const std::string ctx = "exchange " + cfg.axis + ": ";
  const std::string name = segment_name(cfg.instance, cfg.axis);
  if (name.empty()) {
    r.message = ctx + "instance '" + cfg.instance + "' and axis '" + cfg.axis +
                "' must be 1..31 characters of A-Z a-z 0-9 _ -";
    return r;
  }
  if (!make_file(name, cfg.axis, cfg.period_ns, cfg.lock_memory, r, ctx)) return r;
  r.ok = true;
  r.message = ctx + "created " + r.segment.path() + " (" + std::to_string(sizeof(Segment)) + " bytes, sealed " +
              seal_names(kRequiredSeals) + (r.segment.locked() ? ", locked" : ", not locked") + ")";
  return r;
}

SegmentResult create_command_file_non_rt(const std::string& instance, const std::string& axis,
                                         std::uint64_t period_ns, std::uint32_t version) {
  SegmentResult r;
  const std::string ctx = "exchange " + axis + ": ";
  const std::string name = segment_name(instance, axis);
  if (name.empty()) {
    r.message = ctx + "names must be 1..31 characters of A-Z a-z 0-9 _ -";
    return r;
  }
  if (command_file_size(version) == 0) {
    r.message = ctx + "layout version " + std::to_string(version) + " is not served";
    return r;
  }
  if (!make_file(name + ".command", axis, period_ns, false, r, ctx, version)) return r;
  r.ok = true;
  r.message = ctx + "created command file " + r.segment.path();
  return r;
}

SegmentResult map_command_file_non_rt(int fd, const std::string& axis, bool lock_memory) {
  SegmentResult r;
  const std::string ctx = "exchange " + axis + ": command file: ";
  struct statfs fs {};
  if (::fstatfs(fd, &fs) != 0) {
    r.message = ctx + "fstatfs: " + errno_text(errno);
    return r;
  }
  if (fs.f_type != TMPFS_MAGIC) {
    r.message = ctx + "not a memfd (file system type 0x" + [&] {
      char b[24];
      std::snprintf(b, sizeof b, "%lx", static_cast<unsigned long>(fs.f_type));
      return std::string(b);
    }() + "); create it with memfd_create(MFD_ALLOW_SEALING)";
    return r;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    r.message = ctx + "fstat: " + errno_text(errno);
    return r;
  }
  const std::size_t bytes = static_cast<std::size_t>(st.st_size);
  if (!S_ISREG(st.st_mode) || (bytes != command_file_size(3) && bytes != command_file_size(4))) {
    r.message = ctx + "has " + std::to_string(st.st_size) + " bytes, the layout needs exactly " +
                std::to_string(command_file_size(3)) + " (version 3) or " + std::to_string(command_file_size(4)) +
                " (version 4)";
    return r;
  }
  const int seals = seals_of_non_rt(fd);
  if (seals < 0 || (static_cast<unsigned>(seals) & kRequiredSeals) != kRequiredSeals) {
    r.message = ctx + "carries seals " + (seals < 0 ? "none (" + errno_text(errno) + ")" : seal_names(static_cast<unsigned>(seals))) +
                ", needs " + seal_names(kRequiredSeals) + " (map it read-write first, then add them)";
    return r;
  }
  // Sealed: the size can no longer change and no hole can be punched, so reads of this read-only
  // mapping never fault with SIGBUS and never see pages vanish.
  void* p = ::mmap(nullptr, bytes, PROT_READ, MAP_SHARED, fd, 0);
  if (p == MAP_FAILED) {
    r.message = ctx + "mmap: " + errno_text(errno);
    return r;
  }
  ExchangeSegment& s = r.segment;
  SegmentFactory::adopt(s, p, segment_name("default", axis.empty() ? "x" : axis), -1, false, bytes);
  if (lock_memory) {
    if (::mlock(p, bytes) == 0) {
      SegmentFactory::set_locked(s);
    } else {
      r.lock_message = ctx + "mlock: " + errno_text(errno) + " (raise RLIMIT_MEMLOCK or grant CAP_IPC_LOCK)";
    }
  }
  if (const char* why = check_header(s.get()->header, axis, true)) {
    r.message = ctx + why;
    r.segment = ExchangeSegment{};
    return r;
  }
  if (command_file_size(s.get()->header.version.load(std::memory_order_relaxed)) != bytes) {
    r.message = ctx + "has " + std::to_string(bytes) + " bytes, its header's layout version needs " +
                std::to_string(command_file_size(s.get()->header.version.load(std::memory_order_relaxed)));
    r.segment = ExchangeSegment{};
    return r;
  }
  r.ok = true;
  r.message = ctx + "mapped read-only (" + seal_names(static_cast<unsigned>(seals)) + ")";
  return r;
}

}  // namespace hdtorque::exchange
