// The control_socket config loader (non-RT). See control_server_config.h.
#include "daemon/ctl/control_server_config.h"

#include <grp.h>
#include <pwd.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <string>

#include "common/config_node.h"

namespace hdtorque::ctl {

namespace {

std::optional<uid_t> lookup_user(const std::string& name) {
  if (!name.empty() && std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return static_cast<uid_t>(std::stoul(name));
  }
  passwd pw{};
  passwd* res = nullptr;
  std::vector<char> buf(16384);
  if (::getpwnam_r(name.c_str(), &pw, buf.data(), buf.size(), &res) != 0 || res == nullptr) return std::nullopt;
  return pw.pw_uid;
}

std::optional<gid_t> lookup_group(const std::string& name) {
  if (!name.empty() && std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return static_cast<gid_t>(std::stoul(name));
  }
  group gr{};
  group* res = nullptr;
  std::vector<char> buf(65536);
  if (::getgrnam_r(name.c_str(), &gr, buf.data(), buf.size(), &res) != 0 || res == nullptr) return std::nullopt;
  return gr.gr_gid;
}

}  // namespace

ControlServerConfig load_control_server_config(ConfigNode& node) {
  ControlServerConfig c;
  c.socket_path = node.get<std::string>("path", c.socket_path);
  if (c.socket_path.empty() || c.socket_path.front() != '/') node.fail("path", "must be an absolute path");
  if (c.socket_path.size() >= sizeof(sockaddr_un{}.sun_path)) {
    node.fail("path", "longer than " + std::to_string(sizeof(sockaddr_un{}.sun_path) - 1) +
                          " bytes (the limit of a UNIX socket address)");
  }
  const std::string mode = node.get<std::string>("mode", "0660");
  {
    std::size_t pos = 0;
    unsigned long m = 0;
    bool good = !mode.empty() && mode.find_first_not_of("01234567") == std::string::npos;
    if (good) m = std::stoul(mode, &pos, 8);
    if (!good || m < 0600 || m > 0666 || (m & 0600) != 0600) {
      node.fail("mode", "'" + mode + "' is not an octal file mode between 0600 and 0666 with owner read/write");
    }
    c.mode = static_cast<mode_t>(m);
  }
  if (node.has("group")) {
    auto g = node.get<std::string>("group");
    auto gid = lookup_group(g);
    if (!gid) node.fail("group", "no such group '" + g + "' (create it or add it to the system)");
    c.group = *gid;
  }
  if (node.has("allowed_users")) {
    c.allowed_uids.clear();
    for (auto& e : node.elements("allowed_users")) {
      auto n = e.as<std::string>();
      auto uid = lookup_user(n);
      if (!uid) e.fail("no such user '" + n + "'");
      c.allowed_uids.push_back(*uid);
    }
  }
  if (node.has("allowed_groups")) {
    for (auto& e : node.elements("allowed_groups")) {
      auto n = e.as<std::string>();
      auto gid = lookup_group(n);
      if (!gid) e.fail("no such group '" + n + "'");
      c.allowed_gids.push_back(*gid);
    }
  }
  if (!node.has("allowed_groups")) c.allowed_gids = {::getegid()};  // the daemon's own group
  c.max_request_bytes = static_cast<std::size_t>(node.get_int_in_range("max_request_bytes", 64, 65536, 4096));
  c.io_timeout_ms = static_cast<int>(node.get_int_in_range("timeout_ms", 10, 60000, 1000));
  node.finish();
  return c;
}

}  // namespace hdtorque::ctl
