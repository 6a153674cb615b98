// The binding between the service and the control library (daemon/control): validation of each
// axis' controller/reference sections and the AxisLaw that runs TorqueController, the angle/speed
// estimator and the reference generator on the RT thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/rt_annotations.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/hdtorqued/axis_law.h"
#include "daemon/hdtorqued/daemon_config.h"
#include "daemon/hdtorqued/external_reference.h"
#include "daemon/hdtorqued/harmonic_publisher.h"
#include "daemon/hdtorqued/ident_run.h"

namespace hdtorque::daemon {

// Non-RT, while loading (load_daemon_config, the rest of `axis` read): loads the axis' `controller:`
// section and its `reference:` section (nullptr: none) with the control library's loaders into
// axis.controller and axis.reference (reference.type external: axis.external, and axis.reference
// its safe reference) — throws ConfigError "FILE:LINE: key.path: reason" —, checks the cross-field
// rules that involve the drive (controller torque limit vs the drive's max torque) and copies the
// torque limit and counts per revolution into axis.scaling.
void bind_axis_config_non_rt(AxisConfig& axis, const ConfigNode& controller, const ConfigNode* reference,
                             double period_s);

// Non-RT: the check behind `hdtorquectl gain H G`: "" when giving harmonic `harmonic` the gain
// `gain` in AfcMode `mode` (dob or conventional; off is checked as dob) keeps the AFC loop within
// the bounds of check_afc_stability (afc_stability.h, over cfg.afc.check) with the other harmonics
// at current_gains (one per cfg.afc.harmonics entry, in its order), else the refusal, e.g.
// "gain 1e+06 for harmonic 2 on axis 0 refused: gain times period exceeds 1; largest stable gain 161".
std::string check_gain_change_non_rt(const control::ControllerConfig& cfg, control::AfcMode mode,
                                     const std::vector<double>& current_gains, int harmonic, double gain,
                                     std::size_t axis);

// GuardEvent (one action of the AFC's divergence guard): harmonic_publisher.h.

// Non-RT: the log line for a guard action, naming the axis, the harmonic, the reason and values.
std::string describe_guard_event(const std::string& axis_name, const GuardEvent& e);

// The product's law for one axis. Constructed non-RT; its RT methods allocate nothing.
//
// Identification run (ident_run.h): while a run is active the law's output is the run's (AFC off;
// locked: open loop, the controller is not stepped; free: the controller follows r = bias + e_i).
// After a completed run (ramp to zero) the controller is reset (filters, delay line, AFC estimates)
// and the law continues with the reference generator that was active before the run (unchanged by
// it) and the AFC mode it had before (afc on/off commands during the run change that mode only).
// After a stopped run the law holds zero torque (controller reset, AFC off) until ident_release
// (`fault reset` of the axis) or the next run; a stop by the cycle (drive fault, request change,
// TPDOs stale) leads to the same hold once the axis is controlled again.
class TorqueLaw final : public AxisLaw {
 public:
  TorqueLaw(const control::ControllerConfig& ctl, const control::ReferenceConfig& ref);

  LawOutput step_from_rt(const LawInput& in) noexcept HDT_NONBLOCKING override;
  void reset_from_rt() noexcept HDT_NONBLOCKING override;
  void command_from_rt(const LawCommand& cmd) noexcept HDT_NONBLOCKING override;
  void hold_from_rt(double applied_nm) noexcept HDT_NONBLOCKING override { ctl_.hold_from_rt(applied_nm); }
  void cycle_from_rt(const LawCycleInfo& info) noexcept HDT_NONBLOCKING override;
  void missed_from_rt(LawOutput& held) noexcept HDT_NONBLOCKING override;
  // reference.type external: publishes the state block of the cycle (no-op without an exchange).
  void applied_from_rt(const LawApplied& applied) noexcept HDT_NONBLOCKING override;

  // Non-RT, before the RT thread starts: the axis follows the client of `segment` (mapped,
  // initialised, outliving the law) under the freshness policy `fc`; the law's reference generator
  // becomes the safe reference. Command check: the controller's torque limit.
  void attach_external_non_rt(exchange::Segment* segment, const exchange::FreshnessConfig& fc);
  // The exchange of an external axis, nullptr otherwise (its counters and events: any / non-RT).
  ExternalReference* external() noexcept { return ext_.get(); }
  const ExternalReference* external() const noexcept { return ext_.get(); }
  int harmonics(int* orders, double* cos_nm, double* sin_nm, int max) const noexcept override;
  int harmonic_gains(double* gain, bool* frozen, int max) const noexcept override;

  // Non-RT, a single caller (the supervisor): the guard's actions (trips, re-arms) published by
  // the RT side since the previous call, oldest first; returns how many were written (<= max).
  int poll_guard_events_non_rt(GuardEvent* out, int max);
  // Totals over all harmonics (the newest published snapshot), readable from any non-RT thread.
  std::uint64_t guard_trips_from_any() const noexcept;
  std::uint64_t guard_rearms_from_any() const noexcept;

