// AxisSupervisor: the supervisor's phase machine of one axis (start-up, enable, run, faults,
// heartbeat loss), without sockets, threads or a clock of its own, so that it is unit-testable.
//
// Phases (phase_name(): the text `hdtorquectl status` shows) and transitions; t = time in the phase:
//   boot        not before next_try: request off, run the start-up sequence (Actions::boot_non_rt);
//               ok -> request run, enabling; failed -> next_try = end of the attempt + 1000 ms
//               (kBootRetryNs), the request stays off
//   enabling    loop reports controlling -> running;
//               statusword fault (fresh TPDO) and t > 50 ms (kFaultDebounceNs) -> fault (below);
//               t > canopen.enable_timeout_ms -> record "enable-timeout", request off, boot with
//               next_try = now + 1000 ms;
//               otherwise request fault_reset and t > 100 ms (kFaultResetHoldNs) -> request run
//   running     statusword fault (fresh TPDO) -> fault (below);
//               not controlling, TPDOs stale and t > 100 ms (kTpdoMissingGraceNs) -> record
//               "tpdo-timeout" ("TPDOs missing", or "sensor node N: TPDOs missing" when the drive's
//               came and the sensor node's did not; the loop holds zero torque), enabling (the request
//               stays run: control resumes when measurements are back)
//   fault       read 0x603F (Actions::read_error_code_non_rt), request enable (zero torque, the
//               drive stays in Fault); resets older than fault_policy.fault_window_s are dropped;
//               on_fault = reset, the code read and in fault_policy.auto_reset_codes, and fewer
//               than max_resets resets in the window -> this reset is counted, fault_wait;
//               otherwise (a code not in the list, or unreadable, too) -> fault_held
//   fault_wait  t >= fault_policy.reset_delay_ms -> request fault_reset, enabling
//   fault_held  zero torque until a manual reset
//   lost        heartbeat lost (request off), waiting for a boot-up or the heartbeat back
//   stopped     heartbeat lost with on_heartbeat_loss = stop (request off)
//   wait_reset  heartbeat or drive back after a loss or an unexpected boot-up, with
//               on_heartbeat_return = wait (request off) until a manual reset
//   sensor_fault the axis' sensor node (axes[].sensor_node) lost its heartbeat, rebooted or sent an
//               EMCY (on_sensor_fault_non_rt, in enabling, running, fault_wait or fault_held):
//               record it, request off (the loop's off sequence: zero torque and the stop
//               controlword to the drive), until a manual reset (then boot: both nodes again)
// Events (on_heartbeat_event_non_rt), in any phase:
//   heartbeat timed out (not in boot, lost, stopped) -> record "heartbeat", request off, lost (or
//               stopped with on_heartbeat_loss = stop)
//   unexpected boot-up (reboot; or a boot-up outside boot) -> record "reboot", request off;
//               on_heartbeat_return = resume (or the axis never configured) -> boot with no retry
//               delay; wait -> wait_reset (stopped stays stopped with on_heartbeat_loss = stop,
//               wait_reset stays)
//   heartbeat back in lost -> boot when the axis was never configured or on_heartbeat_return =
//               resume (the node was put pre-operational: it is started again by the start-up);
//               otherwise wait_reset
// Manual reset (request_manual_reset(), taken by the next step_non_rt()) in fault_held,
//   fault_wait, stopped, wait_reset or sensor_fault: the window's resets are forgotten; stopped,
//   wait_reset, sensor_fault ->
//   boot; otherwise request fault_reset, enabling. In any other phase it is dropped.
// Off: every request of off that follows a request that is not off starts the loop's off sequence
//   (cycle.h: safety.off_cycles RPDOs of zero torque and safety.off_controlword, then none); once
//   the loop reports its RPDOs stopped (Inputs::rpdos_active false), or after kOffSequenceTimeoutNs
//   (the loop stalled), the next step logs it and puts the node pre-operational
//   (Actions::enter_pre_operational_non_rt). boot waits for that before it starts the sequence.
// Every transition out of running or enabling for a fault or a loss requests off or enable (zero
// torque), never run.
//
// Time: every time is CLOCK_MONOTONIC ns given by the caller (now_ns), or by a blocking action
// (the start-up sequence, the 0x603F read), which returns when it ended: times after it count from
// there. The supervisor never reads a clock.
//
// Threads: step_non_rt() and on_heartbeat_event_non_rt() only on the supervisor thread (the one
// owning the non-RT socket). A blocking action dispatches the frames it receives meanwhile, so an
// event may arrive while step_non_rt() waits in an action (of this axis or another). The *_from_any
// accessors and request_manual_reset() may be called from any thread (the control socket's).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <string>

#include "daemon/cycle/cycle.h"
#include "daemon/config/daemon_config.h"
#include "drivers/canopen/error_control.h"

namespace hdtorque::daemon {

class AxisSupervisor {
 public:
  enum class Phase : std::uint8_t { boot, enabling, running, fault_wait, fault_held, lost, stopped, wait_reset,
                                    sensor_fault };
  static const char* phase_name(Phase p);

