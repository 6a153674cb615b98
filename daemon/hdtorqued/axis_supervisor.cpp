#include "daemon/hdtorqued/axis_supervisor.h"

#include <cstdio>
#include <utility>

#include "drivers/cia402/cia402.h"

namespace hdtorque::daemon {

const char* AxisSupervisor::phase_name(Phase p) {
  switch (p) {
    case Phase::boot: return "booting";
    case Phase::enabling: return "enabling";
    case Phase::running: return "running";
    case Phase::fault_wait: return "fault (reset pending)";
    case Phase::fault_held: return "fault (held at zero torque)";
    case Phase::lost: return "heartbeat lost (waiting for boot-up)";
    case Phase::stopped: return "stopped";
    case Phase::wait_reset: return "heartbeat back (waiting for fault reset)";
    case Phase::sensor_fault: return "sensor node fault (waiting for fault reset)";
  }
  return "?";
}

AxisSupervisor::Config AxisSupervisor::config_for(const DaemonConfig& cfg, std::size_t axis) {
  Config c;
  c.axis_name = cfg.axes[axis].name;
  c.node_id = cfg.axes[axis].node_id;
  c.faults = cfg.faults;
  c.enable_timeout_ms = cfg.canopen.enable_timeout_ms;
  c.heartbeat_timeout_ms = cfg.canopen.heartbeat_timeout_ms;
  if (cfg.axes[axis].sensor_node) c.sensor_node_id = cfg.axes[axis].sensor_node->node_id;
  return c;
}

AxisSupervisor::Inputs AxisSupervisor::Inputs::from(const AxisShared& sh) {
  Inputs in;
  in.statusword = sh.statusword.load();
  in.tpdo_seen = sh.tpdo_seen.load();
  in.stale = sh.stale.load();
  in.controlling = sh.controlling.load();
  in.rpdos_active = sh.rpdos_active.load();
  in.sensor_missing = sh.sensor_missing.load();
  return in;
}

AxisSupervisor::AxisSupervisor(Config cfg, Actions& actions)
    : cfg_(std::move(cfg)),
      act_(actions),
      prefix_("axis " + cfg_.axis_name + " (node " + std::to_string(cfg_.node_id) + "): ") {}

void AxisSupervisor::enter(Phase p, std::int64_t now_ns) {
  if (s_.phase != p)
    act_.log(LogLevel::info, prefix_ + phase_name(s_.phase) + " -> " + phase_name(p));
  s_.phase = p;
  phase_atomic_ = p;
  s_.phase_since = now_ns;
  phase_since_atomic_ = now_ns;
}

void AxisSupervisor::request(AxisRequest r) {
  if (r == AxisRequest::off && s_.request != AxisRequest::off) {
    s_.pre_op_pending = true;
    s_.off_since = now_;
  } else if (r != AxisRequest::off) {
    s_.pre_op_pending = false;  // sending RPDOs again: the node must stay operational
  }
  s_.request = r;
  act_.set_request(r);
}

void AxisSupervisor::step_non_rt(std::int64_t now, const Inputs& in) {
  const bool sw_fresh = in.tpdo_seen && !in.stale;
  const bool sw_fault = sw_fresh && (in.statusword & cia402::kSwFault) != 0;
  now_ = now;

  if (s_.pre_op_pending) {
    const bool timed_out = now - s_.off_since > kOffSequenceTimeoutNs;
    if (in.rpdos_active && !timed_out) {
      if (s_.phase == Phase::boot) return;  // the start-up waits for the off sequence
    } else {
      s_.pre_op_pending = false;
      if (timed_out && in.rpdos_active)
        act_.log(LogLevel::warn, prefix_ + "the loop's off sequence did not end within " +
                                     std::to_string(kOffSequenceTimeoutNs / kMs) + " ms: NMT enter pre-operational");
      else
        act_.log(LogLevel::info, prefix_ + "zero torque and stop sent, RPDOs stopped: NMT enter pre-operational");
      act_.enter_pre_operational_non_rt();
    }
  }

  if (manual_reset_.exchange(false) &&
      (s_.phase == Phase::fault_held || s_.phase == Phase::fault_wait || s_.phase == Phase::stopped ||
       s_.phase == Phase::wait_reset || s_.phase == Phase::sensor_fault)) {
    s_.resets.clear();
    if (s_.phase == Phase::stopped || s_.phase == Phase::wait_reset || s_.phase == Phase::sensor_fault) {
      enter(Phase::boot, now);
      s_.next_try = 0;
      return;
    }
    request(AxisRequest::fault_reset);
    enter(Phase::enabling, now);
    return;
  }

  switch (s_.phase) {
    case Phase::boot: {
      if (now < s_.next_try) return;
      request(AxisRequest::off);
      const BootResult r = act_.boot_non_rt();
      if (r.ok) {
        s_.booted_once = true;
        request(AxisRequest::run);
        enter(Phase::enabling, r.done_ns);
      } else {
        s_.next_try = r.done_ns + kBootRetryNs;
      }
      return;
    }
    case Phase::enabling:
      if (in.controlling) {
        enter(Phase::running, now);
        return;
      }
      if (sw_fault && now - s_.phase_since > kFaultDebounceNs) {
        enter_fault(act_.read_error_code_non_rt());
        return;
      }
      // The timeout before the end of the fault-reset hold: a step late enough for both (the loop
      // was blocked in another axis' start-up) must not request run on its way to off.
      if (now - s_.phase_since > static_cast<std::int64_t>(cfg_.enable_timeout_ms) * kMs) {
        char sw[8];
        std::snprintf(sw, sizeof sw, "%04X", static_cast<unsigned>(in.statusword));
        act_.log(LogLevel::error, prefix_ + "not operation enabled within " +
                                      std::to_string(cfg_.enable_timeout_ms) + " ms (statusword 0x" + sw +
                                      ", " + cia402::state_name(cia402::decode_statusword(in.statusword)) +
                                      (in.tpdo_seen ? "" : ", no TPDO received") + ")");
        act_.record_fault("enable-timeout", 0, "enable timeout");
        request(AxisRequest::off);
        enter(Phase::boot, now);
        s_.next_try = now + kBootRetryNs;
        return;
      }
      if (s_.request == AxisRequest::fault_reset && now - s_.phase_since > kFaultResetHoldNs)
        request(AxisRequest::run);
      return;
    case Phase::running:
      if (sw_fault) {
        enter_fault(act_.read_error_code_non_rt());
      } else if (!in.controlling && in.stale && now - s_.phase_since > kTpdoMissingGraceNs) {
        // TPDOs stopped while the heartbeat still runs: the loop holds zero torque.
        const std::string what = in.sensor_missing && cfg_.sensor_node_id != 0
                                     ? "sensor node " + std::to_string(cfg_.sensor_node_id) + ": TPDOs missing"
                                     : std::string("TPDOs missing");
        act_.log(LogLevel::warn, prefix_ + what + ", torque at zero");
        act_.record_fault("tpdo-timeout", 0, what);
        enter(Phase::enabling, now);
      }
      return;
    case Phase::fault_wait:
      if (now - s_.phase_since >= static_cast<std::int64_t>(cfg_.faults.reset_delay_ms) * kMs) {
        act_.log(LogLevel::info, prefix_ + "fault reset");
        request(AxisRequest::fault_reset);
        enter(Phase::enabling, now);
      }
      return;
    case Phase::fault_held:
    case Phase::lost:
    case Phase::stopped:
    case Phase::wait_reset:
    case Phase::sensor_fault:
      return;
  }
}

void AxisSupervisor::on_sensor_fault_non_rt(std::int64_t now, const std::string& source, std::uint16_t code,
                                            const std::string& text) {
  now_ = now;
  if (s_.phase != Phase::enabling && s_.phase != Phase::running && s_.phase != Phase::fault_wait &&
      s_.phase != Phase::fault_held)
    return;  // not configured, or already off
  act_.log(LogLevel::error, prefix_ + text + ": zero torque, drive stopped; `hdtorquectl fault reset` to "
                                      "re-configure both nodes");
  act_.record_fault(source, code, text);
  request(AxisRequest::off);  // the loop's off sequence tells the drive
  enter(Phase::sensor_fault, now);
}

void AxisSupervisor::enter_fault(const ErrorCodeResult& r) {
  const std::int64_t now = r.done_ns;
  now_ = now;
  request(AxisRequest::enable);  // zero torque; the drive stays in Fault until reset
  const auto window = static_cast<std::int64_t>(cfg_.faults.fault_window_s * 1e9);
  while (!s_.resets.empty() && now - s_.resets.front() > window) s_.resets.pop_front();
  const bool resettable = r.ok && cfg_.faults.auto_resets(r.code);
  if (cfg_.faults.on_fault == FaultAction::reset && resettable && s_.resets.size() < cfg_.faults.max_resets) {
    s_.resets.push_back(now);
    enter(Phase::fault_wait, now);
  } else {
    char why[96];
    if (cfg_.faults.on_fault == FaultAction::stop)
      std::snprintf(why, sizeof why, "fault_policy.on_fault = stop");
    else if (!r.ok)
      std::snprintf(why, sizeof why, "error code unreadable");
    else if (!resettable)
      std::snprintf(why, sizeof why, "error code 0x%04X not in fault_policy.auto_reset_codes",
                    static_cast<unsigned>(r.code));
    else
      std::snprintf(why, sizeof why, "too many resets in the window");
    act_.log(LogLevel::error, prefix_ + "fault held at zero torque (" + why + "); `hdtorquectl fault reset` to retry");
    enter(Phase::fault_held, now);
  }
}

void AxisSupervisor::after_return(std::int64_t now) {
  if (!s_.booted_once || cfg_.faults.on_heartbeat_return == FaultPolicyConfig::OnReturn::resume) {
    enter(Phase::boot, now);
    s_.next_try = 0;
  } else {
    act_.log(LogLevel::error, prefix_ + "held at zero torque (fault_policy.on_heartbeat_return = wait); "
                                        "`hdtorquectl fault reset` to re-configure and enable");
    enter(Phase::wait_reset, now);
  }
}

void AxisSupervisor::on_heartbeat_event_non_rt(std::int64_t now, canopen::HeartbeatConsumer::Event ev) {
  using E = canopen::HeartbeatConsumer::Event;
  now_ = now;
  if (ev == E::timed_out) {
    // Only a configured axis can lose its heartbeat; during start-up the sequence has its own
    // timeouts.
    if (s_.phase == Phase::boot || s_.phase == Phase::lost || s_.phase == Phase::stopped) return;
    ++heartbeat_losses_;
    act_.log(LogLevel::error, prefix_ + "heartbeat lost (none for " + std::to_string(cfg_.heartbeat_timeout_ms) +
                                  " ms): zero torque");
    act_.record_fault("heartbeat", 0x8130, "heartbeat lost");
    request(AxisRequest::off);
    enter(cfg_.faults.on_heartbeat_loss == FaultAction::stop ? Phase::stopped : Phase::lost, now);
  } else if (ev == E::rebooted || (ev == E::boot_up && s_.phase != Phase::boot)) {
    ++reboots_;
    act_.log(LogLevel::error, prefix_ + "drive rebooted (unexpected boot-up): zero torque");
    act_.record_fault("reboot", 0, "unexpected boot-up");
    request(AxisRequest::off);
    if (s_.phase == Phase::boot) {
      s_.next_try = 0;  // configure it again at once
    } else if (s_.phase == Phase::wait_reset) {
      // stays: a manual reset re-configures it
    } else if (s_.phase != Phase::stopped || cfg_.faults.on_heartbeat_loss == FaultAction::reset) {
      after_return(now);
    }
  } else if (ev == E::recovered) {
    act_.log(LogLevel::warn, prefix_ + "heartbeat back");
    // Back without a boot-up: the node was put pre-operational after the loss; the start-up
    // starts it again (or a manual reset does, with on_heartbeat_return = wait).
    if (s_.phase == Phase::lost) after_return(now);
  }
}

}  // namespace hdtorque::daemon
