// ControlServer: the daemon side of the hdtorquectl control socket (non-RT only).
//
// Behaviour: one thread, started by start_non_rt(), listens on a UNIX stream socket (path from
// config, created with mode 0660 and the configured group). For every connection it
//   1. reads the peer's credentials (SO_PEERCRED, supplementary groups via SO_PEERGROUPS) and
//      refuses a peer whose uid is not in allowed_uids and none of whose groups is in allowed_gids
//      ("ERR denied ..."), before reading anything;
//   2. reads ONE request line, at most max_request_bytes including the '\n', within io_timeout_ms
//      (longer: "ERR toolong"; no '\n' before EOF: "ERR malformed"; too slow: "ERR timeout");
//   3. parses and validates it completely (parse_request) — a malformed or out-of-range request
//      gets "ERR malformed|range ..." and the handler is not called, so nothing changes;
//   4. calls the ControlHandler, renders the answer and closes the connection.
// One request per connection, connections served one after another; every socket operation has a
// deadline, so a stuck client delays other clients by at most io_timeout_ms and never the daemon.
// The RT loop is never touched from here: the handler (the daemon) forwards commands to it through
// its lock-free mailbox.
//
// Wire protocol (also in docs/operations.md):
//   request : TOKEN (' ' TOKEN)* '\n'      printable ASCII, tokens without spaces,
//             options are key=value tokens after the positional ones.
//   response: zero or more payload lines "|<text>\n", then exactly one status line:
//             "OK[ <message>]\n" or "ERR <kind> <message>\n", kind one of ErrorKind's names.
//   Requests:
//     ping                                  -> OK pong
//     status [json]                          -> StatusReport (text or one JSON object)
//     stats [json]                           -> StatsReport
//     afc on|off|reset [kind=conventional|dob] [axis=N]
//     afc save [FILE] [axis=N]       the AFC's warm-start map (docs/afc-map.md)
//     reference set NM [axis=N]              constant reference
//     reference step to=NM [from=NM] [at_s=S] [axis=N]
//     reference sine amplitude_nm=A frequency_hz=F [offset_nm=O] [axis=N]
//     reference gravity [amplitude_nm=A] [ratio=N] [axis=N]     r = -A sin(theta_m / N)
//     reference eq14 [axis=N]                the variable-speed gravity profile
//     reference config [axis=N]              back to the generator from the daemon's config
//     gain H G [axis=N]                      AFC adaptation gain G for harmonic H
//     record start /ABS/PATH.csv | record stop
//     fault reset [axis=N]                  (also leaves the zero-torque hold after a stopped identification)
//     identify start axis=N record=/ABS/PATH.csv [amplitude_nm=A] [bias_nm=B] [band=LO..HI]
//              [periods=P] [samples=N] [mode=locked|free] [seed=S]
//                                            identification run (defaults: 5 Nm peak, 2 Nm bias,
//                                            2..250 Hz, 4 periods + 1 settle of 2000 samples, locked)
//     identify abort [axis=N]                stop a running identification (ramp to bias, then zero)
//     tare [axis=N] [cycles=N]               zero the sensor: with the axis at rest, torque 0 while N
//                                            samples (default 500) are averaged; the offset is stored
//                                            in the state directory and applied (answers when done)
//     exchange open axis=NAME               the axis' state file: its descriptor (SCM_RIGHTS) with "OK"
//     exchange claim axis=NAME              with the client's sealed command file attached (SCM_RIGHTS)
//                                           -> "OK token=<16 hex digits> ..."
//     exchange release axis=NAME token=HEX  gives the claim back
//   Axis is the 0-based index in the daemon's axes list; absent means every axis (exchange: the
//   axis name).
#pragma once

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <variant>
#include <vector>

namespace hdtorque {
class ConfigNode;
}

namespace hdtorque::ctl {

// ---- results ------------------------------------------------------------------------------------

enum class ErrorKind {
  none,       // success
  malformed,  // request not understood (syntax, unknown command or option, truncated)
  range,      // understood but a value is out of range (unknown axis, harmonic, gain, NaN, ...)
  toolong,    // request longer than max_request_bytes
  denied,     // peer credentials not allowed
  timeout,    // request not received in time
  state,      // valid, but not possible in the daemon's current state (e.g. axis faulted)
  failed,     // the daemon tried and failed (e.g. cannot open the record file)
  internal,   // a bug: an exception escaped the handler
};
const char* to_string(ErrorKind kind);
std::optional<ErrorKind> error_kind_from_string(std::string_view name);

struct CommandResult {
  ErrorKind error = ErrorKind::none;
  std::string message;  // shown to the user; for success optional ("AFC on for 2 axes")

