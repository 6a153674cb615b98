// ControlHandler: what the control server asks the daemon (hdtorqued implements it), and
// serve_request_line, which turns one request line into the handler's call and the rendered answer.
// Non-RT: called on the control server's thread.
#pragma once

#include <string>
#include <string_view>

#include "daemon/ctl/control_protocol.h"
#include "daemon/ctl/control_reports.h"

namespace hdtorque::ctl {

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

// Serves one already-read request line: parse, call the handler, render. Returns the full response
// text (payload lines + status line). Never throws.
std::string serve_request_line(std::string_view line, ControlHandler& handler);
// The same with the peer's credentials and the descriptors passed with the request and its answer.
std::string serve_request_line(std::string_view line, ControlHandler& handler, const PeerCredentials& peer,
                               Descriptors& fds);

}  // namespace hdtorque::ctl
