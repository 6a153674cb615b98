// IdentRun: the RT side of an identification run on one axis (measuring the actuator's own
// u -> y response through the CAN loop), embedded in TorqueLaw; the non-RT side (the service's
// `identify` handler) designs the excitation and writes the record.
//
// Handover (no allocation, lock or syscall on the RT thread):
//   non-RT   builds an IdentPlan: the excitation table (one period of N samples), the limits and a
//            record buffer of total_samples = (settle + periods)·N entries per signal, allocated
//            before the hand-over; TorqueLaw::prepare_identification_non_rt() stores the plan's
//            address (release) and returns the LawCommand ident_start for the axis' command ring.
//   RT       ident_start takes the plan (acquire). From then on the RT side only reads the table
//            and writes record[i] for sample i (single writer); progress (state, samples done,
//            stop reason) is published through atomics; when the run has ended (ramp finished)
//            finished_id = plan.id is stored with release: the RT side never touches the plan again,
//            and the non-RT side may read the record and free the plan.
//
// Per cycle i = 0 .. total_samples−1 of the run (the cycle in which the command is sent):
//   e_i = table[i mod N]
//   locked:  u_i = sat(bias + e_i, ±limit)           open loop (the output is held still, the plant
//            is stable: the applied command is the input and y the response of P alone)
//   free:    r_i = bias + e_i through the IMC with AFC off, u_i = the controller's command
//            (the load moves: open loop would let it drift; the fit then sees the loop's u and y)
//   record:  excitation_nm[i] = e_i, u_nm[i] = u_i (the saturated command sent in cycle i),
//            y_nm[i] = the sensor torque received in cycle i (before u_i is computed),
//            saturated[i] = 1 when u_i was clamped (locked: |bias + e_i| > limit; free: the
//            controller's saturation flag)
//   A TPDO missed in cycle i (the cycle's max_missed_tpdos not yet exceeded): the sample is still
//   taken on time with y_nm[i] = the last y (held); more than `max_missed` in a row stop the run.
// Stops (reason in to_string(IdentStop)), checked every cycle of the run:
//   abort requested (identify abort), the cycle stopped control (drive fault, drive left operation
//   enabled, request no longer run, TPDOs stale: the torque is already zero, no ramp), |y| >
//   max_output_nm, saturated samples after the settle periods more than max_saturation_share ×
//   (periods·N) (so the stop comes as soon as the whole run could no longer stay below the share),
//   more than max_missed consecutive missed TPDOs, a non-finite y; locked only (the motion guard: the
//   output should not move): |ω_m| > max_speed_rad_s, or |θ_m − θ_m at sample 0| > max_travel_rad
//   (motor side, from the law's angle estimator; non-finite θ or ω count as exceeded).
// Ramp (after completion and after every stop while the loop still controls): from the last command
// u_s linearly to bias over ceil(ramp_cycles / 2) cycles, then from bias linearly to 0 over the rest
// of ramp_cycles; the last ramp cycle sends 0. A motion-guard stop ramps from u_s straight to 0 over
// ramp_cycles (a bias would keep driving a moving output). Then state done (completed) or aborted.
// What follows is TorqueLaw's rule (torque_law.h): after completion the law is reset and runs
// its reference again with the AFC mode it had before; after a stop the axis holds zero torque
// (operation enabled, law reset) until `fault reset` or the next identification.
#pragma once

#include <atomic>
#include <cstdint>
#include <vector>

#include "daemon/cycle/axis_law.h"

namespace hdtorque::daemon {

enum class IdentMode : std::uint8_t { locked, free };
enum class IdentState : std::uint8_t { idle, running, ramping, done, aborted };
enum class IdentStop : std::uint8_t {
  none,
  completed,
  abort_requested,
  drive_fault,
  drive_not_enabled,
  request_changed,   // the supervisor no longer requests run (heartbeat loss, shutdown, ...)
  tpdo_stale,        // the cycle's max_missed_tpdos exceeded: it went to zero torque
  tpdo_missed,       // more than the run's max_missed TPDOs in a row
  output_limit,      // |y| > max_output_nm
  saturation,        // saturated share above max_saturation_share
  non_finite,
  invalid_plan,      // empty table or record buffers shorter than the run (a bug of the caller)
  motion_speed,      // locked: |motor speed| > max_speed_rad_s (the output is not locked)
  motion_travel,     // locked: |motor angle travelled since sample 0| > max_travel_rad
};
const char* to_string(IdentState s);
const char* to_string(IdentStop s);
const char* to_string(IdentMode m);

// Prepared non-RT; during a run the RT side reads the configuration and writes the record arrays.
struct IdentPlan {
  std::uint64_t id = 0;                // non-zero, unique per run of the axis
  IdentMode mode = IdentMode::locked;
  std::vector<double> table;           // one period, N = table.size() samples
  std::size_t settle_samples = 0;      // settle periods · N (not judged for saturation)
  std::size_t total_samples = 0;       // (settle + periods) · N
  double bias_nm = 0.0;
  double limit_nm = 0.0;               // the axis' torque limit
  double max_output_nm = 0.0;          // |y| above this stops the run
  double max_saturation_share = 0.01;
  std::uint32_t ramp_cycles = 200;
  std::uint32_t max_missed = 3;
  // Motion guard, mode locked only (motor side, rad/s and rad; infinity: no limit).
  double max_speed_rad_s = 10.0;
  double max_travel_rad = 0.5;
  // The record, total_samples entries each (allocate_record_non_rt()).
  std::vector<double> excitation_nm, u_nm, y_nm;
  std::vector<std::uint8_t> saturated;

