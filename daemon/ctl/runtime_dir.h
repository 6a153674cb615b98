// Where an hdtorqued instance puts its control socket, and where hdtorquectl looks for it (non-RT).
// One rule, used by both programs (docs/operations.md, "Instances and the control socket"):
//
//   instance name     [A-Za-z0-9_-]{1,31} (as exchange::valid_name); "default" when none is given.
//   default path      /run/hdtorque/hdtorqued.sock for "default" (unchanged for existing users),
//                     /run/hdtorque/<instance>.sock for any other instance.
//                     control_socket.path in the configuration overrides it.
//   runtime directory a socket path inside the system runtime directory (/run/hdtorque, whether by
//                     default or configured) is placed, by the daemon, in the first usable of
//                       1. /run/hdtorque/            used when it exists and this user may write it,
//                                                    else created (mode 0755) when allowed (root, or
//                                                    /run writable); under systemd it is the unit's
//                                                    RuntimeDirectory;
//                       2. $XDG_RUNTIME_DIR/hdtorque/ when XDG_RUNTIME_DIR is set, absolute, and a
//                                                    directory owned by this user;
//                       3. /tmp/hdtorque-<uid>/
//                     with the same file name. 2 and 3 are created with mode 0700; an existing one
//                     must be a real directory (no symlink) owned by this user with no group/other
//                     permissions: anything else (someone else's directory, mode 0755, a symlink)
//                     is refused with a message naming the directory, its owner and mode, and the
//                     fix; it is never used silently. /run/hdtorque is refused when it is writable
//                     by others. A configured path elsewhere is used as it is.
//   hdtorquectl       looks in the same three places (creating nothing, same checks) and takes the
//                     first socket someone accepts connections on, else the first socket file
//                     found, else reports the system path and every place it looked.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace hdtorque {
class ConfigNode;
}

namespace hdtorque::ctl {

inline constexpr const char* kDefaultInstance = "default";
inline constexpr const char* kSystemRuntimeDir = "/run/hdtorque";

// 1..31 characters of [A-Za-z0-9_-] (exchange::valid_name).
bool valid_instance_name(const std::string& name);
// "hdtorqued.sock" for "default", "<instance>.sock" otherwise.
std::string socket_file_name(const std::string& instance);
// kSystemRuntimeDir + "/" + socket_file_name(instance).
std::string default_socket_path(const std::string& instance);

// control_socket.path of the section when it gives one (nullptr: no section), else
// default_socket_path(instance). The path before the runtime directory rule below.
std::string control_socket_path(const ConfigNode* section, const std::string& instance);

// What the rule depends on; current() reads the process' effective uid and $XDG_RUNTIME_DIR. Tests
// point system_dir and tmp_dir at directories of their own.
struct RuntimeEnv {
  uid_t uid = 0;
  std::string xdg_runtime_dir;  // "" = not set
  std::string system_dir = kSystemRuntimeDir;
  std::string tmp_dir = "/tmp";
  static RuntimeEnv current();
};

struct SocketPlace {
  bool ok = false;
  std::string path;       // the socket path to use (ok), or the one that would have been used
  std::string where;      // "configured", "system", "xdg", "tmp"
  std::string message;    // ok: what was done ("created /run/hdtorque"), may be empty; else why not
  std::vector<std::string> skipped;  // places passed over, each with its reason (for the log)
};

// The candidate socket paths for `path` in rule order (one entry when the path is not inside
// env.system_dir).
std::vector<std::string> socket_candidates(const std::string& path, const RuntimeEnv& env);

// Daemon side: creates the directory as described above and returns the socket path. Not ok when a
// candidate directory exists but fails the owner/mode checks, or none could be created.
SocketPlace prepare_socket_place_non_rt(const std::string& path, const RuntimeEnv& env);

// Client side: creates nothing. ok with the path of the first candidate that accepts connections,
// else of the first existing socket file; not ok (path = first candidate, message listing every place
// tried) when there is none, or a per-user directory fails the owner/mode checks.
SocketPlace find_socket_non_rt(const std::string& path, const RuntimeEnv& env);

}  // namespace hdtorque::ctl
