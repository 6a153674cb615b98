// The control socket's protocol: the requests hdtorquectl sends (one line each), the commands
// they parse into, the results the daemon answers with, and the parser (pure, non-RT; used by the
// server, the client and tests). The server is control_server.h, the reports control_reports.h.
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

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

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

// ---- requests -----------------------------------------------------------------------------------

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

}  // namespace hdtorque::ctl
