// Creation and opening of torque-exchange segments (see exchange_segment.h).
#include "daemon/exchange/exchange_segment.h"

#include <fcntl.h>
#include <grp.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <new>
#include <utility>
#include <vector>

namespace hdtorque::exchange {

namespace {

std::string errno_text(int e) { return std::string(std::strerror(e)); }

std::string octal(mode_t m) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0%03o", static_cast<unsigned>(m));
  return buf;
}

// A close() that keeps errno of the failure being reported.
void close_keep_errno(int fd) {
  const int e = errno;
  ::close(fd);
  errno = e;
}

bool pid_alive(pid_t pid) { return pid > 0 && (::kill(pid, 0) == 0 || errno == EPERM); }

// Step 1 of create: removes a stale segment of ours; false and a message when one is in the way.
bool clear_stale(const std::string& name, const std::string& axis, std::string& msg) {
  const std::string path = "/dev/shm" + name;
  const int fd = ::shm_open(name.c_str(), O_RDONLY, 0);
  if (fd < 0) {
    if (errno == ENOENT) return true;
    msg = "shm_open(" + path + ", O_RDONLY) to check an existing segment: " + errno_text(errno);
    return false;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    msg = "fstat(" + path + "): " + errno_text(errno);
    close_keep_errno(fd);
    return false;
  }
  bool ours = st.st_uid == ::geteuid();
  pid_t creator = 0;
  if (ours && static_cast<std::size_t>(st.st_size) >= sizeof(Segment)) {
    void* p = ::mmap(nullptr, sizeof(Segment), PROT_READ, MAP_SHARED, fd, 0);
    if (p != MAP_FAILED) {
      const auto* h = static_cast<const Header*>(p);
      ours = h->magic.load(std::memory_order_acquire) == kMagic;
      creator = static_cast<pid_t>(h->creator_pid);
      ::munmap(p, sizeof(Segment));
    } else {
      ours = false;
    }
  } else if (ours && st.st_size != 0) {
    ours = false;  // not our size: not ours to delete
  }
  ::close(fd);
  if (!ours) {
    msg = path + " exists and is not a stale exchange segment of this user (owner uid " +
          std::to_string(st.st_uid) + ", " + std::to_string(st.st_size) +
          " bytes); remove it by hand if it is left over";
    return false;
  }
  if (creator != ::getpid() && pid_alive(creator)) {
    msg = path + " is served by a running process (pid " + std::to_string(creator) +
          "): another hdtorqued instance for axis '" + axis + "'? Use a different instance name";
    return false;
  }
  if (::shm_unlink(name.c_str()) != 0 && errno != ENOENT) {
    msg = "shm_unlink(" + path + ") of a stale segment: " + errno_text(errno);
    return false;
  }
  return true;
}

bool lookup_group(const std::string& group, gid_t& gid, std::string& msg) {
  long len = ::sysconf(_SC_GETGR_R_SIZE_MAX);
  std::vector<char> buf(static_cast<std::size_t>(len > 0 ? len : 16384));
  struct group gr {};
  struct group* res = nullptr;
  int rc = 0;
  while ((rc = ::getgrnam_r(group.c_str(), &gr, buf.data(), buf.size(), &res)) == ERANGE) buf.resize(buf.size() * 2);
  if (rc != 0) {
    msg = "getgrnam_r(" + group + "): " + errno_text(rc);
    return false;
  }
  if (res == nullptr) {
    msg = "group '" + group + "' does not exist (create it: systemd-sysusers, or set exchange group)";
    return false;
  }
  gid = gr.gr_gid;
  return true;
}

}  // namespace

ExchangeSegment::ExchangeSegment(ExchangeSegment&& o) noexcept
    : seg_(std::exchange(o.seg_, nullptr)), name_(std::move(o.name_)), owner_(std::exchange(o.owner_, false)),
      linked_(std::exchange(o.linked_, false)), locked_(std::exchange(o.locked_, false)) {}

ExchangeSegment& ExchangeSegment::operator=(ExchangeSegment&& o) noexcept {
  if (this != &o) {
    this->~ExchangeSegment();
    new (this) ExchangeSegment(std::move(o));
  }
  return *this;
}

ExchangeSegment::~ExchangeSegment() {
  if (owner_) unlink_non_rt();
  if (seg_ != nullptr) {
    if (locked_) ::munlock(seg_, sizeof(Segment));
    ::munmap(seg_, sizeof(Segment));
  }
  seg_ = nullptr;
}

bool ExchangeSegment::unlink_non_rt(std::string* message) {
  if (!owner_ || !linked_) return true;
  linked_ = false;
  if (::shm_unlink(name_.c_str()) != 0 && errno != ENOENT) {
    if (message != nullptr) *message = "shm_unlink(" + path() + "): " + errno_text(errno);
    return false;
  }
  return true;
}

