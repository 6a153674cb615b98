// Talking to a running hd-vdrive through its control socket (--control-socket PATH, a UNIX datagram
// socket): one command per datagram, answered with "ok" or "error: ...". The reply comes back to an
// autobound abstract address, so no file is left behind and paths of any length work.
#pragma once

#include <string>

namespace hdtorque::test {

// Sends `command` and returns the answer without its trailing newline; "(no answer)" if none came
// within timeout_s, or "(send failed: ...)" with the errno text.
std::string vdrive_command(const std::string& socket_path, const std::string& command, int timeout_s = 10);

}  // namespace hdtorque::test
