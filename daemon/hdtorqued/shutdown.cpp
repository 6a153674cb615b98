#include "daemon/hdtorqued/shutdown.h"

#include "drivers/canopen/nmt.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

namespace {
constexpr std::int64_t kMs = 1'000'000;
}  // namespace

ShutdownResult shutdown_axes_non_rt(const DaemonConfig& cfg, const std::vector<AxisShared*>& axes,
                                    canopen::FrameIo& nrt, ShutdownIo& io) {
  using Level = ShutdownIo::Level;
  ShutdownResult res;
  io.log(Level::info, "shutdown: ramping torque to zero over " + std::to_string(cfg.shutdown.ramp_ms) + " ms");
  for (AxisShared* a : axes)
    if (a->request.load() != AxisRequest::off) a->request = AxisRequest::ramp_down;
  auto wait_all = [&](auto pred, std::int64_t timeout_ns) {
    const std::int64_t t_end = io.now_ns() + timeout_ns;
    while (io.now_ns() < t_end) {
      bool ok = true;
      for (const AxisShared* a : axes)
        if (a->request.load() != AxisRequest::off && !pred(*a)) ok = false;
      if (ok) return true;
      io.sleep_ms(2);
    }
    return false;
  };
  const std::int64_t ramp_wait = (static_cast<std::int64_t>(cfg.shutdown.ramp_ms) + 500) * kMs *
                                 (cfg.cycle.lockstep ? 20 : 1);
  res.ramp_done_in_time = wait_all([](const AxisShared& a) { return a.ramp_done.load(); }, ramp_wait);
  if (!res.ramp_done_in_time) io.log(Level::warn, "shutdown: torque ramp did not finish in time");
  for (AxisShared* a : axes)
    if (a->request.load() != AxisRequest::off) a->request = AxisRequest::disable;
  res.disabled_in_time = wait_all(
      [](const AxisShared& a) {
        const auto s = cia402::decode_statusword(a.statusword.load());
        return s == cia402::State::ready_to_switch_on || s == cia402::State::switch_on_disabled ||
               s == cia402::State::fault;
      },
      (cfg.cycle.lockstep ? 5000 : 500) * kMs);
  if (!res.disabled_in_time) io.log(Level::warn, "shutdown: drive(s) did not report 'ready to switch on' in time");
  for (AxisShared* a : axes) a->request = AxisRequest::off;
  // Let the off sequence (safety.off_cycles RPDOs: zero torque, safety.off_controlword) go out, and
  // one more cycle pass, before the loop stops.
  const std::uint64_t c0 = io.cycles();
  auto sending = [&] {
    for (const AxisShared* a : axes)
      if (a->rpdos_active.load()) return true;
    return false;
  };
  const int off_wait_ms = 200 + static_cast<int>(static_cast<std::uint64_t>(cfg.safety.off_cycles) *
                                                 cfg.cycle.period_us / 1000) * (cfg.cycle.lockstep ? 20 : 1);
  for (int k = 0; k < off_wait_ms && (io.cycles() < c0 + 2 || sending()); ++k) io.sleep_ms(1);
  if (sending()) io.log(Level::warn, "shutdown: the off sequence did not end in time");
  io.stop_rt_loop();
  // NMT enter pre-operational to every node: a full transmit queue (ENOBUFS) is retried for a few
  // ms; a frame that still cannot be sent is named in the log instead of being claimed as sent.
  for (const AxisConfig& ax : cfg.axes) {
    const can::CanFrame f = canopen::encode_nmt(canopen::NmtCommand::enter_pre_operational, ax.node_id);
    bool sent = nrt.send(f);
    for (int attempt = 0; attempt < 10 && !sent; ++attempt) {
      io.sleep_ms(2);
      sent = nrt.send(f);
    }
    if (!sent) {
      ++res.nmt_unsent;
      io.log(Level::error, "shutdown: NMT enter pre-operational to node " + std::to_string(ax.node_id) +
                               " not sent: " + nrt.last_error());
    }
  }
  if (res.nmt_unsent == 0)
    io.log(Level::info, "shutdown: drives disabled, NMT pre-operational");
  else
    io.log(Level::error, "shutdown: drives disabled; NMT pre-operational not sent to " +
                             std::to_string(res.nmt_unsent) + " of " + std::to_string(cfg.axes.size()) +
                             " node(s)");
  return res;
}

}  // namespace hdtorque::daemon
