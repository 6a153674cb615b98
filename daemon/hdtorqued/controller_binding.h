// The binding between the service and the control library (daemon/control): validation of each
// axis' controller/reference sections and the AxisLaw that runs TorqueController, the angle/speed
// estimator and the reference generator on the RT thread.
#pragma once

#include <memory>

#include "daemon/control/controller.h"
#include "daemon/control/reference.h"
#include "daemon/hdtorqued/axis_law.h"
#include "daemon/hdtorqued/daemon_config.h"

namespace hdtorque::daemon {

// Non-RT. Loads axis.controller_node / reference_node with the control library's loaders (throws
// ConfigError), checks the cross-field rules that involve the drive (controller torque limit vs
// the drive's max torque) and fills axis.q_do_cutoff_hz.
void bind_axis_config_non_rt(AxisConfig& axis, double period_s);

// The product's law for one axis. Constructed non-RT; its RT methods allocate nothing.
class TorqueLaw final : public AxisLaw {
 public:
  TorqueLaw(const control::ControllerConfig& ctl, const control::ReferenceConfig& ref);

  LawOutput step_from_rt(const LawInput& in) noexcept override;
  void reset_from_rt() noexcept override;
  void command_from_rt(const LawCommand& cmd) noexcept override;
  int harmonics(int* orders, double* cos_nm, double* sin_nm, int max) const noexcept override;
  int harmonic_gains(double* gain, bool* frozen, int max) const noexcept override;

  // Non-RT: prepares a new reference generator in the slot the RT side is not using and returns
  // the command that switches to it; false when the previous switch has not been taken yet.
  bool prepare_reference_non_rt(const control::ReferenceConfig& ref, LawCommand& cmd);
  const control::ReferenceConfig& configured_reference() const { return configured_ref_; }
  control::AfcMode afc_mode_from_any() const noexcept {
    return static_cast<control::AfcMode>(afc_mode_.load(std::memory_order_relaxed));
  }
  int active_reference_type() const noexcept { return ref_type_.load(std::memory_order_relaxed); }

 private:
  control::TorqueController ctl_;
  control::AngleEstimator est_;
  control::ReferenceConfig configured_ref_;
  control::ReferenceGenerator refs_[2];
  std::atomic<int> active_{0};
  std::atomic<int> pending_{-1};      // slot prepared by non-RT and not yet switched to
  std::atomic<int> afc_mode_{0};
  std::atomic<int> ref_type_{0};
  control::AfcMode configured_mode_;
  // Copies of the harmonic estimates for non-RT status readers.
  static constexpr int kMaxH = 16;
  std::atomic<int> nh_{0};
  std::atomic<int> h_order_[kMaxH]{};
  std::atomic<double> h_a_[kMaxH]{};
  std::atomic<double> h_b_[kMaxH]{};
  std::atomic<double> h_g_[kMaxH]{};
  std::atomic<bool> h_frozen_[kMaxH]{};
};

// Non-RT: the law of an axis whose config was bound.
std::unique_ptr<TorqueLaw> make_torque_law_non_rt(const AxisConfig& axis, double period_s);

}  // namespace hdtorque::daemon
