// TorqueLaw: the product's AxisLaw (daemon/cycle/axis_law.h) that runs TorqueController, the
// angle/speed estimator and the reference generator (daemon/control) on the RT thread, one
// update_from_rt() per cycle T, with the identification run (ident_run.h) and, for
// reference.type external, the freshness blend of the client's reference with the safe generator
// (external_reference.h; the cycle reads and publishes the exchange itself, through the
// ReferenceSource the service binds next to the law). The binding of its configuration (loading,
// the AFC gain check) is daemon/config/law_binding.h.
//
// One update, in this order: the held command of the previous cycle enters the controller's model
// with the applied u (LawInput::applied_nm) and the commands taken meanwhile are applied; the
// warm-start map's service; the identification run's report; then, controlled: the reset (start),
// the step (fresh) or the held command (the identification run may replace it); finally the
// state-block report (LawOutput::report) when the axis has an external reference.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/rt_annotations.h"
#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/cycle/axis_law.h"
#include "daemon/law/external_reference.h"
#include "daemon/law/guard_log.h"
#include "daemon/law/harmonic_publisher.h"
#include "daemon/law/ident_run.h"

namespace hdtorque::daemon {

struct AxisConfig;  // daemon/config/daemon_config.h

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

  LawOutput update_from_rt(const LawInput& in) noexcept HDT_NONBLOCKING override;
  // After a held command (until the next update gives its applied u) a command waits for that
  // update, so that it acts on the controller after the held cycle, as it would after any cycle.
  void command_from_rt(const LawCommand& cmd) noexcept HDT_NONBLOCKING override;

  // Non-RT, before the RT thread starts: the axis follows the client of `segment` (mapped,
  // initialised, outliving the law) under the freshness policy `fc`; the law's reference generator
  // becomes the safe reference. Command check: the controller's torque limit. The service binds
  // external() as the axis' ReferenceSource in the BusCycle (read and published by the cycle).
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
  LawOutput step_from_rt(const LawInput& in) noexcept;
  void reset_state_from_rt() noexcept;  // controller and estimator
  void apply_command_from_rt(const LawCommand& cmd) noexcept;
  void report_from_rt(LawReport& r) const noexcept;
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
  // RT: the previous output was a held command (its applied u comes with the next update), and
  // the commands taken since, applied after it.
  bool hold_pending_ = false;
  LawCommand deferred_[64];  // the command ring's capacity: the most one cycle can take
  int deferred_count_ = 0;
};

// Non-RT: the law of a loaded axis (axis.controller, axis.reference).
std::unique_ptr<TorqueLaw> make_torque_law_non_rt(const AxisConfig& axis);

}  // namespace hdtorque::daemon