  bool ok() const { return error == ErrorKind::none; }
  static CommandResult success(std::string msg = {}) { return {ErrorKind::none, std::move(msg)}; }
  static CommandResult fail(ErrorKind kind, std::string msg) { return {kind, std::move(msg)}; }
};

// ---- commands (already validated by parse_request) ---------------------------------------------

enum class AfcAction { on, off, reset, save };
enum class AfcKindRequest { configured, conventional, dob };  // for `afc on`
struct AfcCommand {
  AfcAction action = AfcAction::on;
  AfcKindRequest kind = AfcKindRequest::configured;
  std::optional<int> axis;
  std::string file;  // save: absolute path; empty: the axis' map file in the state directory
};

enum class ReferenceKind { constant, step, sine, gravity, eq14, configured };
struct ReferenceCommand {
  ReferenceKind kind = ReferenceKind::constant;
  // constant: value_nm. step: from_nm (nullopt = the current reference) -> value_nm at at_s seconds
  // after the command. sine: offset_nm + amplitude_nm*sin(2 pi frequency_hz t).
  // gravity: -amplitude_nm*sin(theta_m/ratio). eq14/configured: no parameters.
  double value_nm = 0.0;
  std::optional<double> from_nm;
  double at_s = 0.0;
  double amplitude_nm = 0.0;
  double frequency_hz = 0.0;
  double offset_nm = 0.0;
  double ratio = 50.0;
  std::optional<int> axis;
};

struct GainCommand {
  int harmonic = 2;  // 1..kMaxHarmonic
  double gain = 0.0; // 0..kMaxGain, finite
  std::optional<int> axis;
};

struct RecordCommand {
  bool start = true;
  std::string path;  // absolute, for start
};

struct FaultResetCommand {
  std::optional<int> axis;
};

struct TareCommand {
  std::optional<int> axis;
  int cycles = 500;  // samples averaged, 10..100000
};

struct IdentifyCommand {
  bool start = true;                // false: abort
  std::optional<int> axis;          // required for start
  std::string record_path;          // absolute, for start
  double amplitude_nm = 5.0;        // peak of the excitation table
  double bias_nm = 2.0;
  double f_lo_hz = 2.0, f_hi_hz = 250.0;
  int periods = 4;                  // measured periods (one settle period is added)
  int samples = 2000;               // samples per period N
  bool locked = true;               // locked: open loop; free: through the IMC
  int seed = 1;
  std::string excitation = "multisine";  // multisine | odd_multisine | chirp (ident/excitation.h)
};

// The torque exchange of an axis with reference.type external (docs/client-interface.md).
enum class ExchangeAction { open, claim, release };
struct ExchangeCommand {
  ExchangeAction action = ExchangeAction::open;
  std::string axis;         // the axis name
  std::uint64_t token = 0;  // release
};

// Who sent the request (SO_PEERCRED, SO_PEERGROUPS); known false when not read from a socket.
struct PeerCredentials {
  bool known = false;
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
  std::vector<gid_t> groups;  // supplementary groups
};

// File descriptors passed with a request (in: received, closed by the server after the handler)
// and to be passed with its answer (out: sent, not closed: they stay the handler's).
struct Descriptors {
  std::vector<int> in;
  std::vector<int> out;
};

// Limits parse_request enforces (the daemon checks its own, tighter ones: torque limits, the list of
// configured harmonics, the number of axes).
inline constexpr int kMaxAxis = 127;
inline constexpr int kMaxHarmonic = 64;
inline constexpr double kMaxGain = 1.0e6;
inline constexpr double kMaxTorqueNm = 1.0e4;
inline constexpr double kMaxFrequencyHz = 1.0e4;
inline constexpr double kMaxDelayS = 3600.0;
inline constexpr std::size_t kMaxPathBytes = 1024;

// ---- reports (filled by the daemon, rendered here) ---------------------------------------------

struct HarmonicStatus {
  int harmonic = 0;
  double gain = 0.0;
  double amplitude_nm = 0.0;  // |feedforward| of this harmonic = hypot(a_cos, a_sin)
  double cos_nm = 0.0;        // the adapted cosine coefficient
  double sin_nm = 0.0;        // the adapted sine coefficient
  bool frozen = false;        // stopped by the divergence guard
};

struct IdentStatus {
  std::string state = "idle";    // idle, running, ramping, done, aborted
  std::string mode;              // "locked" or "free"
  int period = 0;                // 1..periods while measuring; 0 while settling
  int periods = 0;
  bool settling = false;
  std::uint64_t samples = 0;     // recorded so far
  std::uint64_t total_samples = 0;
  std::string stop_reason;       // done: "completed"; aborted: why
  std::string record_path;
  std::string error;             // the record could not be written: why
  bool hold = false;             // zero torque after a stopped run, until `fault reset`
};

// reference.type external: the axis' torque exchange (docs/client-interface.md).
struct ExchangeStatus {
  bool active = false;           // the axis has an external reference
  std::string path;              // /dev/shm/hdtorque.<instance>.<axis>
  std::string source;            // external, held, fallback, configured
  std::uint32_t client_pid = 0;  // claim holder, 0 = none
  std::uint64_t to_held = 0, to_safe = 0, to_external = 0, accepted = 0;
  std::vector<std::pair<std::string, std::uint64_t>> rejected;  // by reason, in Reject order
  std::uint64_t slew_limited = 0;  // cycles in which a slew limit cut the client's reference or feedforward
};

struct AxisStatus {
  int index = 0;
  int node_id = 0;
  std::string name;              // from config, may be empty
  std::string nmt_state;         // "operational", "pre-operational", "stopped", "boot-up", "unknown"
  std::string cia402_state;      // "operation enabled", "switch on disabled", "fault", ...
  std::uint16_t statusword = 0;
  bool fault = false;
  std::uint16_t fault_code = 0;  // 0x603F / EMCY error code
  std::string fault_text;        // decoded, e.g. "overcurrent"
  std::string afc_kind;          // "off", "conventional", "dob"
  std::string afc_state;         // "adapting", "frozen", "off"
  std::vector<HarmonicStatus> harmonics;
  std::string reference_kind;    // "constant", "step", "sine", "gravity", "eq14"
  double reference_nm = 0.0;     // the current r
  double torque_nm = 0.0;        // the current y (sensor)
  double command_nm = 0.0;       // the current u
  double theta_m_rad = 0.0;
  double omega_m_rad_s = 0.0;
  double torque_step_nm = 0.0;   // output Nm per 0x6071 step (‰): rated · gear ratio · efficiency / 1000; 0 unknown
  double tare_nm = 0.0;          // sensor tare subtracted from y (hdtorquectl tare)
  std::optional<double> torque_actual_nm;  // 0x6077 in output Nm, with pdo.torque_actual
  std::uint64_t guard_events = 0;  // AFC freezes/resets by the divergence guard
  IdentStatus identification;
  ExchangeStatus exchange;
  std::string phase;             // the supervisor's phase: "booting", "enabling", "running", ...
  bool controlling = false;      // the control law ran in the last cycle (operation enabled, fresh TPDOs)
  std::string waiting_for;       // "" or what the service waits for, e.g. "boot-up of node 5 (no answer since 12 s)"
  std::string last_error;        // "" or the axis' most recent fault record, with its age
};

struct LatencySummary {  // microseconds
  double min_us = 0.0, avg_us = 0.0, p99_us = 0.0, max_us = 0.0;
};

struct CycleStats {
  double period_us = 0.0;
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;      // cycles whose work ended after the next wake-up time
  std::uint64_t missed_tpdos = 0;  // TPDOs not received by the deadline (all axes)
  std::uint64_t ring_drops = 0;    // telemetry samples dropped because the ring was full
  std::uint64_t bus_errors = 0;    // CAN error frames seen
  std::uint64_t tx_dropped = 0;    // sends that failed (ENOBUFS/EAGAIN)
  LatencySummary wakeup;           // wake-up lateness
  LatencySummary turnaround;       // SYNC sent -> RPDO sent
};

struct FaultRecord {
  double t_s = 0.0;          // seconds since the daemon started
  int axis = -1;             // -1: the bus / the daemon itself
  std::string source;        // "emcy", "statusword", "heartbeat", "bus-off", "tpdo-timeout", ...
  std::uint16_t code = 0;
  std::string text;
};

struct StatusReport {
  std::string daemon_state;  // "starting", "running", "fault", "stopping"
  std::string version;
  std::string interface;     // e.g. "can0"
  double uptime_s = 0.0;
  std::vector<AxisStatus> axes;
  CycleStats cycle;
  bool recording = false;
  std::string record_path;
  std::uint64_t record_rows = 0;
  std::uint64_t faults_total = 0;
  std::vector<FaultRecord> recent_faults;  // the most recent ones, oldest first
};

struct Histogram {
  std::string name;   // "wakeup_lateness", "turnaround"
  std::string unit;   // "us"
  std::vector<double> upper_edges;     // bin i counts values <= upper_edges[i] (and > edge i-1)
  std::vector<std::uint64_t> counts;   // upper_edges.size() + 1 entries; the last one: overflow
};

struct Counter {
  std::string name;
  std::uint64_t value = 0;
};

struct StatsReport {
  CycleStats cycle;
  std::vector<Histogram> histograms;
  std::vector<Counter> counters;  // anything else worth counting (per axis counters: "axis0.xxx")
};

// ---- the daemon's side --------------------------------------------------------------------------

// Implemented by hdtorqued. Called on the control server's thread (never the RT thread), one call at
// a time. A command must be validated completely before anything is applied: a request that fails
// for one axis changes no axis. Exceptions are caught and answered "ERR internal".
class ControlHandler {
 public:
  virtual ~ControlHandler();
  virtual StatusReport status_non_rt() = 0;
  virtual StatsReport stats_non_rt() = 0;
  virtual CommandResult afc_non_rt(const AfcCommand& cmd) = 0;
  virtual CommandResult reference_non_rt(const ReferenceCommand& cmd) = 0;
  virtual CommandResult gain_non_rt(const GainCommand& cmd) = 0;
  virtual CommandResult record_non_rt(const RecordCommand& cmd) = 0;
  virtual CommandResult fault_reset_non_rt(const FaultResetCommand& cmd) = 0;
  virtual CommandResult identify_non_rt(const IdentifyCommand& cmd) {
    (void)cmd;
    return CommandResult::fail(ErrorKind::state, "identification is not supported by this daemon");
  }
  virtual CommandResult tare_non_rt(const TareCommand& cmd) {
    (void)cmd;
    return CommandResult::fail(ErrorKind::state, "tare is not supported by this daemon");
  }
  virtual CommandResult exchange_non_rt(const ExchangeCommand& cmd, const PeerCredentials& peer, Descriptors& fds) {
    (void)cmd;
    (void)peer;
    (void)fds;
    return CommandResult::fail(ErrorKind::state, "the torque exchange is not served by this daemon");
  }
};

// ---- parsing and rendering (pure; used by the server, the client and tests) ---------------------

struct PingRequest {};
struct StatusRequest { bool json = false; };
struct StatsRequest { bool json = false; };
using Request = std::variant<PingRequest, StatusRequest, StatsRequest, AfcCommand, ReferenceCommand,
                             GainCommand, RecordCommand, FaultResetCommand, IdentifyCommand, ExchangeCommand,
                             TareCommand>;

struct ParseError {
  ErrorKind kind = ErrorKind::malformed;  // malformed or range
  std::string message;
};

// Parses one request line (without its '\n'). Never throws.
std::variant<Request, ParseError> parse_request(std::string_view line);

// Serves one already-read request line: parse, call the handler, render. Returns the full response
// text (payload lines + status line). Never throws.
std::string serve_request_line(std::string_view line, ControlHandler& handler);
// The same with the peer's credentials and the descriptors passed with the request and its answer.
std::string serve_request_line(std::string_view line, ControlHandler& handler, const PeerCredentials& peer,
                               Descriptors& fds);

std::string render_status_text(const StatusReport& report);
std::string render_status_json(const StatusReport& report);
std::string render_stats_text(const StatsReport& report);
std::string render_stats_json(const StatsReport& report);
// JSON string literal with escapes, e.g. "a\"b" -> "\"a\\\"b\"".
std::string json_quote(std::string_view text);

// ---- the server ---------------------------------------------------------------------------------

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

// True when a process accepts connections on the UNIX socket at `path`: a daemon is running there.
// False when there is no file, or only the socket file a killed process left behind (nobody
// accepts), which start_non_rt() replaces. Non-RT (connect, then close).
bool control_socket_in_use_non_rt(const std::string& path);

struct ServerCounters {
  std::uint64_t connections = 0;
  std::uint64_t served = 0;     // requests answered OK
  std::uint64_t errors = 0;     // requests answered ERR (any kind)
  std::uint64_t denied = 0;     // peers refused by credentials
  std::uint64_t timeouts = 0;
};

class ControlServer {
 public:
  ControlServer(ControlServerConfig config, ControlHandler& handler);
  ~ControlServer();  // stop_non_rt()
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Creates the socket (removing a stale one left by a dead daemon; refusing when another daemon
  // answers on it), applies mode and group, starts the thread. Returns an empty string on success,
  // else the reason ("control socket /run/hdtorque/hdtorqued.sock: bind: Permission denied").
  std::string start_non_rt();
  // Wakes the thread, joins it, removes the socket file. Idempotent.
  void stop_non_rt();

  bool running() const { return thread_.joinable(); }
  const ControlServerConfig& config() const { return config_; }
  ServerCounters counters() const;

 private:
  void run();
  void serve_one(int fd);

  ControlServerConfig config_;
  ControlHandler& handler_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: stop request
  std::thread thread_;
  std::atomic<std::uint64_t> connections_{0}, served_{0}, errors_{0}, denied_{0}, timeouts_{0};
};

}  // namespace hdtorque::ctl
