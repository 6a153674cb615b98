// ControlServer: the UNIX socket listener thread (non-RT).
#include "daemon/ctl/control_server.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <string>


namespace hdtorque::ctl {

namespace {

using Clock = std::chrono::steady_clock;

std::string errno_text(int err) { return std::strerror(err); }

int remaining_ms(Clock::time_point deadline) {
  auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left <= 0 ? 0 : static_cast<int>(std::min<long long>(left, 60000));
}

// Writes all of `text` before the deadline; false on error or timeout. The socket is non-blocking.
bool write_all(int fd, const std::string& text, Clock::time_point deadline) {
  std::size_t off = 0;
  while (off < text.size()) {
    ssize_t n = ::send(fd, text.data() + off, text.size() - off, MSG_NOSIGNAL);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      int ms = remaining_ms(deadline);
      if (ms == 0) return false;
      pollfd p{fd, POLLOUT, 0};
      if (::poll(&p, 1, ms) <= 0) return false;
      continue;
    }
    return false;
  }
  return true;
}

bool fill_sockaddr(const std::string& path, sockaddr_un& addr) {
  std::memset(&addr, 0, sizeof addr);
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) return false;
  std::memcpy(addr.sun_path, path.data(), path.size());
  return true;
}

// True when something accepts connections at `path` (another daemon is running).
bool someone_listens(const std::string& path) {
  sockaddr_un addr{};
  if (!fill_sockaddr(path, addr)) return false;
  int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  bool ok = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
  ::close(fd);
  return ok;
}

std::string list_ids(const std::vector<uid_t>& v) {
  std::string s;
  for (auto x : v) s += (s.empty() ? "" : ",") + std::to_string(x);
  return s.empty() ? "-" : s;
}

}  // namespace

bool control_socket_in_use_non_rt(const std::string& path) { return someone_listens(path); }

ControlServer::ControlServer(ControlServerConfig config, ControlHandler& handler)
    : config_(std::move(config)), handler_(handler) {}

ControlServer::~ControlServer() { stop_non_rt(); }

ServerCounters ControlServer::counters() const {
  return {connections_.load(), served_.load(), errors_.load(), denied_.load(), timeouts_.load()};
}

std::string ControlServer::start_non_rt() {
  if (running()) return "control socket " + config_.socket_path + ": already started";
  const std::string where = "control socket " + config_.socket_path + ": ";
  sockaddr_un addr{};
  if (!fill_sockaddr(config_.socket_path, addr)) {
    return where + "path is empty or longer than " + std::to_string(sizeof addr.sun_path - 1) + " bytes";
  }
  struct stat st {};
  if (::lstat(config_.socket_path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) return where + "exists and is not a socket; refusing to replace it";
    if (someone_listens(config_.socket_path)) return where + "another hdtorqued is already listening on it";
    if (::unlink(config_.socket_path.c_str()) != 0) return where + "cannot remove the stale socket: " + errno_text(errno);
  }
  int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return where + "socket: " + errno_text(errno);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    int e = errno;
    ::close(fd);
    return where + "bind: " + errno_text(e) + (e == ENOENT ? " (does the directory exist?)" : "");
  }
  // Nobody can connect before listen(), so mode and group are in place before the first peer.
  auto fail_after_bind = [&](const std::string& what) {
    int e = errno;
    ::close(fd);
    ::unlink(config_.socket_path.c_str());
    return where + what + ": " + errno_text(e);
  };
  // chown only when the group differs: under systemd the socket already has the service's group,
  // and the system call filter may not allow chown at all.
  struct stat bound {};
  const bool need_chown = config_.group && (::stat(config_.socket_path.c_str(), &bound) != 0 || bound.st_gid != *config_.group);
  if (need_chown && ::chown(config_.socket_path.c_str(), static_cast<uid_t>(-1), *config_.group) != 0) {
    return fail_after_bind("chown to group " + std::to_string(*config_.group));
  }
  if (::chmod(config_.socket_path.c_str(), config_.mode) != 0) return fail_after_bind("chmod");
  if (::listen(fd, 16) != 0) return fail_after_bind("listen");
  int wfd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wfd < 0) return fail_after_bind("eventfd");
  listen_fd_ = fd;
  wake_fd_ = wfd;
  try {
    thread_ = std::thread([this] { run(); });
  } catch (const std::system_error& e) {
    ::close(wake_fd_);
    wake_fd_ = -1;
    listen_fd_ = -1;
    errno = e.code().value();
    return fail_after_bind("thread");
  }
  return {};
}

