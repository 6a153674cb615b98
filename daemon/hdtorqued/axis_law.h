// AxisLaw: what the RT cycle needs from one axis' control law, so the cycle is testable with a
// simple law and runs the product's TorqueController (daemon/control) in the service.
//
// step_from_rt() is called once per cycle with the newest measurement, and must not allocate,
// lock, log or throw. The law itself clamps u to its torque limit and to LawInput::limit_nm (the
// stop ramp's shrinking bound, which its internal model must see as applied torque).
// hold_from_rt() is called instead on a cycle without a fresh sample while the drive keeps
// applying the held command: the law advances its delay line and filters with that command and
// adapts nothing, so that it stays aligned with the plant; the next step_from_rt() says how many
// cycles passed since the previous one (LawInput::elapsed_cycles).
#pragma once

#include <cstdint>
#include <limits>

namespace hdtorque::daemon {

struct LawInput {
  double t_s = 0.0;          // SYNC index · period
  double y_nm = 0.0;         // sensor torque
  std::int32_t counts = 0;   // motor position (encoder counts, 0x6064)
  std::uint32_t elapsed_cycles = 1;  // cycles since the previous step_from_rt() (1: none missed)
  double limit_nm = std::numeric_limits<double>::infinity();  // run-time bound on |u| (stop ramp)
  bool hold_adaptation = false;      // adaptation (AFC) held: stop ramp
};

struct LawOutput {
  double r_nm = 0.0, u_nm = 0.0, u_fb_nm = 0.0, u_ff_nm = 0.0, xi_nm = 0.0;
  double omega_m_rad_s = 0.0;
  double theta_m_rad = 0.0;
  std::uint8_t afc_mode = 0;  // 0 off, 1 conventional, 2 DOB-based
};

// Run-time commands that reach the RT thread through the command ring (trivially copyable).
struct LawCommand {
  enum class Kind : std::uint8_t {
    afc_on, afc_off, afc_reset, reference_constant, reference_step, reference_sine,
    reference_gravity, reference_eq14, reference_configured, gain, reset,
    reference_slot,  // switch to the reference generator prepared in slot `harmonic`
    ident_start,     // begin the identification run prepared by the non-RT side (TorqueLaw)
    ident_abort,     // stop it (ramp to bias, then to zero)
    ident_release,   // leave the zero-torque hold after a stopped run (law reset)
  };
  Kind kind = Kind::reset;
  std::int8_t afc_kind = 0;   // 0 configured, 1 conventional, 2 dob
  int harmonic = 0;
  bool from_current = false;  // reference_slot: a step starts from the reference in force when taken
  double a = 0.0, b = 0.0, c = 0.0, d = 0.0;  // kind-specific parameters
};

// What the cycle knows of the axis this cycle; given to the law every cycle, before its step and
// also when it is not stepped.
struct LawCycleInfo {
  bool controlling = false;    // the law's output is applied this cycle
  bool fresh = false;          // a fresh measurement arrived (false: missed, the command is held)
  bool run_requested = false;  // the request is run
  bool drive_enabled = false;  // CiA 402 operation enabled (torque allowed)
  bool drive_fault = false;    // statusword fault bit
  bool stale = false;          // more than the cycle's max_missed_tpdos missed in a row
};

// What the cycle did with the axis this cycle, after every clamp: given to the law at the end of
// every cycle (also when it was not stepped), e.g. to publish it to an external client.
inline constexpr std::uint32_t kLawFaultDrive = 1u << 0;           // statusword fault bit
inline constexpr std::uint32_t kLawFaultStale = 1u << 1;           // TPDOs stale (max_missed_tpdos)
inline constexpr std::uint32_t kLawFaultNotControlling = 1u << 2;  // the law's output is not applied (u = 0)
struct LawApplied {
  std::uint64_t cycle = 0;       // cycle number k
  std::int64_t sync_ns = 0;      // CLOCK_MONOTONIC of SYNC k
  double y_nm = 0.0;             // sensor torque used this cycle
  double u_nm = 0.0;             // torque sent in this cycle's RPDO
  std::uint16_t statusword = 0;
  std::uint32_t fault_flags = 0; // kLawFault*
};

class AxisLaw {
 public:
  virtual ~AxisLaw() = default;
  virtual LawOutput step_from_rt(const LawInput& in) noexcept = 0;
  // Clears the controller's dynamic state (filters, AFC estimates): called when the axis goes
  // from zero torque back to control, so nothing stale is applied.
  virtual void reset_from_rt() noexcept = 0;
  virtual void command_from_rt(const LawCommand& cmd) noexcept = 0;
  // A cycle without a fresh sample (lost, late, or before the law could step) while the drive
  // applies `applied_nm` from the next SYNC on. Default: nothing (a law without state).
  virtual void hold_from_rt(double applied_nm) noexcept { (void)applied_nm; }
  // Every cycle, before the step (default: nothing).
  virtual void cycle_from_rt(const LawCycleInfo& info) noexcept { (void)info; }
  // Instead of step_from_rt on a cycle whose TPDO was missed while controlling: `held` is the
  // command the cycle holds; a law may replace it (default: held as it is).
  virtual void missed_from_rt(LawOutput& held) noexcept { (void)held; }
  // At the end of every cycle, with what was applied (default: nothing).
  virtual void applied_from_rt(const LawApplied& applied) noexcept { (void)applied; }
  // Snapshot of adaptation for status reports; written by the RT thread into plain values the
  // owner copies after the cycle (non-RT may read slightly torn values: report only).
  virtual int harmonics(int* orders, double* cos_nm, double* sin_nm, int max) const noexcept = 0;
  // Gain of the active AFC mode and guard freeze per harmonic, same order as harmonics();
  // returns how many were written (0: not known by this law).
  virtual int harmonic_gains(double* gain, bool* frozen, int max) const noexcept {
    (void)gain;
    (void)frozen;
    (void)max;
    return 0;
  }
};

}  // namespace hdtorque::daemon
