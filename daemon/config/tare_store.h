// The sensor tare of an axis (`hdtorquectl tare`), kept across restarts in the state directory:
//   <state directory>/<instance>.<axis>.tare      YAML, one key:   tare_nm: X      (output Nm)
// The state directory is `state_directory:` in the configuration, else $STATE_DIRECTORY (systemd's
// StateDirectory=, the first entry), else /var/lib/hdtorque.
// The file is written atomically (a temporary file beside it, fsync, rename, fsync of the folder),
// so a crash leaves the old tare or the new one, never a torn one. Non-RT (file I/O).
#pragma once

#include <optional>
#include <string>

namespace hdtorque::daemon {

inline constexpr double kMaxTareNm = 1e6;  // |tare_nm| accepted from the file

std::string default_state_directory_non_rt();
std::string tare_file_path(const std::string& state_dir, const std::string& instance, const std::string& axis);

// "" on success, else why ("state directory /var/lib/hdtorque: ..." naming the file and the error).
std::string write_tare_non_rt(const std::string& path, double tare_nm);

struct TareFile {
  bool found = false;   // no file: no tare (0)
  double tare_nm = 0.0;
  std::string error;    // "FILE:LINE: tare_nm: reason" for a file that exists but is not valid
};
TareFile read_tare_non_rt(const std::string& path);

}  // namespace hdtorque::daemon
