#include "daemon/hdtorqued/service_bus.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <thread>

#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/hdtorqued/cycle_binding.h"
#include "drivers/canopen/cob_id.h"

namespace hdtorque::daemon {

bool ServiceBus::open_sockets_non_rt() {
  // RT sees only the TPDOs; non-RT sees SDO answers, heartbeats, EMCY, error frames.
  can::CanSocketOptions rto;
  for (const auto& ax : cfg_.axes)  // TPDO1, TPDO2 (counter and/or sensor), the sensor node's TPDO
    for (const std::uint32_t cob : make_cst_pdo_layout(ax).received_cob_ids())
      rto.filters.push_back(can::CanFilter::exact(cob));
  auto r1 = can::CanSocket::open(cfg_.bus.interface, rto);
  if (!r1) {
    spdlog::critical("RT socket: {}", r1.error.message);
    return false;
  }
  rt_sock_ = std::move(r1.socket);
  can::CanSocketOptions nro;
  for (const auto& ax : cfg_.axes) {
    nro.filters.push_back(can::CanFilter::exact(canopen::sdo_tx_cob_id(ax.node_id)));
    nro.filters.push_back(can::CanFilter::exact(canopen::heartbeat_cob_id(ax.node_id)));
    nro.filters.push_back(can::CanFilter::exact(canopen::emcy_cob_id(ax.node_id)));
    if (ax.sensor_node) {
      const std::uint8_t sid = ax.sensor_node->node_id;
      nro.filters.push_back(can::CanFilter::exact(canopen::sdo_tx_cob_id(sid)));
      nro.filters.push_back(can::CanFilter::exact(canopen::heartbeat_cob_id(sid)));
      nro.filters.push_back(can::CanFilter::exact(canopen::emcy_cob_id(sid)));
    }
  }
  nro.error_mask = can::CanSocketOptions::kAllErrorClasses;
  auto r2 = can::CanSocket::open(cfg_.bus.interface, nro);
  if (!r2) {
    spdlog::critical("non-RT socket: {}", r2.error.message);
    return false;
  }
  nrt_sock_ = std::move(r2.socket);
  nrt_ = make_non_rt_io(nrt_sock_);
  rt_io_ = std::make_unique<SocketCycleIo>(rt_sock_);
  return true;
}

void ServiceBus::build_cycle_non_rt(std::vector<std::unique_ptr<AxisLaw>> laws) {
  cycle_ = std::make_unique<BusCycle>(make_bus_cycle_config_non_rt(cfg_), std::move(laws), *rt_io_, *ring_, *stats_,
                                      sources_);
}

bool ServiceBus::start_rt_thread_non_rt() {
  rt_thread_ = rt::RtThread(static_cast<std::size_t>(cfg_.rt.stack_kib) * 1024, [this] {
    rt::RtSetupConfig rc;
    rc.priority = cfg_.rt.priority;
    rc.cpu = cfg_.rt.cpu;
    rc.lock_memory = cfg_.rt.lock_memory;
    rc.prefault_stack_bytes = static_cast<std::size_t>(cfg_.rt.prefault_stack_kib) * 1024;
    rc.thread_name = "hdt-rt-" + cfg_.bus.interface;
    rc.require_realtime = cfg_.rt.require_realtime;
    const auto res = rt::apply_rt_setup_non_rt(rc);
    rt_setup_failures_ = res.failures();
    for (const auto& s : res.steps)
      if (s.ok) spdlog::info("RT setup: {}: {}", s.name, s.message);
    if (!res.all_ok() && cfg_.rt.require_realtime) {
      rt_setup_state_ = -1;
      return;
    }
    rt_setup_state_ = 1;
    cycle_->run_from_rt(rt_stop_);
  });
  while (rt_setup_state_.load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (rt_setup_state_.load() < 0) {
    spdlog::critical("real-time setup failed and rt.require_realtime is true:\n{}", rt_setup_failures_);
    rt_thread_.join();
    return false;
  }
  if (!rt_setup_failures_.empty())
    spdlog::warn("real-time setup incomplete, running without it (set rt.require_realtime to refuse):\n{}",
                 rt_setup_failures_);
  spdlog::info("cycle: {} us on {} ({} axes, bus load {:.1f} %{})", cfg_.cycle.period_us,
               cfg_.bus.interface, cfg_.axes.size(), bus_load_percent(cfg_),
               cfg_.cycle.lockstep ? ", lockstep" : "");
  return true;
}

void ServiceBus::stop_rt_loop_non_rt() {
  if (!rt_thread_.joinable()) return;
  rt_stop_ = true;
  rt_thread_.join();
}

void ServiceBus::log_stats_non_rt() const {
  const CycleStats* stats = stats_.get();
  const auto w = stats->wakeup.summary_non_rt();
  const auto t = stats->turnaround.summary_non_rt();
  spdlog::info("cycle: {} cycles, overruns {}, skipped periods {}, missed TPDOs {}, tx dropped {}, "
               "ring drops {}, bus errors {}", stats->cycles.load(), stats->overruns.load(),
               stats->skipped_periods.load(), stats->missed_tpdos.load(), stats->tx_dropped.load(),
               ring_->drops(), nrt_ ? nrt_->bus_errors.load() : 0);
  spdlog::info("wake-up lateness: {}", w.to_string());
  spdlog::info("SYNC->RPDO turnaround: {}", t.to_string());
}

}  // namespace hdtorque::daemon
