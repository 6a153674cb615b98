// A small per-axis state file in the state directory (the tare, the AFC's ripple map), written
// atomically: the text goes to PATH.tmp, which is fsync'ed and renamed over PATH, then the folder is
// fsync'ed, so a reader sees the old file or the new one, never a part. Non-RT only.
#pragma once

#include <string>
#include <string_view>

namespace hdtorque::daemon {

// Writes `text` to `path` atomically. Returns "" on success, else one line naming the file, the
// step that failed and the system's reason, prefixed by `what` (e.g. "tare file"); the temporary
// file is removed on failure.
std::string write_state_file_non_rt(const std::string& path, std::string_view text, std::string_view what);

}  // namespace hdtorque::daemon
