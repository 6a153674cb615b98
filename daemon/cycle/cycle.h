// BusCycle: the real-time loop of one CAN bus (docs/daemon.md), with injectable clock/wait
// and frame I/O so that its logic is unit-testable without a bus.
//
// Every period T (t_k = t0 + k·T, absolute-time wait):
//   the master heartbeat when due (master_heartbeat.h), also while every axis is off
//   drain frames left over from the previous cycle (late TPDOs: counted, discarded)
//   send SYNC (0 bytes; or 1 byte, counter c_k = 1, 2, ..., cycle.sync_counter_overflow, 1, ...)
//   receive until every axis' TPDO1 (and sample-counter TPDO) arrived or the TPDO deadline passed
//   per axis with a sample counter: the sample is fresh only when the counter it carries is c_k;
//             sampled on an earlier SYNC it is late by K = (c_k - c) mod overflow cycles: counted in
//             late_tpdos and treated like a missed TPDO (never fed to the control law)
//   per axis: CiA 402 controlword from the statusword and the requested state; the axis'
//             reference source read (reference_source.h); the law's one update
//             (AxisLaw::update_from_rt, every cycle, controlled or not: a step only while operation
//             enabled, requested to run and the measurement fresh; zero torque otherwise); without a
//             fresh sample (within max_missed_tpdos) the command is held (the law may replace it),
//             the next update gets the applied u and the next step the elapsed cycles; the one
//             clamp; the reference source's state block with the clamped u; RPDO1 = controlword +
//             target torque (‰ of rated torque)
//   stop ramp (ramp_down): the law runs with the bound |u| <= u0 (1 − n / N) (u0 the largest |u|
//             applied over the N cycles before the ramp began (at most kRampEnvelopeMax), n cycles
//             since, N = shutdown.ramp_ms / period) and its adaptation held; the cycle clamps to the
//             same bound (a held command too)
//   push one telemetry sample per axis (every `decimation` cycles) into the lock-free ring
//   off sequence: an axis whose request became off after it was sent RPDOs gets, for
//             safety.off_cycles cycles, RPDO1 = safety.off_controlword + target torque 0 (a real CiA 402
//             drive in CST keeps the last 0x6040/0x6071 it received when RPDOs merely stop); SYNC
//             goes out meanwhile even when no other axis is active, no TPDO is waited for; then the
//             axis' RPDOs stop (AxisShared::rpdos_active false, off_sequences + 1) and the
//             supervisor puts the node pre-operational
// The loop never allocates, locks, logs or throws. Non-RT threads talk to it through the
// per-axis AxisShared atomics and command rings, and read CycleStats.
//
// TPDO1 layout (cst_pdo_layout.h, the same description the start-up sequence maps): statusword
// u16 | sensor torque i16 (sensors.torque_nm_per_lsb) | motor position i32 (counts). RPDO1:
// controlword u16 | target torque i16 (‰ of 0x6076). TPDO2 (only with axes[].pdo.sample_counter_index): the counter u8 of
// the SYNC on which the drive sampled TPDO1's values. Each TPDO2 is paired with the TPDO1 before it
// (a drive queues both on the same SYNC and TPDO1's lower COB-ID wins arbitration). A late pair is
// counted and the loop keeps waiting, until the deadline, for the pair sampled on this SYNC (so a
// sample that merely slipped behind a stalled one is still used). A TPDO1 without its counter frame
// is not used either (its age cannot be told: bad_sample_counters). Without the counter, a TPDO1
// is taken as the answer to the SYNC just sent, and the first one ends the wait — except after
// n = 1..max_missed_tpdos cycles without a TPDO1 of that axis: the drive may still owe those
// answers, so the loop waits for n + 1 TPDO1s (less the late ones drained before the SYNC) or the
// deadline, and uses the newest received (the ones before it are counted in late_tpdos). A lost
// TPDO1 thus costs one wait until the deadline; a drive late on every SYNC cannot be told from a
// punctual one without the counter. In lockstep (cycle.lockstep) the first TPDO1 always ends the
// wait: the TPDO timeout there is long, so a missing TPDO1 was lost, not late.
// Sensor node (axes[].sensor_node): its TPDO, in either order with the drive's, is one more frame
// the wait expects per axis; the sample is complete only when it arrived too (else it is a missed
// sample, with the policy above). It carries no counter: the newest one received after this
// cycle's SYNC is used; one drained before the SYNC is counted in late_tpdos.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "common/rt_annotations.h"
#include "daemon/cycle/axis_law.h"
#include "daemon/cycle/bus_cycle_config.h"
#include "daemon/cycle/cst_pdo_layout.h"
#include "daemon/cycle/master_heartbeat.h"
#include "daemon/cycle/reference_source.h"
#include "daemon/rt/histogram.h"
#include "daemon/rt/mailbox.h"
#include "daemon/rt/spsc_ring.h"
#include "drivers/can/can_frame.h"
#include "drivers/canopen/sync.h"
#include "drivers/cia402/master.h"