  static constexpr std::int64_t kMs = 1'000'000;
  static constexpr std::int64_t kFaultDebounceNs = 50 * kMs;     // enabling: fault bit ignored
  static constexpr std::int64_t kFaultResetHoldNs = 100 * kMs;   // fault_reset requested this long
  static constexpr std::int64_t kBootRetryNs = 1000 * kMs;       // between start-up attempts
  static constexpr std::int64_t kTpdoMissingGraceNs = 100 * kMs; // running: stale this long
  static constexpr std::int64_t kOffSequenceTimeoutNs = 1000 * kMs; // loop's off sequence at most

  struct Config {
    std::string axis_name;
    std::uint8_t node_id = 1;
    FaultPolicyConfig faults;
    std::uint32_t enable_timeout_ms = 2000;
    std::uint32_t heartbeat_timeout_ms = 350;  // only for the log line
    std::uint8_t sensor_node_id = 0;           // axes[].sensor_node (0: none), for the log line
  };
  static Config config_for(const DaemonConfig& cfg, std::size_t axis);

  // What the RT loop reports (AxisShared), read once per step.
  struct Inputs {
    std::uint16_t statusword = 0;
    bool tpdo_seen = false;
    bool stale = true;
    bool controlling = false;
    bool rpdos_active = false;  // the loop still sends RPDOs (request not off, or its off sequence)
    bool sensor_missing = false;  // the sensor node's TPDO was what the latest cycle missed
    static Inputs from(const AxisShared& sh);
  };

  struct State {
    Phase phase = Phase::boot;
    std::int64_t phase_since = 0;      // when the phase was entered
    std::int64_t next_try = 0;         // boot: next start-up attempt not before this
    std::deque<std::int64_t> resets;   // times of automatic fault resets in the window
    AxisRequest request = AxisRequest::off;  // the last request set
    bool booted_once = false;          // a start-up sequence has succeeded
    bool pre_op_pending = false;       // off requested after RPDOs: pre-operational once they stop
    std::int64_t off_since = 0;        // when that off was requested
  };

  enum class LogLevel : std::uint8_t { info, warn, error };
  struct BootResult {
    bool ok = false;
    std::int64_t done_ns = 0;  // when the sequence ended
  };
  struct ErrorCodeResult {
    std::int64_t done_ns = 0;  // when the read ended
    bool ok = false;           // 0x603F was read
    std::uint16_t code = 0;
  };

  // The side effects. Service does them on the bus; tests record them.
  class Actions {
   public:
    virtual ~Actions() = default;
    // The start-up sequence (blocking: NMT, SDOs, seconds). Logs and records its own failure.
    virtual BootResult boot_non_rt() = 0;
    // Reads 0x603F (blocking, SDO), logs it and records the "statusword" fault; returns when done.
    virtual ErrorCodeResult read_error_code_non_rt() = 0;
    // NMT enter pre-operational to the node (non-blocking send; logs a failure).
    virtual void enter_pre_operational_non_rt() = 0;
    virtual void set_request(AxisRequest r) = 0;
    virtual void record_fault(const std::string& source, std::uint16_t code, const std::string& text) = 0;
    virtual void log(LogLevel level, const std::string& line) = 0;
  };

  AxisSupervisor(Config cfg, Actions& actions);

  void step_non_rt(std::int64_t now_ns, const Inputs& in);
  void on_heartbeat_event_non_rt(std::int64_t now_ns, canopen::HeartbeatConsumer::Event ev);
  void request_manual_reset() { manual_reset_ = true; }
  // The axis' sensor node failed (heartbeat lost, unexpected boot-up, EMCY): `source` and `text`
  // for the fault record ("sensor node 5: heartbeat lost"); -> sensor_fault (see above).
  void on_sensor_fault_non_rt(std::int64_t now_ns, const std::string& source, std::uint16_t code,
                              const std::string& text);

  const State& state() const { return s_; }
  const Config& config() const { return cfg_; }
  Phase phase_from_any() const { return phase_atomic_.load(); }
  std::int64_t phase_since_from_any() const { return phase_since_atomic_.load(); }  // when it was entered
  std::uint64_t reboots_from_any() const { return reboots_.load(); }
  std::uint64_t heartbeat_losses_from_any() const { return heartbeat_losses_.load(); }

 private:
  void enter(Phase p, std::int64_t now_ns);
  void request(AxisRequest r);
  void enter_fault(const ErrorCodeResult& r);
  void after_return(std::int64_t now_ns);  // heartbeat / drive back: boot or wait_reset

  Config cfg_;
  Actions& act_;
  std::string prefix_;  // "axis NAME (node N): "
  State s_;
  std::int64_t now_ = 0;  // of the current step or event
  std::atomic<bool> manual_reset_{false};
  std::atomic<Phase> phase_atomic_{Phase::boot};
  std::atomic<std::int64_t> phase_since_atomic_{0};
  std::atomic<std::uint64_t> reboots_{0}, heartbeat_losses_{0};
};

}  // namespace hdtorque::daemon
