// hd-vdrive: the virtual CiA 402 drive on a SocketCAN interface.
//
//   hd-vdrive --config config/vdrive.yaml [--iface vcan0] [--node-id 1] [--scenario FILE]
//             [--time-mode lockstep|realtime] [--control-socket PATH] [--verbose]
//             [--eds FILE [--profile FILE]] [--sensor-node ID]
//
// --sensor-node ID (or vdrive.sensor_node in the YAML): the same process also answers as a CiA 404
// torque-sensor amplifier on node ID (sensor_node.h): its own dictionary, NMT, SDO, heartbeat and a
// TPDO on SYNC with the plant's measured torque. Control-socket commands "sensor WORDS" go to it
// (sensor tpdo drop N|all, sensor tpdo resume, sensor heartbeat on|off, sensor emcy CODE).
//
// --eds: the object dictionary is the EDS / DCF's (a vendor drive emulated from its dictionary);
// --profile: what the EDS cannot state (docs/vdrive.md). Without --eds: the built-in dictionary
// (config/hd-vdrive.eds).
//
// One thread: ppoll() on the CAN socket and the control socket with a 1 ms timeout; every received
// frame goes to VirtualDrive::on_frame(), the drive's answers are sent at once; VirtualDrive::poll()
// runs after each wake-up (heartbeat, SYNC supervision, realtime plant).
// Run-time fault injection: text commands (VirtualDrive::command()) as datagrams on the control
// socket (UNIX, SOCK_DGRAM; each command is answered with "ok" or "error: ..."), and signals:
// SIGUSR1 = reboot, SIGUSR2 = toggle silent, SIGTERM/SIGINT = exit 0.
// Exit codes: 0 normal, 1 bus or socket error, 2 bad command line or configuration.
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "common/config_node.h"
#include "common/version.h"
#include "drivers/can/can_socket.h"
#include "drivers/canopen/eds.h"
#include "vcan_sim/vdrive/vdrive_config.h"
#include "vcan_sim/vdrive/virtual_drive.h"

namespace {

volatile sig_atomic_t g_stop = 0;
volatile sig_atomic_t g_reboot = 0;
volatile sig_atomic_t g_toggle_silent = 0;

void on_signal(int sig) {
  if (sig == SIGUSR1) g_reboot = 1;
  else if (sig == SIGUSR2) g_toggle_silent = 1;
  else g_stop = 1;
}

void usage(std::FILE* to) {
  std::fprintf(to,
               "usage: hd-vdrive --config FILE [--iface IFACE] [--node-id N] [--scenario FILE]\n"
               "                 [--time-mode lockstep|realtime] [--control-socket PATH] [--verbose]\n"
               "                 [--eds FILE [--profile FILE]] [--sensor-node ID]\n"
               "  Virtual CiA 402 drive (cyclic synchronous torque) with a simulated harmonic-drive\n"
               "  actuator. Defaults: --iface vcan0 --node-id 1 (or the values in the config file).\n"
               "  --scenario takes plant:, period_s and seed from a simulator scenario file.\n"
               "  --eds emulates a vendor drive: its object dictionary comes from the EDS or DCF;\n"
               "  --profile (YAML) states what an EDS cannot (0x6071 base, gear, position, sensor).\n"
               "  --sensor-node ID also answers as a CiA 404 torque-sensor amplifier on node ID\n"
               "  (vdrive.sensor_node in the YAML sets its scale, offset and noise).\n"
               "  Signals: SIGUSR1 reboot, SIGUSR2 toggle silent, SIGTERM/SIGINT exit.\n"
               "  --version prints the version and the git revision of the build.\n"
               "\n"
               "EXAMPLES\n"
               "  build/bin/hd-vdrive --config config/hdtorqued-demo-vdrive.yaml   # pairs with hdtorqued's\n"
               "      # config/hdtorqued-demo.yaml (lockstep on both sides): works anywhere, user-mode Linux too\n"
               "  build/bin/hd-vdrive --config config/vdrive.yaml   # pairs with config/hdtorqued.yaml (1 ms\n"
               "      # TPDO deadline): a kernel with vcan only; under user-mode Linux it misses TPDOs\n"
               "  build/bin/hd-vdrive --config config/hdtorqued-demo-vdrive.yaml \\\n"
               "      --scenario config/scenarios/ident_resonance_07.yaml   # a plant hdtorqued was not told about\n"
               "  build/bin/hd-vdrive --config config/hdtorqued-demo-vdrive.yaml \\\n"
               "      --eds tests/data/eds/c5e_cst.eds --profile config/drives/c5e-vdrive.yaml   # a Nanotec C5-E\n");
}

int open_control_socket(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return -1;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof(addr.sun_path)) {
    ::close(fd);
    errno = ENAMETOOLONG;
    return -1;
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  ::unlink(path.c_str());
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    ::close(fd);
    errno = e;
    return -1;
  }
  return fd;
}