namespace hdtorque::daemon {

// Frame I/O and time, as seen by the RT loop.
class CycleIo {
 public:
  virtual ~CycleIo() = default;
  virtual std::int64_t now_ns() noexcept = 0;
  virtual void sleep_until_ns(std::int64_t t_ns) noexcept = 0;
  // Non-blocking; false when the frame could not be queued (counted as tx drop).
  virtual bool send_from_rt(const can::CanFrame& f) noexcept = 0;
  // One frame, waiting at most until the absolute time deadline_ns (0 = do not wait);
  // false when nothing arrived.
  virtual bool receive_until_from_rt(can::CanFrame& f, std::int64_t deadline_ns) noexcept = 0;
};

// What the non-RT side asks of an axis.
enum class AxisRequest : std::uint8_t {
  off,          // no RPDO is sent for this axis (before configuration, while re-configuring); when
                // it comes from a request that sent RPDOs, first safety.off_cycles RPDOs with torque 0
                // and safety.off_controlword (the off sequence, SYNC still sent), then none
  enable,       // drive the CiA 402 state machine to operation enabled, torque zero
  run,          // operation enabled and the control law active
  ramp_down,    // torque ramped to zero over shutdown.ramp_ms, then held at zero
  disable,      // to "ready to switch on" (controlword 0x06), torque zero
  fault_reset,  // one rising edge of controlword bit 7 (when in Fault), then towards enabled
};

struct AxisSnapshot {
  LawOutput out;
  double y_nm = 0.0;
  double torque_actual_nm = 0.0;  // 0x6077 in output Nm (pdo.torque_actual; 0 otherwise)
  std::uint16_t statusword = 0;
  std::uint16_t controlword = 0;
  bool controlling = false;
};

// Shared between the RT loop and the non-RT threads of one axis.
struct AxisShared {
  std::atomic<AxisRequest> request{AxisRequest::off};
  std::atomic<std::uint16_t> statusword{0};
  std::atomic<bool> tpdo_seen{false};          // any TPDO since the request became non-off
  std::atomic<bool> stale{true};               // more than max_missed_tpdos consecutive misses
  std::atomic<bool> controlling{false};        // control law active this cycle
  std::atomic<bool> ramp_done{false};
  // RPDOs are sent for this axis: the request is not off, or its off sequence is still under way.
  std::atomic<bool> rpdos_active{false};
  std::atomic<std::uint64_t> off_sequences{0};  // off sequences completed (the RPDOs then stopped)
  std::atomic<std::uint64_t> missed_tpdos{0};
  // Sensor node: the latest cycle had the drive's TPDO(s) but not the sensor node's (missed for it).
  std::atomic<bool> sensor_missing{false};
  std::atomic<std::uint64_t> late_tpdos{0};       // arrived after the deadline, or sample counter old
  // Sample counter: in the latest cycle that had only late samples, how many SYNCs old the newest was.
  std::atomic<std::uint32_t> last_lateness_cycles{0};
  std::atomic<std::uint32_t> max_lateness_cycles{0};
  std::atomic<std::uint64_t> bad_sample_counters{0};   // counter frame missing, or not 1..overflow
  std::atomic<std::uint64_t> law_resets{0};
  // Torque scaling: the rated torque at the output that 0x6071 is a per mille of (motor rated ·
  // gear ratio · efficiency); the configuration's at construction, the drive's once the service
  // uploaded it (before the axis is enabled). 0 = not known: target torque 0.
  std::atomic<double> rated_output_nm{0.0};
  // Sensor tare [output Nm], subtracted from every sensor sample (hdtorquectl tare).
  std::atomic<double> tare_nm{0.0};
  // Tare measurement: the non-RT side clears tare_sum_nm / tare_samples / tare_disturbed, then sets
  // tare_cycles = N; the loop holds torque 0 (the law is not applied), sums the next N fresh
  // samples' sensor torque before the tare (raw · lsb + offset) and sets tare_cycles back to 0.
  // A missed sample, travel beyond tare_max_travel_rad or a request other than enable/run on the
  // way sets tare_disturbed (the measurement ends too).
  std::atomic<std::uint32_t> tare_cycles{0};
  std::atomic<double> tare_sum_nm{0.0};
  std::atomic<std::uint32_t> tare_samples{0};
  std::atomic<bool> tare_disturbed{false};
  std::atomic<double> tare_max_travel_rad{0.5};
  rt::SpscRing<LawCommand, 64> commands;       // non-RT -> RT, in order
  rt::Mailbox<AxisSnapshot> snapshot;          // RT -> non-RT, newest value
};

struct CycleStats {
  std::atomic<std::uint64_t> cycles{0};
  std::atomic<std::uint64_t> overruns{0};      // work ended after the next deadline
  std::atomic<std::uint64_t> skipped_periods{0};
  std::atomic<std::uint64_t> missed_tpdos{0};
  std::atomic<std::uint64_t> tx_dropped{0};
  std::atomic<std::uint64_t> foreign_frames{0};  // frames on the RT socket that are no TPDO of ours
  rt::LatencyHistogram wakeup;                   // wake-up lateness
  rt::LatencyHistogram turnaround;               // SYNC sent -> last RPDO sent
};

struct TelemetrySample {
  std::uint64_t cycle = 0;
  double t_s = 0, theta_m_rad = 0, omega_m_rad_s = 0, r_nm = 0, y_nm = 0, u_nm = 0, u_fb_nm = 0,
         u_ff_nm = 0, xi_nm = 0;
  float wakeup_late_us = 0, turnaround_us = 0;
  std::uint16_t statusword = 0;
  std::uint8_t axis = 0;
  // bit0 controlling, bit1 TPDO missed this cycle (lost or late), bit2 stale, bit3 late (sample counter)
  std::uint8_t flags = 0;
  std::uint8_t afc_mode = 0;  // 0 off, 1 conventional, 2 DOB-based
  // Sample counter (telemetry columns sample_age_cycles, late_sample_cycles); -1 when the axis has
  // no sample counter (the age of a sample cannot be told).
  // sample_age: SYNCs between the one on which the drive took the sample in y_nm/theta_m_rad and
  // this cycle's SYNC: 0 fresh, n after n cycles without a fresh sample (the command is held, then
  // zero after max_missed_tpdos); -1 also before the first fresh sample since the axis was enabled.
  std::int16_t sample_age_cycles = -1;
  // late_sample: how many SYNCs old the newest late sample that arrived (and was discarded) in
  // this cycle was; 0 when none arrived late.
  std::int16_t late_sample_cycles = -1;
  double torque_actual_nm = 0.0;  // 0x6077 in output Nm (pdo.torque_actual; 0 otherwise)
};
using TelemetryRing = rt::SpscRing<TelemetrySample, 16384>;

// The one authoritative clamp of the command u sent to the drive (whatever produced it: the law's
// step, a held command, zero): first the stop ramp's bound |u| <= bound_nm (infinity without a ramp;
// the law was given the same bound as LawInput::limit_nm), then a non-finite u becomes 0, then the
// axis' torque limit. The law's model sees the result as the applied torque.
inline double clamp_command_from_rt(double u_nm, double bound_nm, double limit_nm) noexcept HDT_NONBLOCKING {
  u_nm = std::clamp(u_nm, -bound_nm, bound_nm);
  if (!std::isfinite(u_nm)) u_nm = 0.0;
  return std::clamp(u_nm, -limit_nm, limit_nm);
}

class BusCycle {
 public:
  // `laws` has one entry per cfg.axes entry; `sources` one per axis or none (nullptr: the axis has
  // no reference source), each outliving the cycle (the service's are its laws'). All references
  // must outlive the cycle. The configuration comes from make_bus_cycle_config_non_rt
  // (daemon/hdtorqued/cycle_binding.h).
  BusCycle(const BusCycleConfig& cfg, std::vector<std::unique_ptr<AxisLaw>> laws, CycleIo& io,
           TelemetryRing& telemetry, CycleStats& stats, std::vector<ReferenceSource*> sources = {});