  // Non-RT: prepares a new reference generator in the slot the RT side is not using and returns
  // the command that switches to it; false when the previous switch has not been taken yet.
  bool prepare_reference_non_rt(const control::ReferenceConfig& ref, LawCommand& cmd);
  // Non-RT: gives the prepared slot back when its command could not be queued (nothing will take it).
  void cancel_reference_non_rt() noexcept { pending_.store(-1, std::memory_order_release); }
  enum class QueueResult { queued, previous_pending, queue_full };
  // Non-RT: prepares `ref` and queues the switch on `ring` (the axis' command ring); a full ring
  // gives the slot back. from_current: the reference's base value is replaced, when the loop takes
  // the switch, by the reference then in force, keeping the level after its steps (a step "to X"
  // without a start value).
  template <class Ring>
  QueueResult queue_reference_non_rt(const control::ReferenceConfig& ref, bool from_current, Ring& ring) {
    LawCommand c;
    if (!prepare_reference_non_rt(ref, c)) return QueueResult::previous_pending;
    c.from_current = from_current;
    if (!ring.try_push(c)) {
      cancel_reference_non_rt();
      return QueueResult::queue_full;
    }
    return QueueResult::queued;
  }
  const control::ReferenceConfig& configured_reference() const { return configured_ref_; }
  control::AfcMode afc_mode_from_any() const noexcept {
    return static_cast<control::AfcMode>(afc_mode_.load(std::memory_order_relaxed));
  }
  int active_reference_type() const noexcept { return ref_type_.load(std::memory_order_relaxed); }
  // Non-RT: the configuration the controller was built from (constant after construction; the
  // gains set at run time are in harmonic_gains()).
  const control::ControllerConfig& controller_config_non_rt() const { return ctl_.config(); }
  // Non-RT: check_gain_change_non_rt() for this axis, in the active mode with the active gains;
  // refused while the AFC is off (a gain is set for the mode that runs: Afc::set_gain).
  std::string check_gain_change_non_rt(int harmonic, double gain, std::size_t axis) const;

  // Non-RT: hands `plan` (prepared completely, record allocated) to the RT side and returns the
  // command that starts it; false when a plan handed over before has not been taken yet. The plan
  // must live until identification().finished_id_from_any() == plan->id.
  bool prepare_identification_non_rt(IdentPlan* plan, LawCommand& cmd);
  // Non-RT: takes `plan` back when its start command could not be queued.
  void cancel_identification_non_rt(IdentPlan* plan) {
    IdentPlan* expected = plan;
    pending_plan_.compare_exchange_strong(expected, nullptr, std::memory_order_acq_rel);
  }
  const IdentRun& identification() const noexcept { return ident_; }
  // True while the axis holds zero torque after a stopped run (any thread).
  bool ident_hold_from_any() const noexcept { return hold_pub_.load(std::memory_order_acquire); }

 // The AFC's warm-start table (control/afc_map.h; the controller's AFC records into it and starts
  // from it). Non-RT: filled and made ready by the service (afc_map_store.h).
  control::AfcMap& afc_map() noexcept { return *map_; }
  const control::AfcMap& afc_map() const noexcept { return *map_; }
  // Non-RT: the controller (its design is constant after construction; design_hash_non_rt).
  const control::TorqueController& controller_non_rt() const noexcept { return ctl_; }

 private:
  std::unique_ptr<control::AfcMap> map_;  // before ctl_: the controller's AFC points to it
  control::TorqueController ctl_;
  control::AngleEstimator est_;
  control::ReferenceConfig configured_ref_;
  control::ReferenceGenerator refs_[2];
  std::atomic<int> active_{0};
  std::atomic<int> pending_{-1};      // slot prepared by non-RT and not yet switched to
  std::atomic<int> afc_mode_{0};
  std::atomic<int> ref_type_{0};
  control::AfcMode configured_mode_;
  // The harmonic estimates and guard actions for the non-RT side (harmonic_publisher.h).
  HarmonicPublisher harmonics_;
  void publish_from_rt() noexcept;
  LawOutput ident_step_from_rt(double y_nm, bool fresh, double theta, double omega) noexcept;
  void ident_ended_from_rt() noexcept;

  IdentRun ident_;
  std::atomic<IdentPlan*> pending_plan_{nullptr};
  bool hold_ = false;                 // RT: zero torque after a stopped run
  std::atomic<bool> hold_pub_{false};
  control::AfcMode afc_before_ = control::AfcMode::off;  // RT: restored after the run
  double last_y_ = 0.0, last_theta_ = 0.0, last_omega_ = 0.0, last_u_free_ = 0.0;
  // reference.type external (attach_external_non_rt): the exchange, the client's AFC request last
  // applied (-1: none yet), the AFC part of the last step's u for the state block.
  std::unique_ptr<ExternalReference> ext_;
  int ext_afc_req_ = -1;
  double last_u_ff_afc_ = 0.0;
  void external_afc_from_rt(bool on) noexcept;
};

// Non-RT: the law of a loaded axis (axis.controller, axis.reference).
std::unique_ptr<TorqueLaw> make_torque_law_non_rt(const AxisConfig& axis);

}  // namespace hdtorque::daemon
