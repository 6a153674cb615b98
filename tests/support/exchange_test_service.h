// A stand-in for hdtorqued's side of the torque exchange in tests: one axis' sealed state file, its
// ExternalReference (the claim logic of the service) and a real control socket serving the
// `exchange open|claim|release` requests through serve_exchange_request_non_rt, exactly as the
// service does. The test plays the RT side on `x`.
#pragma once

#include <cstdlib>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "daemon/ctl/control_server.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/law/external_reference.h"

namespace hdtorque::test {

namespace ex = hdtorque::exchange;

// The service side of one axis: its sealed state file, its ExternalReference, and a control socket
// that serves `exchange ...` requests exactly as hdtorqued does. HDTORQUE_SOCKET points at it, so
// clients (and forked or spawned children) find it.
struct Handler : hdtorque::ctl::ControlHandler {
  std::string axis;
  hdtorque::daemon::ExternalReference* x = nullptr;
  const ex::ExchangeSegment* state = nullptr;
  hdtorque::daemon::ExternalReferenceConfig xc;
  hdtorque::ctl::StatusReport status_non_rt() override { return {}; }
  hdtorque::ctl::StatsReport stats_non_rt() override { return {}; }
  hdtorque::ctl::CommandResult afc_non_rt(const hdtorque::ctl::AfcCommand&) override { return {}; }
  hdtorque::ctl::CommandResult reference_non_rt(const hdtorque::ctl::ReferenceCommand&) override { return {}; }
  hdtorque::ctl::CommandResult gain_non_rt(const hdtorque::ctl::GainCommand&) override { return {}; }
  hdtorque::ctl::CommandResult record_non_rt(const hdtorque::ctl::RecordCommand&) override { return {}; }
  hdtorque::ctl::CommandResult fault_reset_non_rt(const hdtorque::ctl::FaultResetCommand&) override { return {}; }
  hdtorque::ctl::CommandResult exchange_non_rt(const hdtorque::ctl::ExchangeCommand& cmd,
                                               const hdtorque::ctl::PeerCredentials& peer,
                                               hdtorque::ctl::Descriptors& fds) override {
    if (cmd.axis != axis) return hdtorque::ctl::CommandResult::fail(hdtorque::ctl::ErrorKind::range, "no axis");
    return hdtorque::daemon::serve_exchange_request_non_rt(cmd, peer, fds, *x, *state, xc);
  }
};

struct ExchangeService {
  ex::SegmentResult seg;
  std::unique_ptr<hdtorque::daemon::ExternalReference> x;
  Handler handler;
  std::unique_ptr<hdtorque::ctl::ControlServer> server;
  std::string socket_path;

  // socket_path "" = /tmp/hdt-exch-<instance>.sock, and HDTORQUE_SOCKET set to it.
  ExchangeService(const std::string& instance, ex::FreshnessConfig fc, std::uint32_t lease_cycles,
                  const std::string& socket = "", const std::string& axis = "axis0") {
    ex::SegmentConfig c;
    c.instance = instance;
    c.axis = axis;
    handler.axis = axis;
    c.lock_memory = false;
    seg = ex::create_segment_non_rt(c);
    if (!seg.ok) return;
    x = std::make_unique<hdtorque::daemon::ExternalReference>(seg.segment.get(), fc, 10.0);
    x->set_claim_policy_non_rt(lease_cycles, false);
    handler.x = x.get();
    handler.state = &seg.segment;
    hdtorque::ctl::ControlServerConfig sc;
    socket_path = socket.empty() ? "/tmp/hdt-exch-" + instance + ".sock" : socket;
    sc.socket_path = socket_path;
    sc.io_timeout_ms = 3000;
    server = std::make_unique<hdtorque::ctl::ControlServer>(sc, handler);
    const std::string e = server->start_non_rt();
    if (!e.empty()) ADD_FAILURE() << e;
    if (socket.empty()) ::setenv("HDTORQUE_SOCKET", socket_path.c_str(), 1);
  }
  ~ExchangeService() {
    if (server) server->stop_non_rt();
    ::unsetenv("HDTORQUE_SOCKET");
  }
};

}  // namespace hdtorque::test
