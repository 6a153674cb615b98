// serve_request_line: one request line -> the ControlHandler's call -> the rendered answer (non-RT).
#include "daemon/ctl/control_handler.h"

#include <exception>
#include <string>
#include <type_traits>
#include <variant>

#include "daemon/ctl/control_render.h"

namespace hdtorque::ctl {

ControlHandler::~ControlHandler() = default;

namespace {

std::string status_line(const CommandResult& r) {
  std::string msg = r.message;
  for (char& c : msg) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  if (r.ok()) return msg.empty() ? "OK\n" : "OK " + msg + "\n";
  return std::string("ERR ") + to_string(r.error) + " " + (msg.empty() ? "(no detail)" : msg) + "\n";
}

std::string as_payload(const std::string& body) {
  std::string out;
  out.reserve(body.size() + 64);
  std::size_t i = 0;
  while (i < body.size()) {
    auto j = body.find('\n', i);
    if (j == std::string::npos) j = body.size();
    out += '|';
    out.append(body, i, j - i);
    out += '\n';
    i = j + 1;
  }
  return out;
}

}  // namespace

std::string serve_request_line(std::string_view line, ControlHandler& handler) {
  Descriptors none;
  return serve_request_line(line, handler, PeerCredentials{}, none);
}

std::string serve_request_line(std::string_view line, ControlHandler& handler, const PeerCredentials& peer,
                               Descriptors& fds) {
  try {
    auto parsed = parse_request(line);
    if (auto* e = std::get_if<ParseError>(&parsed)) return status_line(CommandResult::fail(e->kind, e->message));
    const Request& req = std::get<Request>(parsed);
    return std::visit(
        [&](const auto& r) -> std::string {
          using T = std::decay_t<decltype(r)>;
          if constexpr (std::is_same_v<T, PingRequest>) {
            return status_line(CommandResult::success("pong"));
          } else if constexpr (std::is_same_v<T, StatusRequest>) {
            auto rep = handler.status_non_rt();
            return as_payload(r.json ? render_status_json(rep) : render_status_text(rep)) + "OK\n";
          } else if constexpr (std::is_same_v<T, StatsRequest>) {
            auto rep = handler.stats_non_rt();
            return as_payload(r.json ? render_stats_json(rep) : render_stats_text(rep)) + "OK\n";
          } else if constexpr (std::is_same_v<T, AfcCommand>) {
            return status_line(handler.afc_non_rt(r));
          } else if constexpr (std::is_same_v<T, ReferenceCommand>) {
            return status_line(handler.reference_non_rt(r));
          } else if constexpr (std::is_same_v<T, GainCommand>) {
            return status_line(handler.gain_non_rt(r));
          } else if constexpr (std::is_same_v<T, RecordCommand>) {
            return status_line(handler.record_non_rt(r));
          } else if constexpr (std::is_same_v<T, IdentifyCommand>) {
            return status_line(handler.identify_non_rt(r));
          } else if constexpr (std::is_same_v<T, ExchangeCommand>) {
            return status_line(handler.exchange_non_rt(r, peer, fds));
          } else if constexpr (std::is_same_v<T, TareCommand>) {
            return status_line(handler.tare_non_rt(r));
          } else {
            static_assert(std::is_same_v<T, FaultResetCommand>);
            return status_line(handler.fault_reset_non_rt(r));
          }
        },
        req);
  } catch (const std::exception& e) {
    return status_line(CommandResult::fail(ErrorKind::internal, std::string("handler threw: ") + e.what()));
  } catch (...) {
    return status_line(CommandResult::fail(ErrorKind::internal, "handler threw a non-standard exception"));
  }
}

}  // namespace hdtorque::ctl