using namespace hdtorque;

// The command line, as given.
struct Args {
  std::string config_path, scenario_path, iface, node_arg, mode_arg, control_path, eds_path, profile_path,
      sensor_arg;
  bool verbose = false;
};

// An option's handler returns kGoOn to go on, or the exit code.
constexpr int kGoOn = -1;

struct ValueOption {
  const char* name;
  std::string Args::*field;
};

// The options that take a value (a table).
const ValueOption kValueOptions[] = {
    {"--config", &Args::config_path},       {"--scenario", &Args::scenario_path},
    {"--iface", &Args::iface},              {"--node-id", &Args::node_arg},
    {"--time-mode", &Args::mode_arg},       {"--control-socket", &Args::control_path},
    {"--eds", &Args::eds_path},             {"--profile", &Args::profile_path},
    {"--sensor-node", &Args::sensor_arg},
};

int parse_args(int argc, char** argv, Args& args) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const ValueOption* opt = nullptr;
    for (const auto& o : kValueOptions)
      if (a == o.name) opt = &o;
    if (opt != nullptr) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "hd-vdrive: %s needs a value\n", a.c_str());
        return 2;
      }
      args.*(opt->field) = argv[++i];
    } else if (a == "--verbose" || a == "-v") args.verbose = true;
    else if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("%s\n", version_line("hd-vdrive").c_str());
      return 0;
    } else {
      std::fprintf(stderr, "hd-vdrive: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  if (args.config_path.empty()) {
    std::fprintf(stderr, "hd-vdrive: --config FILE is required\n");
    usage(stderr);
    return 2;
  }
  return kGoOn;
}

// --node-id, --time-mode, --control-socket and --sensor-node.
int apply_node_overrides(const Args& args, vdrive::VdriveConfig& cfg) {
  const std::string& node_arg = args.node_arg;
  const std::string& mode_arg = args.mode_arg;
  const std::string& sensor_arg = args.sensor_arg;
  if (!node_arg.empty()) {
    char* end = nullptr;
    const long n = std::strtol(node_arg.c_str(), &end, 0);
    if (end == node_arg.c_str() || *end != '\0' || n < 1 || n > 127) {
      std::fprintf(stderr, "hd-vdrive: --node-id: '%s' is not a node id 1..127\n", node_arg.c_str());
      return 2;
    }
    cfg.node_id = static_cast<std::uint8_t>(n);
  }
  if (!mode_arg.empty()) {
    if (mode_arg == "lockstep") cfg.time_mode = vdrive::TimeMode::lockstep;
    else if (mode_arg == "realtime") cfg.time_mode = vdrive::TimeMode::realtime;
    else {
      std::fprintf(stderr, "hd-vdrive: --time-mode: '%s' is not lockstep or realtime\n", mode_arg.c_str());
      return 2;
    }
  }
  if (!args.control_path.empty()) cfg.control_socket = args.control_path;
  if (!sensor_arg.empty()) {
    char* end = nullptr;
    const long n = std::strtol(sensor_arg.c_str(), &end, 0);
    if (end == sensor_arg.c_str() || *end != '\0' || n < 1 || n > 127 || n == cfg.node_id) {
      std::fprintf(stderr, "hd-vdrive: --sensor-node: '%s' is not a node id 1..127 other than the drive's\n",
                   sensor_arg.c_str());
      return 2;
    }
    cfg.sensor_node.node_id = static_cast<std::uint8_t>(n);
  }
  return kGoOn;
}

// The configuration file, the profile, then the command line's overrides.
int load_config(const Args& args, vdrive::VdriveConfig& cfg) {
  try {
    cfg = vdrive::load_vdrive_config(args.config_path, args.scenario_path);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "hd-vdrive: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hd-vdrive: %s: %s\n", args.config_path.c_str(), e.what());
    return 2;
  }
  if (!args.profile_path.empty() && args.eds_path.empty()) {
    std::fprintf(stderr, "hd-vdrive: --profile needs --eds FILE (the vendor drive's dictionary)\n");
    return 2;
  }
  if (!args.profile_path.empty()) {
    try {
      cfg.profile = vdrive::load_drive_profile(args.profile_path);
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "hd-vdrive: %s\n", e.what());
      return 2;
    }
  }
  cfg.eds_path = args.eds_path;
  if (!args.iface.empty()) cfg.iface = args.iface;
  return apply_node_overrides(args, cfg);
}