  AxisShared& axis(std::size_t i) { return *shared_[i]; }
  std::size_t axis_count() const { return axes_.size(); }

  // Runs cycles until stop is set (checked once per cycle). Call on the RT thread.
  void run_from_rt(const std::atomic<bool>& stop) noexcept HDT_NONBLOCKING;
  // One cycle at the deadline `deadline_ns` (the schedule is the caller's): tests use this.
  void cycle_from_rt(std::int64_t deadline_ns, std::int64_t woke_ns) noexcept HDT_NONBLOCKING;

  // SYNCs sent so far; readable from any thread (published by the RT thread, relaxed).
  std::uint64_t sync_count() const noexcept { return sync_count_.load(std::memory_order_relaxed); }
  // Counter byte of the last SYNC sent (0 without counter).
  std::uint8_t sync_counter() const noexcept { return sync_.counter(); }

 private:
  struct AxisRt {
    std::uint8_t node = 0;
    CstPdoLayout pdo;  // TPDO1, TPDO2 (sample counter), RPDO1: COB-IDs, mappings, scaling
    double limit_nm = 0, rad_per_count = 0;
    bool have_pos = false;
    std::int32_t last_counts = 0;  // motor counts handed to the law
    // Position source: raw counts of pdo.position_side (position_bits wide), unwrapped into pos_acc;
    // the motor counts are pos_acc × counts_scale (gear ratio on the output side). Identity (32-bit
    // motor-side position): the raw counts go to the law unchanged.
    bool pos_identity = true;
    double counts_scale = 1.0;
    std::int32_t last_raw = 0;
    std::int64_t pos_acc = 0;
    double theta = 0;
    // Tare measurement under way (AxisShared::tare_cycles), from the motor angle theta_tare0.
    bool taring = false;
    std::uint32_t tare_seen = 0;  // fresh samples since the hold began
    double theta_tare0 = 0.0;
    double tare_sum = 0.0;
    std::uint32_t tare_n = 0;
    double y_untared = 0.0;    // this cycle's sensor torque before the tare
    double torque_actual = 0.0;  // 0x6077 [output Nm] when mapped
    bool got = false;       // TPDO received this cycle (with a counter: fresh, after the check)
    bool has_counter = false;
    bool has_tpdo2 = false;    // the sample is TPDO1 + TPDO2 (sensor or 0x6077 in TPDO2, or counter)
    bool has_sensor_node = false;  // ... + the sensor node's TPDO (axes[].sensor_node)
    bool got_sensor = false;       // the sensor node's TPDO arrived this cycle (a.y is its value)
    bool have_t1 = false;      // a TPDO1 waits in `tpdo` for its counter frame (or its TPDO2)
    bool late = false;         // a sample taken on an earlier SYNC arrived this cycle
    std::uint32_t min_lateness = 0;  // the newest of those: SYNCs between its SYNC and this one
    can::CanFrame tpdo;        // the TPDO1 kept until the counter is checked
    bool active = false;    // request != off at this cycle's start
    std::uint16_t sw = 0;
    double y = 0;
    std::uint32_t consecutive_missed = 0;
    bool was_controlling = false;
    cia402::MasterStateMachine sm;
    std::int64_t ramp_start_k = -1;
    double ramp_from_nm = 0.0;   // the ramp's starting bound: the envelope below when it began
    // |u| applied in the last cycles (ring, sized at construction): the stop ramp starts from their
    // largest, not from one sample that may sit on a zero crossing of the ripple.
    std::vector<double> u_envelope;
    std::size_t u_envelope_pos = 0;
    // No counter: TPDO1s expected this cycle (1, or after n = 1..max_missed missed cycles n + 1 less
    // the late ones drained at the cycle start), received so far, drained before the SYNC.
    std::uint32_t owed = 1, seen = 0, drained = 0;
    LawOutput last{};
    double u_applied = 0;
    AxisRequest last_request = AxisRequest::off;
    bool rpdo_sent = false;     // an RPDO went out since the last completed off sequence
    std::uint32_t off_sent = 0; // off-sequence RPDOs sent so far
  };
  // What the read part of step_axis found for the axis this cycle (sample, state machine, tare).
  struct AxisCycle {
    bool missed = false;       // no fresh sample
    bool stale = false;        // more than max_missed_tpdos misses in a row
    bool may_control = false;  // the law's output is applied this cycle
    bool drive_fault = false;  // statusword fault bit
    std::uint16_t cw = 0;      // this cycle's controlword
  };
  // Read: late frames, the per-cycle sample state, SYNC, the TPDOs until the deadline.
  void drain_late_frames_from_rt() noexcept;
  void begin_samples_from_rt() noexcept;
  std::size_t expected_tpdos_from_rt(bool& closing) noexcept;
  std::int64_t send_sync_from_rt() noexcept;  // returns the time it was sent
  void receive_tpdos_from_rt(std::size_t expected, std::int64_t until_ns) noexcept;
  bool take_tpdo_from_rt(const can::CanFrame& f, std::size_t& got) noexcept;  // false: not ours
  void end_samples_from_rt() noexcept;
  void decode_tpdo(AxisRt& a, const can::CanFrame& f, const can::CanFrame* t2 = nullptr) noexcept;
  // One axis: read -> update -> write.
  void step_axis(std::size_t i, std::int64_t woke_ns, std::int64_t sync_ns) noexcept;
  void take_requests_from_rt(AxisRt& a, AxisShared& sh, AxisLaw& law, AxisRequest req) noexcept;
  void off_axis_from_rt(AxisRt& a, AxisShared& sh, AxisLaw& law, ReferenceSource* source,
                        std::int64_t sync_ns) noexcept;
  bool tare_from_rt(AxisRt& a, AxisShared& sh, AxisRequest req, bool missed) noexcept;  // true: taring
  // The law's one update of the cycle, its input from the read phase (its u is applied only when
  // c.may_control); bound: the stop ramp's.
  LawOutput update_law_from_rt(AxisRt& a, AxisShared& sh, AxisLaw& law, AxisRequest req, const AxisCycle& c,
                               std::uint32_t elapsed, double& bound) noexcept;
  // RPDO, snapshot and telemetry with the clamped u.
  void write_axis_from_rt(std::size_t i, const AxisCycle& c, double u) noexcept;
  // TPDO2 of an axis with a sample counter, pairing it with the TPDO1 before it. true: fresh (decoded).
  bool on_sample_counter(AxisRt& a, AxisShared& sh, std::uint8_t counter, const can::CanFrame& t2) noexcept;
  // The TPDO1 handling of an axis without a sample counter (t2: its TPDO2 when it has one).
  void on_uncounted_sample(std::size_t i, const can::CanFrame& t1, const can::CanFrame* t2, std::size_t& got) noexcept;

