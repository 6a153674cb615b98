// The package version (CMake's project version) and the git revision the build was made from,
// for every program's --version and the daemon's status. The values come from a header generated
// at build time (cmake/GitRevision.cmake); a build without git says revision "unknown".
#pragma once

#include <string>

#include "hdtorque_version.h"

namespace hdtorque {

inline constexpr const char* kVersion = HDT_VERSION;
inline constexpr const char* kGitRevision = HDT_GIT_REVISION;

// "PROGRAM 0.1.0 (git 0123456789ab)": what --version prints.
inline std::string version_line(const char* program) {
  return std::string(program) + " " + kVersion + " (git " + kGitRevision + ")";
}

}  // namespace hdtorque