void ControlServer::stop_non_rt() {
  if (!thread_.joinable()) return;
  std::uint64_t one = 1;
  ssize_t n = ::write(wake_fd_, &one, sizeof one);
  (void)n;
  thread_.join();
  ::close(listen_fd_);
  ::close(wake_fd_);
  listen_fd_ = -1;
  wake_fd_ = -1;
  ::unlink(config_.socket_path.c_str());
}

void ControlServer::run() {
  for (;;) {
    pollfd p[2] = {{wake_fd_, POLLIN, 0}, {listen_fd_, POLLIN, 0}};
    int r = ::poll(p, 2, -1);
    if (r < 0) {
      if (errno == EINTR) continue;
      return;  // cannot happen with valid fds; the daemon sees running() stay true but nothing served
    }
    if ((p[0].revents & POLLIN) != 0) return;
    if ((p[1].revents & POLLIN) == 0) continue;
    int cfd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (cfd < 0) {
      // EAGAIN/ECONNABORTED: the peer went away. EMFILE/ENFILE/ENOMEM: back off instead of spinning
      // on a listen socket that stays readable.
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != ECONNABORTED && errno != EINTR) {
        pollfd w{wake_fd_, POLLIN, 0};
        ::poll(&w, 1, 50);
      }
      continue;
    }
    connections_.fetch_add(1);
    serve_one(cfd);
    ::close(cfd);
  }
}

namespace {

// The counters the steps of serving one connection add to.
struct Counts {
  std::atomic<std::uint64_t>& errors;
  std::atomic<std::uint64_t>& denied;
  std::atomic<std::uint64_t>& timeouts;
};

void reply_error(int fd, Counts& counts, Clock::time_point deadline, ErrorKind kind, const std::string& msg) {
  counts.errors.fetch_add(1);
  write_all(fd, std::string("ERR ") + to_string(kind) + " " + msg + "\n", deadline);
}

// Reads the peer's credentials into `peer`; false after answering "ERR denied".
bool peer_allowed(int fd, const ControlServerConfig& config, Counts& counts, PeerCredentials& peer,
                  Clock::time_point deadline) {
  ucred cred{};
  socklen_t len = sizeof cred;
  if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0) {
    counts.denied.fetch_add(1);
    reply_error(fd, counts, deadline, ErrorKind::denied, "cannot read peer credentials: " + errno_text(errno));
    return false;
  }
  bool allowed = (config.allow_own_uid && cred.uid == ::geteuid()) ||
                 std::find(config.allowed_uids.begin(), config.allowed_uids.end(), cred.uid) !=
                     config.allowed_uids.end() ||
                 std::find(config.allowed_gids.begin(), config.allowed_gids.end(), cred.gid) !=
                     config.allowed_gids.end();
  if (!allowed && !config.allowed_gids.empty()) {
    gid_t groups[256];
    socklen_t glen = sizeof groups;
    if (::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups, &glen) == 0) {
      for (std::size_t k = 0; k < glen / sizeof(gid_t) && !allowed; ++k) {
        allowed = std::find(config.allowed_gids.begin(), config.allowed_gids.end(), groups[k]) !=
                  config.allowed_gids.end();
      }
    }
  }
  if (!allowed) {
    counts.denied.fetch_add(1);
    reply_error(fd, counts, deadline, ErrorKind::denied,
                "uid " + std::to_string(cred.uid) + " gid " + std::to_string(cred.gid) +
                    " may not use this socket (allowed uids: " + list_ids(config.allowed_uids) +
                    "; allowed gids: " + list_ids(config.allowed_gids) + ")");
    return false;
  }
  peer.known = true;
  peer.pid = cred.pid;
  peer.uid = cred.uid;
  peer.gid = cred.gid;
  gid_t groups[256];
  socklen_t glen = sizeof groups;
  if (::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups, &glen) == 0)
    peer.groups.assign(groups, groups + glen / sizeof(gid_t));
  return true;
}

