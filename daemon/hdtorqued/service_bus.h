// ServiceBus: hdtorqued's bus — its two CAN sockets (RT: the axes' TPDOs; non-RT: SDO answers,
// heartbeats, EMCY, error frames), the BusCycle on the RT socket with its telemetry ring and
// statistics, and the RT thread with its set-up state.
//
// Threads: open_sockets_non_rt(), build_cycle_non_rt(), start_rt_thread_non_rt() and
// stop_rt_loop_non_rt() on the supervisor thread (the caller of Service::run), in that order; the
// non-RT socket (nrt()) is the supervisor's. The RT thread runs BusCycle::run_from_rt and sees only
// BusCycle (AxisShared, CycleStats). cycle(), stats(), ring() and bus_errors_from_any() may be read
// from any thread once built (atomics). No mutex: what other threads read is atomic.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "daemon/cycle/cycle.h"
#include "daemon/config/daemon_config.h"
#include "daemon/hdtorqued/socket_io.h"
#include "daemon/rt/rt_setup.h"
#include "drivers/can/can_socket.h"

namespace hdtorque::daemon {

class ServiceBus {
 public:
  explicit ServiceBus(const DaemonConfig& config) : cfg_(config) {}
  ServiceBus(const ServiceBus&) = delete;
  ServiceBus& operator=(const ServiceBus&) = delete;

  // RT socket (kernel filter: the axes' TPDOs) and non-RT socket (SDO answers, heartbeats, EMCY,
  // error frames). false: logged, run() returns 1.
  bool open_sockets_non_rt();
  // Each axis' reference source (in cfg.axes order; nullptr: none), bound next to its law by
  // AxisRuntimes::build_non_rt before the cycle is built; each outlives the cycle (its law's).
  void bind_reference_sources_non_rt(std::vector<ReferenceSource*> sources) { sources_ = std::move(sources); }
  // The BusCycle of `laws` (one per axis, in cfg.axes order) and the bound reference sources on
  // the RT socket.
  void build_cycle_non_rt(std::vector<std::unique_ptr<AxisLaw>> laws);
  // The RT thread (RT set-up, then BusCycle::run_from_rt); returns once the set-up is done.
  // false: refused (rt.require_realtime), logged, the thread joined.
  bool start_rt_thread_non_rt();
  // Stops the RT loop and joins its thread (no-op when it is not running).
  void stop_rt_loop_non_rt();
  // The periodic statistics lines of the log.
  void log_stats_non_rt() const;

  BusCycle& cycle() { return *cycle_; }
  AxisShared& shared(std::size_t i) { return cycle_->axis(i); }
  canopen::SocketFrameIo& nrt() { return *nrt_; }
  TelemetryRing& ring() { return *ring_; }
  const CycleStats& stats() const { return *stats_; }
  std::uint64_t bus_errors_from_any() const { return nrt_ ? nrt_->bus_errors.load() : 0; }

 private:
  const DaemonConfig& cfg_;
  can::CanSocket rt_sock_, nrt_sock_;
  std::unique_ptr<canopen::SocketFrameIo> nrt_;
  std::unique_ptr<SocketCycleIo> rt_io_;
  std::unique_ptr<TelemetryRing> ring_ = std::make_unique<TelemetryRing>();
  std::unique_ptr<CycleStats> stats_ = std::make_unique<CycleStats>();
  std::vector<ReferenceSource*> sources_;
  std::unique_ptr<BusCycle> cycle_;
  rt::RtThread rt_thread_;  // rt.stack_kib of stack, signals blocked (rt_setup.h)
  std::atomic<bool> rt_stop_{false};
  std::atomic<int> rt_setup_state_{0};  // 0 pending, 1 ok/degraded, -1 refused
  std::string rt_setup_failures_;
};

}  // namespace hdtorque::daemon
