// hdtorque-ctl-bench: what one hdtorquectl request costs the daemon (non-RT side only).
//   ControlParse*       parse_request of typical lines
//   ControlRender*      status text/JSON for a two-axis report
//   ControlSocketRoundTrip*  connect + request + response + close over a real UNIX socket against
//                       a ControlServer whose handler answers immediately (no daemon behind it)
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "daemon/ctl/control_client.h"
#include "daemon/ctl/control_render.h"
#include "daemon/ctl/control_server.h"

namespace {

using namespace hdtorque::ctl;

StatusReport two_axes() {
  StatusReport r;
  r.daemon_state = "running";
  r.version = "0.1.0";
  r.interface = "can0";
  r.cycle.period_us = 1000;
  for (int i = 0; i < 2; ++i) {
    AxisStatus a;
    a.index = i;
    a.node_id = i + 1;
    a.name = "joint" + std::to_string(i + 1);
    a.nmt_state = "operational";
    a.cia402_state = "operation enabled";
    a.afc_kind = "dob";
    a.afc_state = "adapting";
    a.harmonics = {{2, 100, 0.5, 0.3, 0.4, false}, {4, 100, 0.1, 0.06, 0.08, false}};
    a.reference_kind = "gravity";
    r.axes.push_back(a);
  }
  return r;
}

class InstantHandler : public ControlHandler {
 public:
  StatusReport status_non_rt() override { return report; }
  StatsReport stats_non_rt() override { return {}; }
  CommandResult afc_non_rt(const AfcCommand&) override { return CommandResult::success(); }
  CommandResult reference_non_rt(const ReferenceCommand&) override { return CommandResult::success(); }
  CommandResult gain_non_rt(const GainCommand&) override { return CommandResult::success(); }
  CommandResult record_non_rt(const RecordCommand&) override { return CommandResult::success(); }
  CommandResult fault_reset_non_rt(const FaultResetCommand&) override { return CommandResult::success(); }
  StatusReport report = two_axes();
};

void ControlParseReferenceSine(benchmark::State& state) {
  for (auto _ : state) {
    auto r = parse_request("reference sine amplitude_nm=2 frequency_hz=1.5 offset_nm=0.5 axis=1");
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(ControlParseReferenceSine);

void ControlRenderStatusText(benchmark::State& state) {
  const auto rep = two_axes();
  for (auto _ : state) benchmark::DoNotOptimize(render_status_text(rep));
}
BENCHMARK(ControlRenderStatusText);

void ControlRenderStatusJson(benchmark::State& state) {
  const auto rep = two_axes();
  for (auto _ : state) benchmark::DoNotOptimize(render_status_json(rep));
}
BENCHMARK(ControlRenderStatusJson);

void round_trip(benchmark::State& state, const std::string& line) {
  char dir[] = "/tmp/hdt-ctl-bench-XXXXXX";
  if (::mkdtemp(dir) == nullptr) {
    state.SkipWithError("mkdtemp failed");
    return;
  }
  InstantHandler handler;
  ControlServerConfig cfg;
  cfg.socket_path = std::string(dir) + "/ctl.sock";
  ControlServer server(cfg, handler);
  if (auto err = server.start_non_rt(); !err.empty()) {
    state.SkipWithError(err.c_str());
    return;
  }
  for (auto _ : state) {
    auto r = send_request(cfg.socket_path, line, 5000);
    if (r.outcome != ClientOutcome::ok) state.SkipWithError(r.message.c_str());
    benchmark::DoNotOptimize(r);
  }
  server.stop_non_rt();
  ::rmdir(dir);
}
void ControlSocketRoundTripPing(benchmark::State& state) { round_trip(state, "ping"); }
void ControlSocketRoundTripGain(benchmark::State& state) { round_trip(state, "gain 2 100"); }
void ControlSocketRoundTripStatusJson(benchmark::State& state) { round_trip(state, "status json"); }
BENCHMARK(ControlSocketRoundTripPing)->Unit(benchmark::kMicrosecond);
BENCHMARK(ControlSocketRoundTripGain)->Unit(benchmark::kMicrosecond);
BENCHMARK(ControlSocketRoundTripStatusJson)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
