// The control socket's place (runtime_dir.h): instance names, default paths, the runtime directory
// rule with its owner/mode checks. Non-RT.
#include "daemon/ctl/runtime_dir.h"

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "common/config_node.h"
#include "common/result.h"
#include "daemon/ctl/control_server.h"
#include "hdtorque/exchange.h"

namespace hdtorque::ctl {

namespace {

std::string octal(mode_t m) {
  char b[16];
  std::snprintf(b, sizeof b, "%04o", static_cast<unsigned>(m & 07777));
  return b;
}

std::string parent_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

std::string base_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string strip_slashes(std::string s) {
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

constexpr std::size_t kMaxSocketPath = sizeof(sockaddr_un{}.sun_path) - 1;

// A per-user directory: a real directory (lstat, so a symlink is refused), owned by uid, no group or
// other permission bits. Ok when it passes; else failed with the reason, and the fix.
Status check_private_dir(const std::string& dir, uid_t uid) {
  struct stat st {};
  if (::lstat(dir.c_str(), &st) != 0) return Failure{dir + ": " + std::strerror(errno)};
  if (S_ISLNK(st.st_mode))
    return Failure{dir + " is a symbolic link; refusing to put the control socket there (remove it)"};
  if (!S_ISDIR(st.st_mode)) return Failure{dir + " exists and is not a directory; refusing to use it (remove it)"};
  if (st.st_uid != uid)
    return Failure{dir + " is owned by uid " + std::to_string(st.st_uid) + ", not by this user (uid " +
                   std::to_string(uid) + "); refusing to put the control socket there (remove it, or set "
                   "control_socket.path)"};
  if ((st.st_mode & 077) != 0)
    return Failure{dir + " has mode " + octal(st.st_mode) + " (group/other access); refusing to put the control "
                   "socket there (chmod 0700 " + dir + ")"};
  return {};
}

// mkdir with an explicit mode (the umask does not decide); EEXIST is fine.
Status make_dir(const std::string& dir, mode_t mode) {
  if (::mkdir(dir.c_str(), mode) == 0) {
    if (::chmod(dir.c_str(), mode) != 0) {
      return Failure{"chmod " + octal(mode) + " " + dir + ": " + std::strerror(errno)};
    }
    return {};
  }
  if (errno == EEXIST) return {};
  return Failure{"cannot create " + dir + ": " + std::strerror(errno)};
}

bool is_socket_file(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0 && S_ISSOCK(st.st_mode);
}

// XDG_RUNTIME_DIR is used only when it is an absolute path to a directory owned by this user: that
// path, else failed with the reason it is passed over.
Result<std::string> xdg_base(const RuntimeEnv& env) {
  if (env.xdg_runtime_dir.empty()) return Failure{"XDG_RUNTIME_DIR is not set"};
  const std::string x = strip_slashes(env.xdg_runtime_dir);
  struct stat st {};
  if (x.front() != '/' || ::stat(x.c_str(), &st) != 0 || !S_ISDIR(st.st_mode) || st.st_uid != env.uid) {
    return Failure{"XDG_RUNTIME_DIR=" + x + " is not an absolute path to a directory owned by uid " +
                   std::to_string(env.uid)};
  }
  return x;
}

}  // namespace

bool valid_instance_name(const std::string& name) { return exchange::valid_name(name); }

std::string socket_file_name(const std::string& instance) {
  return instance == kDefaultInstance ? std::string("hdtorqued.sock") : instance + ".sock";
}

std::string default_socket_path(const std::string& instance) {
  return std::string(kSystemRuntimeDir) + "/" + socket_file_name(instance);
}

std::string control_socket_path(const ConfigNode* section, const std::string& instance) {
  if (section != nullptr && section->has("path")) {
    ConfigNode copy = *section;
    return copy.get<std::string>("path");
  }
  return default_socket_path(instance);
}

RuntimeEnv RuntimeEnv::current() {
  RuntimeEnv e;
  e.uid = ::geteuid();
  if (const char* x = std::getenv("XDG_RUNTIME_DIR")) e.xdg_runtime_dir = x;
  return e;
}

std::vector<std::string> socket_candidates(const std::string& path, const RuntimeEnv& env) {
  if (parent_of(path) != strip_slashes(env.system_dir)) return {path};
  const std::string file = base_of(path);
  std::vector<std::string> c{path};
  if (const Result<std::string> x = xdg_base(env)) c.push_back(*x + "/hdtorque/" + file);
  c.push_back(strip_slashes(env.tmp_dir) + "/hdtorque-" + std::to_string(env.uid) + "/" + file);
  return c;
}

SocketPlace prepare_socket_place_non_rt(const std::string& path, const RuntimeEnv& env) {
  SocketPlace p;
  p.path = path;
  if (parent_of(path) != strip_slashes(env.system_dir)) {
    p.ok = true;
    p.where = "configured";
    return p;
  }
  const std::string file = base_of(path);
  auto fits = [&](const std::string& candidate) {
    if (candidate.size() <= kMaxSocketPath) return true;
    p.skipped.push_back(candidate + ": longer than " + std::to_string(kMaxSocketPath) +
                        " bytes (the limit of a UNIX socket address)");
    return false;
  };

  // 1. The system runtime directory.
  const std::string sys = strip_slashes(env.system_dir);
  struct stat st {};
  if (::lstat(sys.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode)) {
      p.message = sys + " exists and is not a directory; refusing to use it (remove it)";
      return p;
    }
    if ((st.st_mode & S_IWOTH) != 0 && (st.st_mode & S_ISVTX) == 0) {
      p.message = sys + " has mode " + octal(st.st_mode) + " (writable by anyone); refusing to put the "
                  "control socket there (chmod 0755 " + sys + ")";
      return p;
    }
    if (::access(sys.c_str(), W_OK | X_OK) == 0) {
      p.ok = true;
      p.where = "system";
      return p;
    }
    p.skipped.push_back(sys + ": not writable by uid " + std::to_string(env.uid) + " (owned by uid " +
                        std::to_string(st.st_uid) + ", mode " + octal(st.st_mode) + ")");
  } else {
    const Status made = make_dir(sys, 0755);
    if (made) {
      p.ok = true;
      p.where = "system";
      p.message = "created " + sys + " (mode 0755)";
      return p;
    }
    p.skipped.push_back(made.message());
  }

