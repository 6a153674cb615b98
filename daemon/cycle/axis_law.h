// AxisLaw: what the RT cycle needs from one axis' control law, so the cycle is testable with a
// simple law and runs the product's TorqueController (daemon/control) in the service. The interface
// belongs to the cycle (daemon/cycle); daemon/law implements it.
//
// update_from_rt() is the one call per cycle T, made every cycle for every axis (controlled or not,
// also while the axis is off), between the cycle's read (sample, CiA 402 state, reference source)
// and its write (the one clamp, RPDO, state block); it must not allocate, lock, log or throw.
// LawInput says what the cycle knows of the axis this cycle, in this order of use:
//   applied_nm   the u the cycle sent in the previous cycle, after its clamp: when the law's
//                previous output was a held command, its model takes this as the applied torque
//                first (the delay line and filters advance with it, nothing adapts);
//   controlling  the output is applied this cycle (else the output is ignored and u = 0);
//   start        first controlled cycle after zero torque: the law clears its dynamic state
//                (filters, AFC estimates) before anything else, so nothing stale is applied;
//   fresh        a fresh sample arrived: the law steps with it (t_s, y_nm, counts, elapsed_cycles
//                since the previous step, limit_nm, hold_adaptation); otherwise the output is
//                `held` (the command the cycle holds), which the law may replace (identification).
// The law clamps u to its own torque limit and to limit_nm (the stop ramp's shrinking bound, which
// its internal model must see as applied torque); the cycle clamps what it sends once more.
// command_from_rt() carries the run-time commands of the command ring (events, not per cycle),
// taken by the cycle before the update; harmonics() / harmonic_gains() are non-RT snapshot readers.
#pragma once

#include <cstdint>
#include <limits>

namespace hdtorque::daemon {

// The law's state after its update, for the reference source's state block (reference_source.h);
// filled by a law that serves one (TorqueLaw with an external reference), left zero otherwise.
inline constexpr int kLawReportHarmonics = 8;
struct LawReport {
  double theta_m_rad = 0.0, omega_m_rad_s = 0.0;  // the estimator's, at the law's latest step
  double u_afc_nm = 0.0;           // the AFC part of the latest step's u
  double safe_reference_nm = 0.0;  // the safe (configured) generator's value now
  bool afc_on = false;
  int harmonic_count = 0;          // <= kLawReportHarmonics
  int harmonic_order[kLawReportHarmonics] = {};
  double harmonic_a_nm[kLawReportHarmonics] = {}, harmonic_b_nm[kLawReportHarmonics] = {};  // cos, sin
};

struct LawOutput {
  double r_nm = 0.0, u_nm = 0.0, u_fb_nm = 0.0, u_ff_nm = 0.0, xi_nm = 0.0;
  double omega_m_rad_s = 0.0;
  double theta_m_rad = 0.0;
  std::uint8_t afc_mode = 0;  // 0 off, 1 conventional, 2 DOB-based
  LawReport report;
};

// What the cycle gives the law every cycle (the order of use: see the header comment).
struct LawInput {
  double applied_nm = 0.0;     // u sent in the previous cycle, after the clamp (0 when none)
  bool controlling = false;    // the law's output is applied this cycle
  bool start = false;          // first controlled cycle after zero torque: reset first
  bool fresh = false;          // a fresh measurement arrived (false: missed, the command is held)
  bool run_requested = false;  // the request is run
  bool drive_enabled = false;  // CiA 402 operation enabled (torque allowed)
  bool drive_fault = false;    // statusword fault bit
  bool stale = false;          // more than the cycle's max_missed_tpdos missed in a row
  LawOutput held;              // controlled, not fresh: the command the cycle holds (zero after a start)
  // The sample (used when controlling and fresh).
  double t_s = 0.0;          // SYNC index · period
  double y_nm = 0.0;         // sensor torque
  std::int32_t counts = 0;   // motor position (encoder counts, 0x6064)
  std::uint32_t elapsed_cycles = 1;  // cycles since the previous step (1: none missed)
  double limit_nm = std::numeric_limits<double>::infinity();  // run-time bound on |u| (stop ramp)
  bool hold_adaptation = false;      // adaptation (AFC) held: stop ramp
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

class AxisLaw {
 public:
  virtual ~AxisLaw() = default;
  // Once per cycle for every axis (header comment).
  virtual LawOutput update_from_rt(const LawInput& in) noexcept = 0;
  // A run-time command from the command ring, in order, before the cycle's update.
  virtual void command_from_rt(const LawCommand& cmd) noexcept = 0;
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
