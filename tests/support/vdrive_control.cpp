#include "tests/support/vdrive_control.h"

#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace hdtorque::test {

std::string vdrive_command(const std::string& socket_path, const std::string& command, int timeout_s) {
  const int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
  if (fd < 0) return std::string("(send failed: socket: ") + std::strerror(errno) + ")";
  // Binding only the family autobinds the socket to a unique abstract address to reply to.
  sockaddr_un me{};
  me.sun_family = AF_UNIX;
  bind(fd, reinterpret_cast<sockaddr*>(&me), sizeof(sa_family_t));
  timeval tv{timeout_s, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  sockaddr_un to{};
  to.sun_family = AF_UNIX;
  std::snprintf(to.sun_path, sizeof to.sun_path, "%s", socket_path.c_str());
  if (sendto(fd, command.data(), command.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to) !=
      static_cast<ssize_t>(command.size())) {
    const std::string err = std::string("(send failed: ") + socket_path + ": " + std::strerror(errno) + ")";
    close(fd);
    return err;
  }
  char buf[512] = {};
  const ssize_t n = recv(fd, buf, sizeof buf - 1, 0);
  close(fd);
  if (n <= 0) return "(no answer)";
  std::string answer(buf, static_cast<std::size_t>(n));
  while (!answer.empty() && (answer.back() == '\n' || answer.back() == '\r')) answer.pop_back();
  return answer;
}

}  // namespace hdtorque::test