  std::vector<std::unique_ptr<AxisLaw>> laws_;
  std::vector<ReferenceSource*> sources_;  // one per axis (nullptr: none)
  std::vector<std::unique_ptr<AxisShared>> shared_;
  std::vector<AxisRt> axes_;
  CycleIo& io_;
  TelemetryRing& telemetry_;
  CycleStats& stats_;
  std::int64_t period_ns_;
  std::int64_t tpdo_deadline_ns_;
  std::uint32_t decimation_;
  std::uint32_t max_missed_;
  bool lockstep_ = false;
  std::int64_t ramp_cycles_;
  std::uint32_t off_cycles_ = 10;
  std::uint16_t off_controlword_ = 0x0002;
  static constexpr std::int64_t kRampEnvelopeMax = 8192;  // cycles of |u| kept for the ramp's bound
 public:
  static constexpr std::uint32_t kTareSettleCycles = 20;  // tare: samples after torque 0 not averaged
 private:
  std::uint64_t k_ = 0;                          // RT thread only
  std::atomic<std::uint64_t> sync_count_{0};     // k_ for the other threads
  canopen::SyncProducer sync_;
  float last_late_us_ = 0, last_turn_us_ = 0;
  MasterHeartbeat master_hb_{127, 0};            // canopen.master_*: sent from cycle_from_rt
};

}  // namespace hdtorque::daemon