// The running drive (and sensor amplifier) on the bus and the control socket.
class Runner {
 public:
  Runner(vdrive::VirtualDrive& drive, std::unique_ptr<vdrive::SensorNode>& sensor, can::CanSocket& sock, int ctl_fd,
         bool verbose)
      : drive_(drive), sensor_(sensor), sock_(sock), ctl_fd_(ctl_fd), verbose_(verbose) {}

  // Sends every queued frame of the drive and the sensor.
  void flush() {
    can::CanFrame f;
    while (drive_.pop_tx(f) || (sensor_ && sensor_->pop_tx(f))) {
      const auto r = sock_.send_from_any(f);
      if (!r.ok()) {
        if (tx_failures_++ < 10 || verbose_) std::fprintf(stderr, "hd-vdrive: %s\n", sock_.describe_non_rt(r).c_str());
      }
    }
  }

  // Until SIGTERM/SIGINT: 0, or 1 on a bus or poll error.
  int loop() {
    while (g_stop == 0) {
      pollfd fds[2] = {{sock_.fd(), POLLIN, 0}, {ctl_fd_, POLLIN, 0}};
      // 1 ms, or less when a jittered TPDO is due sooner.
      const std::int64_t due = drive_.next_tx_due_ns() - can::monotonic_now_ns();
      const timespec timeout{0, static_cast<long>(std::clamp<std::int64_t>(due, 0, 1'000'000))};
      const int n = ::ppoll(fds, ctl_fd_ >= 0 ? 2 : 1, &timeout, nullptr);
      if (n < 0 && errno != EINTR) {
        std::fprintf(stderr, "hd-vdrive: ppoll: %s\n", std::strerror(errno));
        return 1;
      }
      on_signals();
      if (!receive_frames()) return 1;
      if (ctl_fd_ >= 0 && (fds[1].revents & POLLIN) != 0) serve_control();
      drive_.poll(can::monotonic_now_ns());
      if (sensor_) sensor_->poll(can::monotonic_now_ns());
      flush();
    }
    return 0;
  }

 private:
  void on_signals() {
    if (g_reboot != 0) {
      g_reboot = 0;
      drive_.command("reboot", can::monotonic_now_ns());
    }
    if (g_toggle_silent != 0) {
      g_toggle_silent = 0;
      drive_.command(drive_.silent() ? "silent off" : "silent on", can::monotonic_now_ns());
    }
  }

  // Up to 256 waiting frames to the drive, then the sensor; false when the interface is gone.
  bool receive_frames() {
    can::CanFrame f;
    for (int k = 0; k < 256; ++k) {
      const auto r = sock_.receive_for_from_rt(f, 0);
      if (r.status == can::ReceiveStatus::timeout) break;
      if (!r.ok()) {
        std::fprintf(stderr, "hd-vdrive: %s\n", sock_.describe_non_rt(r).c_str());
        if (r.status == can::ReceiveStatus::no_device) return false;
        break;
      }
      drive_.on_frame(f, can::monotonic_now_ns());
      if (sensor_) {  // after the drive: a SYNC's sample is the plant's just taken
        sensor_->set_measured_nm(drive_.plant_sensor_torque_nm());
        sensor_->on_frame(f, can::monotonic_now_ns());
      }
      flush();
    }
    return true;
  }

  // One datagram command: to the drive, or "sensor WORDS" to the sensor; answered "ok" or "error: ...".
  void serve_control() {
    char buf[512];
    sockaddr_un from{};
    socklen_t from_len = sizeof from;
    const ssize_t len = ::recvfrom(ctl_fd_, buf, sizeof buf - 1, 0, reinterpret_cast<sockaddr*>(&from), &from_len);
    if (len > 0) {
      std::string cmd(buf, static_cast<std::size_t>(len));
      while (!cmd.empty() && (cmd.back() == '\n' || cmd.back() == '\r')) cmd.pop_back();
      const bool to_sensor = cmd.rfind("sensor ", 0) == 0;
      const std::string err = !to_sensor ? drive_.command(cmd, can::monotonic_now_ns())
                              : sensor_  ? sensor_->command(cmd.substr(7), can::monotonic_now_ns())
                                         : std::string("no sensor node (--sensor-node ID)");
      if (verbose_ || !err.empty())
        std::fprintf(stderr, "hd-vdrive: control '%s': %s\n", cmd.c_str(), err.empty() ? "ok" : err.c_str());
      const std::string reply = err.empty() ? "ok\n" : "error: " + err + "\n";
      if (from_len > sizeof(sa_family_t))
        ::sendto(ctl_fd_, reply.data(), reply.size(), 0, reinterpret_cast<sockaddr*>(&from), from_len);
      flush();
    }
  }