// Reads one request line (and the descriptors sent with it); false after answering the error.
bool read_request_line(int fd, const ControlServerConfig& config, Counts& counts, std::string& line, Descriptors& fds,
                       Clock::time_point deadline) {
  line.reserve(256);
  char buf[1024];
  for (;;) {
    alignas(cmsghdr) char cbuf[CMSG_SPACE(4 * sizeof(int))];
    iovec iov{buf, sizeof buf};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = cbuf;
    msg.msg_controllen = sizeof cbuf;
    ssize_t n = ::recvmsg(fd, &msg, MSG_CMSG_CLOEXEC);
    if (n >= 0) {
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SCM_RIGHTS) continue;
        const std::size_t k = (c->cmsg_len - CMSG_LEN(0)) / sizeof(int);
        for (std::size_t i = 0; i < k; ++i) {
          int f = -1;
          std::memcpy(&f, CMSG_DATA(c) + i * sizeof(int), sizeof f);
          fds.in.push_back(f);
        }
      }
    }
    if (n > 0) {
      const char* nl = static_cast<const char*>(std::memchr(buf, '\n', static_cast<std::size_t>(n)));
      std::size_t take = nl != nullptr ? static_cast<std::size_t>(nl - buf) : static_cast<std::size_t>(n);
      if (line.size() + take + (nl != nullptr ? 1 : 0) > config.max_request_bytes) {
        reply_error(fd, counts, deadline, ErrorKind::toolong, "request longer than " + std::to_string(config.max_request_bytes) + " bytes");
        return false;
      }
      line.append(buf, take);
      if (nl != nullptr) return true;
      continue;
    }
    if (n == 0) {
      reply_error(fd, counts, deadline, ErrorKind::malformed, line.empty() ? "empty request (connection closed before a request line)"
                                                     : "truncated request (no newline before the connection closed)");
      return false;
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) {
      int ms = remaining_ms(deadline);
      pollfd p{fd, POLLIN, 0};
      if (ms == 0 || ::poll(&p, 1, ms) <= 0) {
        counts.timeouts.fetch_add(1);
        reply_error(fd, counts, deadline, ErrorKind::timeout, "no complete request line within " + std::to_string(config.io_timeout_ms) + " ms");
        return false;
      }
      continue;
    }
    counts.errors.fetch_add(1);
    return false;  // connection reset: nobody to answer
  }
}

// Writes the answer, the descriptors of fds.out with its first byte.
void send_response(int fd, const ControlServerConfig& config, std::string response, const Descriptors& fds) {
  const auto out_deadline = Clock::now() + std::chrono::milliseconds(config.io_timeout_ms);
  if (!fds.out.empty() && !response.empty()) {
    // The descriptors go with the first byte of the answer; the rest follows as usual.
    alignas(cmsghdr) char cbuf[CMSG_SPACE(4 * sizeof(int))] = {};
    const std::size_t k = std::min<std::size_t>(fds.out.size(), 4);
    iovec iov{response.data(), 1};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = cbuf;
    msg.msg_controllen = CMSG_SPACE(k * sizeof(int));
    cmsghdr* c = reinterpret_cast<cmsghdr*>(cbuf);  // CMSG_FIRSTHDR of a buffer that holds one
    c->cmsg_level = SOL_SOCKET;
    c->cmsg_type = SCM_RIGHTS;
    c->cmsg_len = CMSG_LEN(k * sizeof(int));
    std::memcpy(CMSG_DATA(c), fds.out.data(), k * sizeof(int));
    ssize_t n = -1;
    for (;;) {
      n = ::sendmsg(fd, &msg, MSG_NOSIGNAL);
      if (n >= 0 || errno != EAGAIN) break;
      pollfd p{fd, POLLOUT, 0};
      const int ms = remaining_ms(out_deadline);
      if (ms == 0 || ::poll(&p, 1, ms) <= 0) break;
    }
    if (n != 1) return;
    response.erase(0, 1);
  }
  write_all(fd, response, out_deadline);
}

}  // namespace

void ControlServer::serve_one(int fd) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(config_.io_timeout_ms);
  // 1. who is it?
  Counts counts{errors_, denied_, timeouts_};
  PeerCredentials peer;
  if (!peer_allowed(fd, config_, counts, peer, deadline)) return;
  // Descriptors passed with the request (SCM_RIGHTS): kept for the handler, closed afterwards.
  Descriptors fds;
  struct CloseIn {
    Descriptors& d;
    ~CloseIn() {
      for (int f : d.in) ::close(f);
    }
  } close_in{fds};
  // 2. one request line, bounded in size and time.
  std::string line;
  if (!read_request_line(fd, config_, counts, line, fds, deadline)) return;
  // 3. + 4. parse, validate, call the handler, answer.
  std::string response = serve_request_line(line, handler_, peer, fds);
  if (response.rfind("ERR ", 0) == 0 || response.find("\nERR ") != std::string::npos) {
    errors_.fetch_add(1);
  } else {
    served_.fetch_add(1);
  }
  send_response(fd, config_, std::move(response), fds);
}

}  // namespace hdtorque::ctl