  void allocate_record_non_rt();
};

class IdentRun {
 public:
  struct Step {
    double u_nm = 0.0;     // the command to send this cycle
    bool ended = false;    // the run ended in this cycle (ramp done, or stopped without control)
  };

  // RT: begins the run of `plan` (nullptr: ignored); a run already active is replaced only when
  // it has ended.
  void start_from_rt(IdentPlan* plan) noexcept;
  // RT: the stop request of `identify abort` (taken by the next step).
  void abort_from_rt() noexcept;
  // RT: the cycle's report; stops the run when the cycle no longer controls (ended, torque zero).
  Step on_cycle_from_rt(const LawInput& info) noexcept;
  // RT: the command of this cycle. y: the measurement (held on a missed TPDO, fresh = false);
  // u_free / sat_free: the controller's command and saturation for mode free (ignored when locked);
  // theta / omega: the motor angle and speed of the law's estimator (the motion guard, locked).
  Step step_from_rt(double y_nm, bool fresh, double u_free, bool sat_free, double theta_m_rad = 0.0,
                    double omega_m_rad_s = 0.0) noexcept;
  // RT: the reference for mode free in this cycle (bias + e_i), valid while running.
  double reference_from_rt() const noexcept;

  bool active_from_rt() const noexcept { return st_ == IdentState::running || st_ == IdentState::ramping; }
  bool running_from_rt() const noexcept { return st_ == IdentState::running; }
  IdentMode mode_from_rt() const noexcept { return plan_ ? plan_->mode : IdentMode::locked; }

  // Any thread.
  IdentState state_from_any() const noexcept { return state_.load(std::memory_order_acquire); }
  IdentStop stop_from_any() const noexcept { return stop_.load(std::memory_order_acquire); }
  std::size_t samples_from_any() const noexcept { return samples_.load(std::memory_order_acquire); }
  std::uint64_t missed_from_any() const noexcept { return missed_total_.load(std::memory_order_relaxed); }
  // The value that tripped a motion-guard stop (|ω| in rad/s or |Δθ| in rad; 0 for other stops),
  // valid once stop_from_any() is motion_speed or motion_travel.
  double stop_value_from_any() const noexcept { return stop_value_.load(std::memory_order_acquire); }
  // The id of the last plan the RT side will not touch again (0: none yet).
  std::uint64_t finished_id_from_any() const noexcept { return finished_id_.load(std::memory_order_acquire); }

 private:
  void stop_from_rt(IdentStop why, double u_now, bool straight_to_zero = false) noexcept;
  void end_from_rt(IdentState final_state) noexcept;
  double ramp_from_rt() noexcept;

  IdentPlan* plan_ = nullptr;
  IdentState st_ = IdentState::idle;
  IdentStop why_ = IdentStop::none;
  std::size_t i_ = 0;
  std::size_t sat_after_settle_ = 0;
  std::uint32_t missed_run_ = 0;
  bool abort_ = false;
  double last_u_ = 0.0;
  double ramp_from_ = 0.0;
  double ramp_to_ = 0.0;    // end of leg 1: the bias, or 0 after a motion-guard stop
  double theta0_ = 0.0;     // motor angle at sample 0
  std::uint32_t ramp_k_ = 0, ramp_leg1_ = 0, ramp_total_ = 0;

  std::atomic<IdentState> state_{IdentState::idle};
  std::atomic<IdentStop> stop_{IdentStop::none};
  std::atomic<std::size_t> samples_{0};
  std::atomic<std::uint64_t> missed_total_{0};
  std::atomic<std::uint64_t> finished_id_{0};
  std::atomic<double> stop_value_{0.0};
};

}  // namespace hdtorque::daemon
