// Control socket client (non-RT). See control_client.h.
#include "daemon/ctl/control_client.h"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

namespace hdtorque::ctl {

namespace {

using Clock = std::chrono::steady_clock;

int remaining_ms(Clock::time_point deadline) {
  auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left <= 0 ? 0 : static_cast<int>(left);
}

ClientResponse local(ClientOutcome o, std::string msg) {
  ClientResponse r;
  r.outcome = o;
  r.message = std::move(msg);
  return r;
}

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

// Interprets the complete response text. Payload lines start with '|', the last line is the status.
ClientResponse interpret(const std::string& text) {
  ClientResponse r;
  std::size_t i = 0;
  while (i < text.size()) {
    auto j = text.find('\n', i);
    if (j == std::string::npos) return local(ClientOutcome::protocol, "response ended in the middle of a line");
    std::string_view ln(text.data() + i, j - i);
    if (!ln.empty() && ln.front() == '|') {
      r.payload.append(ln.substr(1));
      r.payload += '\n';
    } else if (ln == "OK" || ln.rfind("OK ", 0) == 0) {
      r.outcome = ClientOutcome::ok;
      r.message = ln.size() > 3 ? std::string(ln.substr(3)) : std::string();
      return r;
    } else if (ln.rfind("ERR ", 0) == 0) {
      auto rest = ln.substr(4);
      auto sp = rest.find(' ');
      auto kind = error_kind_from_string(rest.substr(0, sp));
      if (!kind) return local(ClientOutcome::protocol, "unknown error kind in '" + std::string(ln) + "'");
      r.outcome = ClientOutcome::error;
      r.error = *kind;
      r.message = sp == std::string_view::npos ? std::string() : std::string(rest.substr(sp + 1));
      return r;
    } else {
      return local(ClientOutcome::protocol, "unexpected response line '" + std::string(ln.substr(0, 80)) + "'");
    }
    i = j + 1;
  }
  return local(ClientOutcome::protocol, "connection closed before the status line");
}

}  // namespace

ClientResponse send_request(const std::string& socket_path, const std::string& line, int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (socket_path.empty() || socket_path.size() >= sizeof addr.sun_path) {
    return local(ClientOutcome::usage, "socket path '" + socket_path + "' is empty or longer than " +
                                           std::to_string(sizeof addr.sun_path - 1) + " bytes");
  }
  std::memcpy(addr.sun_path, socket_path.data(), socket_path.size());
  Fd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd.get() < 0) return local(ClientOutcome::protocol, std::string("socket: ") + std::strerror(errno));
  // Non-blocking: a server whose backlog is full answers EAGAIN instead of blocking us forever.
  int rc = -1;
  while ((rc = ::connect(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr)) != 0 &&
         (errno == EAGAIN || errno == EINTR)) {
    if (remaining_ms(deadline) == 0) {
      return local(ClientOutcome::timeout, "hdtorqued does not accept connections (" + socket_path +
                                               ": backlog full for " + std::to_string(timeout_ms) + " ms)");
    }
    ::poll(nullptr, 0, 10);
  }
  if (rc != 0) {
    int e = errno;
    std::string what = socket_path + ": " + std::strerror(e);
    if (e == ENOENT || e == ECONNREFUSED || e == ENOTDIR) {
      return local(ClientOutcome::not_running, "hdtorqued is not running (cannot connect to " + what + ")");
    }
    if (e == EACCES || e == EPERM) {
      return local(ClientOutcome::permission,
                   "permission denied on " + what +
                       " (the socket is for root and members of the daemon's group, usually 'hdtorque')");
    }
    return local(ClientOutcome::protocol, "cannot connect to " + what);
  }
  // The rest runs with poll() deadlines.
  std::string req = line + "\n";
  std::size_t off = 0;
  while (off < req.size()) {
    ssize_t n = ::send(fd.get(), req.data() + off, req.size() - off, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      pollfd p{fd.get(), POLLOUT, 0};
      int ms = remaining_ms(deadline);
      if (ms == 0 || ::poll(&p, 1, ms) <= 0) return local(ClientOutcome::timeout, "timed out sending the request");
      continue;
    }
    break;  // EPIPE: the server answered early (e.g. denied, too long); read what it said
  }
  std::string text;
  char buf[4096];
  for (;;) {
    pollfd p{fd.get(), POLLIN, 0};
    int ms = remaining_ms(deadline);
    if (ms == 0) return local(ClientOutcome::timeout, "no response from hdtorqued within " + std::to_string(timeout_ms) + " ms");
    int pr = ::poll(&p, 1, ms);
    if (pr < 0 && errno == EINTR) continue;
    if (pr <= 0) return local(ClientOutcome::timeout, "no response from hdtorqued within " + std::to_string(timeout_ms) + " ms");
    ssize_t n = ::recv(fd.get(), buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) {
      text.append(buf, static_cast<std::size_t>(n));
      if (text.size() > (64u << 20)) return local(ClientOutcome::protocol, "response larger than 64 MiB");
      continue;
    }
    if (n == 0 || errno == ECONNRESET) break;
    if (errno == EINTR || errno == EAGAIN) continue;
    return local(ClientOutcome::protocol, std::string("recv: ") + std::strerror(errno));
  }
  return interpret(text);
}

int exit_code_for(const ClientResponse& r) {
  switch (r.outcome) {
    case ClientOutcome::ok: return kExitOk;
    case ClientOutcome::not_running: return kExitNotRunning;
    case ClientOutcome::permission: return kExitPermission;
    case ClientOutcome::usage: return kExitUsage;
    case ClientOutcome::timeout:
    case ClientOutcome::protocol: return kExitComm;
    case ClientOutcome::error:
      switch (r.error) {
        case ErrorKind::malformed:
        case ErrorKind::range:
        case ErrorKind::toolong: return kExitUsage;
        case ErrorKind::denied: return kExitPermission;
        case ErrorKind::timeout: return kExitComm;
        default: return kExitRefused;
      }
  }
  return kExitComm;
}

}  // namespace hdtorque::ctl
