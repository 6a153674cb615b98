#include "daemon/config/state_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

namespace hdtorque::daemon {

std::string write_state_file_non_rt(const std::string& path, std::string_view text, std::string_view what) {
  const std::string tmp = path + ".tmp";
  auto fail = [&](const std::string& step) {
    const std::string reason = std::strerror(errno);
    ::unlink(tmp.c_str());
    return std::string(what) + " " + path + ": " + step + ": " + reason;
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return fail("cannot create " + tmp);
  const bool written = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && ::fsync(fd) == 0;
  if (!written) {
    const std::string e = fail("cannot write " + tmp);
    ::close(fd);
    return e;
  }
  if (::close(fd) != 0) return fail("cannot close " + tmp);
  if (::rename(tmp.c_str(), path.c_str()) != 0) return fail("cannot rename " + tmp);
  const std::string dir = std::filesystem::path(path).parent_path().string();
  if (const int d = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); d >= 0) {
    (void)::fsync(d);
    ::close(d);
  }
  return "";
}

}  // namespace hdtorque::daemon