  // 2. $XDG_RUNTIME_DIR/hdtorque, 3. /tmp/hdtorque-<uid>: private directories of this user.
  auto private_place = [&](const std::string& dir, const char* where) -> bool {
    const std::string candidate = dir + "/" + file;
    if (!fits(candidate)) return false;
    struct stat before {};
    const bool existed = ::lstat(dir.c_str(), &before) == 0;
    if (!existed) {
      if (const Status made = make_dir(dir, 0700); !made) {
        p.skipped.push_back(made.message());
        return false;
      }
    }
    if (const Status checked = check_private_dir(dir, env.uid); !checked) {
      p.path = candidate;
      p.message = checked.message();
      p.ok = false;
      return true;  // decided: refused
    }
    p.ok = true;
    p.path = candidate;
    p.where = where;
    p.message = existed ? std::string() : "created " + dir + " (mode 0700)";
    return true;
  };
  if (const Result<std::string> x = xdg_base(env)) {
    if (private_place(*x + "/hdtorque", "xdg")) return p;
  } else {
    p.skipped.push_back(x.message());
  }
  if (private_place(strip_slashes(env.tmp_dir) + "/hdtorque-" + std::to_string(env.uid), "tmp")) return p;
  p.path = path;
  p.message = "no usable directory for the control socket " + file;
  for (const auto& s : p.skipped) p.message += "; " + s;
  return p;
}

SocketPlace find_socket_non_rt(const std::string& path, const RuntimeEnv& env) {
  SocketPlace p;
  const std::vector<std::string> c = socket_candidates(path, env);
  p.path = path;
  if (c.size() == 1) {
    p.ok = true;
    p.where = "configured";
    return p;
  }
  static const char* const kWhere[] = {"system", "xdg", "tmp"};
  const bool has_xdg = c.size() == 3;
  std::string first_existing, first_where;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const char* where = kWhere[(i == 1 && !has_xdg) ? 2 : i];
    const std::string dir = parent_of(c[i]);
    if (i > 0) {
      struct stat st {};
      if (::lstat(dir.c_str(), &st) != 0) continue;
      if (const Status checked = check_private_dir(dir, env.uid); !checked) {
        p.path = c[i];
        p.where = where;
        p.message = checked.message();
        return p;
      }
    }
    if (!is_socket_file(c[i])) continue;
    if (control_socket_in_use_non_rt(c[i])) {
      p.ok = true;
      p.path = c[i];
      p.where = where;
      return p;
    }
    if (first_existing.empty()) {
      first_existing = c[i];
      first_where = where;
    }
  }
  if (!first_existing.empty()) {
    p.ok = true;
    p.path = first_existing;
    p.where = first_where;
    return p;
  }
  p.message = "no control socket at ";
  for (std::size_t i = 0; i < c.size(); ++i) p.message += (i == 0 ? "" : i + 1 == c.size() ? " or " : ", ") + c[i];
  return p;
}

}  // namespace hdtorque::ctl