void initialise_segment_non_rt(Segment& seg, const std::string& axis, std::uint64_t period_ns) {
  seg.header.version.store(kLayoutVersion, std::memory_order_relaxed);
  seg.header.size = static_cast<std::uint32_t>(sizeof(Segment));
  seg.header.period_ns = period_ns;
  seg.header.creator_pid = static_cast<std::uint32_t>(::getpid());
  std::memset(seg.header.axis_name, 0, kAxisNameBytes);
  std::memcpy(seg.header.axis_name, axis.data(), std::min(axis.size(), kAxisNameBytes - 1));
  seg.header.magic.store(kMagic, std::memory_order_release);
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
  if ((cfg.mode & ~static_cast<mode_t>(0777)) != 0) {
    r.message = ctx + "mode " + octal(cfg.mode) + " has bits beyond 0777";
    return r;
  }
  const std::string path = "/dev/shm" + name;
  gid_t gid = static_cast<gid_t>(-1);
  if (!cfg.group.empty() && !lookup_group(cfg.group, gid, r.message)) {
    r.message = ctx + r.message;
    return r;
  }
  if (!clear_stale(name, cfg.axis, r.message)) {
    r.message = ctx + r.message;
    return r;
  }
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  if (fd < 0) {
    r.message = ctx + "shm_open(" + path + ", O_CREAT|O_EXCL): " + errno_text(errno) +
                (errno == EEXIST ? " (created by someone else just now)" : "");
    return r;
  }
  auto fail = [&](const std::string& what) {
    r.message = ctx + what + ": " + errno_text(errno);
    close_keep_errno(fd);
    ::shm_unlink(name.c_str());
    return std::move(r);
  };
  if (::ftruncate(fd, static_cast<off_t>(sizeof(Segment))) != 0)
    return fail("ftruncate(" + path + ", " + std::to_string(sizeof(Segment)) + ")");
  if (gid != static_cast<gid_t>(-1) && ::fchown(fd, static_cast<uid_t>(-1), gid) != 0)
    return fail("fchown(" + path + ", group " + cfg.group + ") (the service user must be a member of the group, or have CAP_CHOWN)");
  if (::fchmod(fd, cfg.mode) != 0) return fail("fchmod(" + path + ", " + octal(cfg.mode) + ")");
  void* p = ::mmap(nullptr, sizeof(Segment), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (p == MAP_FAILED) return fail("mmap(" + path + ")");
  ::close(fd);

  ExchangeSegment& s = r.segment;
  s.seg_ = static_cast<Segment*>(p);
  s.name_ = name;
  s.owner_ = true;
  s.linked_ = true;
  if (cfg.lock_memory) {
    if (::mlock(p, sizeof(Segment)) == 0) {
      s.locked_ = true;
    } else {
      r.lock_message = ctx + "mlock(" + path + "): " + errno_text(errno) + " (raise RLIMIT_MEMLOCK or grant CAP_IPC_LOCK)";
    }
  }
  // The fresh mapping is zero-filled (ftruncate), i.e. every atomic word already holds 0; construct
  // the objects in place and publish the header.
  initialise_segment_non_rt(*new (p) Segment{}, cfg.axis, cfg.period_ns);
  r.ok = true;
  r.message = ctx + "created " + path + " (" + std::to_string(sizeof(Segment)) + " bytes, group " +
              (cfg.group.empty() ? std::string("unchanged") : cfg.group) + ", mode " + octal(cfg.mode) +
              (s.locked_ ? ", locked" : ", not locked") + ")";
  return r;
}

SegmentResult open_segment_non_rt(const std::string& instance, const std::string& axis) {
  SegmentResult r;
  const std::string ctx = "exchange " + axis + ": ";
  const std::string name = segment_name(instance, axis);
  if (name.empty()) {
    r.message = ctx + "instance '" + instance + "' and axis '" + axis + "' must be 1..31 characters of A-Z a-z 0-9 _ -";
    return r;
  }
  const std::string path = "/dev/shm" + name;
  const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
  if (fd < 0) {
    r.message = ctx + "shm_open(" + path + ", O_RDWR): " + errno_text(errno) +
                (errno == ENOENT ? " (is hdtorqued running with this instance and axis?)"
                                 : errno == EACCES ? " (join the segment's group, e.g. hdtorque)" : "");
    return r;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    r.message = ctx + "fstat(" + path + "): " + errno_text(errno);
    close_keep_errno(fd);
    return r;
  }
  if (static_cast<std::size_t>(st.st_size) < sizeof(Segment)) {
    ::close(fd);
    r.message = ctx + path + " has " + std::to_string(st.st_size) + " bytes, the layout needs " +
                std::to_string(sizeof(Segment));
    return r;
  }
  void* p = ::mmap(nullptr, sizeof(Segment), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (p == MAP_FAILED) {
    r.message = ctx + "mmap(" + path + "): " + errno_text(errno);
    close_keep_errno(fd);
    return r;
  }
  ::close(fd);
  auto* seg = static_cast<Segment*>(p);
  if (const char* why = check_header(seg->header, axis)) {
    ::munmap(p, sizeof(Segment));
    r.message = ctx + path + ": " + why;
    return r;
  }
  r.segment.seg_ = seg;
  r.segment.name_ = name;
  r.ok = true;
  r.message = ctx + "opened " + path;
  return r;
}

}  // namespace hdtorque::exchange
