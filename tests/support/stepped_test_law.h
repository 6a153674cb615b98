// SteppedTestLaw: a base for the simple laws of the cycle tests, that turns the one per-cycle
// AxisLaw::update_from_rt() into the events a test law records: step_from_rt (controlled, fresh),
// reset_from_rt (start), hold_from_rt (the applied u of the previous cycle's held command, given
// at the next update) and the held command as it is on a missed sample.
#pragma once

#include "daemon/cycle/axis_law.h"

namespace hdtorque::daemon {

class SteppedTestLaw : public AxisLaw {
 public:
  LawOutput update_from_rt(const LawInput& in) noexcept override {
    if (hold_pending_) hold_from_rt(in.applied_nm);
    hold_pending_ = false;
    if (!in.controlling) return in.held;
    if (in.start) reset_from_rt();
    if (in.fresh) return step_from_rt(in);
    hold_pending_ = !in.start;  // a law just reset has no step to hold
    return in.held;
  }
  void command_from_rt(const LawCommand& cmd) noexcept override { (void)cmd; }
  virtual LawOutput step_from_rt(const LawInput& in) noexcept = 0;
  virtual void reset_from_rt() noexcept {}
  virtual void hold_from_rt(double applied_nm) noexcept { (void)applied_nm; }

 private:
  bool hold_pending_ = false;
};

}  // namespace hdtorque::daemon