  vdrive::VirtualDrive& drive_;
  std::unique_ptr<vdrive::SensorNode>& sensor_;
  can::CanSocket& sock_;
  int ctl_fd_;
  bool verbose_;
  std::uint64_t tx_failures_ = 0;
};

// Builds the drive, opens the bus and the control socket, and runs until a signal stops it.
int run(const Args& args, const vdrive::VdriveConfig& cfg) {
  std::unique_ptr<vdrive::VirtualDrive> drive_ptr;
  try {
    drive_ptr = std::make_unique<vdrive::VirtualDrive>(cfg);
  } catch (const std::exception& e) {  // EdsError, ConfigError: the EDS or the profile
    std::fprintf(stderr, "hd-vdrive: %s\n", e.what());
    return 2;
  }
  vdrive::VirtualDrive& drive = *drive_ptr;
  std::unique_ptr<vdrive::SensorNode> sensor;
  if (cfg.sensor_node.node_id != 0) sensor = std::make_unique<vdrive::SensorNode>(cfg.sensor_node);
  for (const std::string& note : drive.eds_notes())
    std::fprintf(stderr, "hd-vdrive: %s: %s\n", args.eds_path.c_str(), note.c_str());
  if (!args.eds_path.empty())
    std::fprintf(stderr, "hd-vdrive: dictionary from %s%s%s; %.6g Nm output torque per 0x6071 step\n",
                 args.eds_path.c_str(), args.profile_path.empty() ? "" : ", profile ", args.profile_path.c_str(),
                 drive.output_nm_per_permille());

  can::CanSocketOptions opt;
  opt.receive_own_messages = false;
  auto opened = can::CanSocket::open(cfg.iface, opt);
  if (!opened) {
    std::fprintf(stderr, "hd-vdrive: %s\n", opened.error.message.c_str());
    return 1;
  }
  can::CanSocket sock = std::move(opened.socket);

  int ctl_fd = -1;
  if (!cfg.control_socket.empty()) {
    ctl_fd = open_control_socket(cfg.control_socket);
    if (ctl_fd < 0) {
      std::fprintf(stderr, "hd-vdrive: control socket %s: %s\n", cfg.control_socket.c_str(), std::strerror(errno));
      return 1;
    }
  }

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (int s : {SIGTERM, SIGINT, SIGUSR1, SIGUSR2}) sigaction(s, &sa, nullptr);

  Runner runner(drive, sensor, sock, ctl_fd, args.verbose);
  drive.power_on(can::monotonic_now_ns());
  if (sensor) sensor->power_on(can::monotonic_now_ns());
  runner.flush();
  if (sensor)
    std::fprintf(stderr, "hd-vdrive: sensor amplifier (CiA 404) on node %u, %.6g Nm per count\n",
                 static_cast<unsigned>(cfg.sensor_node.node_id), cfg.sensor_node.nm_per_count);
  std::fprintf(stderr, "hd-vdrive: node %u on %s, %s, cycle %.6f s%s%s\n", static_cast<unsigned>(cfg.node_id),
               cfg.iface.c_str(), vdrive::time_mode_name(cfg.time_mode), cfg.period_s,
               ctl_fd >= 0 ? ", control socket " : "", ctl_fd >= 0 ? cfg.control_socket.c_str() : "");

  if (runner.loop() != 0) return 1;
  if (ctl_fd >= 0) {
    ::close(ctl_fd);
    ::unlink(cfg.control_socket.c_str());
  }
  std::fprintf(stderr, "hd-vdrive: exit after %llu SYNCs\n", static_cast<unsigned long long>(drive.sync_count()));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  int rc = parse_args(argc, argv, args);
  if (rc != kGoOn) return rc;
  vdrive::VdriveConfig cfg;
  rc = load_config(args, cfg);
  if (rc != kGoOn) return rc;
  return run(args, cfg);
}
