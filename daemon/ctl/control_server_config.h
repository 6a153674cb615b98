// ControlServerConfig: the control socket's settings, and the loader of the daemon's
// `control_socket:` configuration section (non-RT).
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace hdtorque {
class ConfigNode;
}

namespace hdtorque::ctl {

struct ControlServerConfig {
  std::string socket_path = "/run/hdtorque/hdtorqued.sock";
  mode_t mode = 0660;
  std::optional<gid_t> group;        // chown the socket to this group (nullopt: leave it)
  std::vector<uid_t> allowed_uids = {0};  // a peer is allowed if its uid is listed ...
  std::vector<gid_t> allowed_gids;        // ... or its primary or a supplementary group is listed
  bool allow_own_uid = true;              // the daemon's own uid is always allowed
  std::size_t max_request_bytes = 4096;
  int io_timeout_ms = 1000;
};

// Reads the `control_socket:` section (node is that section):
//   path: /run/hdtorque/hdtorqued.sock    socket path (absolute, < 108 bytes)
//   mode: "0660"                          octal string, 0600..0666
//   group: hdtorque                       group name or number; the socket's group (optional)
//   allowed_users: [root]                 names or numbers; default [root]
//   allowed_groups: [hdtorque]            names or numbers; default: the daemon's own group
// (The daemon's own uid is always allowed.)
//   max_request_bytes: 4096               64..65536
//   timeout_ms: 1000                      10..60000
// Unknown names are ConfigErrors at their line. Calls finish() on node.
ControlServerConfig load_control_server_config(ConfigNode& node);

}  // namespace hdtorque::ctl
