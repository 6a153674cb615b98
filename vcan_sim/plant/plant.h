// hdt_plant: the simulated harmonic-drive actuator, its load, the gear's torque ripple and the sensors.
// Pure computation, no I/O; linked by hd-vdrive and hdtorque-sim so both simulate the same physics.
//
// Signal flow (all torques referred to the load side, Nm):
//
//     u_applied = clamp(u_cmd, ±torque_limit_nm)
//     w         = u_applied + d                         input of the drive dynamics
//     y         = P(s)·w                                output (sensor) torque, true value
//     d(θm, ωm) = scale · Σ_h A_h(ωm)·cos(h·θm + φ_h),   A_h(ω) = A_h0·(1 + k_h·|ω|/ω_ref)
//     J·θload'' = y + τ_g(θload) − b·θload',             τ_g = G·sin(θload)   (G = m·g·l)
//     θm        = N·θload
//
// With G = 35.4 Nm and the reference r = −35.4·sin(θm/N), y = r cancels gravity and the load keeps its
// speed. P(s) = num(s)/den(s) comes from YAML (default: the nominal 4th-order model, DC gain 0.998,
// poles ωn1 = 204.58 rad/s ζ1 = 0.068, ωn2 = 1076.29 rad/s ζ2 = 0.45); each complex pole pair may be
// scaled in ωn and ζ (plant mismatch). It is realised in controllable canonical form on the time scale
// 1/ω0 (ω0 = |den(0)/den_lead|^(1/n), so the matrix entries are O(ω0), well conditioned) and integrated
// EXACTLY for an input held over each sub-step: [Ad Bd; 0 1] = expm([A B; 0 0]·h). advance(u, dt)
// splits dt into ceil(dt / substep_s) equal sub-steps; within a sub-step u is held (ZOH) and the ripple
// is evaluated at the angle predicted for the middle of the sub-step. Hence for a ripple-free plant the
// sensor torque does not depend on the sub-step count (up to rounding). The load is integrated with the
// same sub-steps, semi-implicitly (speed first with the sub-step's mean torque, then angle).
//
// Sensors (sample()): sensor_torque = ADC(y + noise), noise Gaussian with a seeded generator (one draw
// per sample, deterministic for a seed on every platform), ADC mid-tread with LSB = 2·range/2^bits
// (10 bits over ±100 Nm → 0.1953 Nm), saturating at the range ends. encoder_counts = offset +
// floor(θm·counts_per_rev/2π), wrapped to int32 (two's complement, as a drive's 0x6064 does).
//
// Time: any dt (the CAN cycle, 1 ms by default); sub-step default 0.1 ms. advance() and sample() are
// RT-safe: they allocate nothing, take no lock and do not throw (the discretisation for a new sub-step
// length is recomputed in place, on fixed-capacity matrices). Constructors, load_plant_config() and
// set_*_non_rt() are not RT-safe.
//
// The `plant:` YAML section (every key optional; defaults = nominal plant, documented in docs/vdrive.md):
//   model:   num: [4.83e10]   den: [1, 998.95, 1.22e6, 7.28e7, 4.84e10]
//            resonance_scale: [1.0, 1.0]   damping_scale: [1.0, 1.0]   (per complex pole pair, by ωn)
//   substep_s: 1.0e-4        torque_limit_nm: 98
//   load:    inertia_kg_m2: 1.0  gravity_torque_nm: 35.4  gear_ratio: 50  viscous_nm_s_per_rad: 0
//            initial_speed_rps: 11.4 (motor side)  initial_theta_m_rad: 0  locked: false
//   ripple:  scale: 1.0  speed_ref_rps: 11.4
//            harmonics: [{order: 2, amplitude_nm: 1.0, speed_gain: 0.5, phase_rad: 0.4}, ...]
//   sensor:  noise_std_nm: 0.05  range_nm: 100  adc_bits: 10
//   encoder: counts_per_rev: 6000  offset_counts: 0
//   gear:    (every effect off by default; then the plant is exactly the linear one above)
//            current_loop: {bandwidth_hz: 0 (off), delay_s: 0}
//            compliance:   {stiffness_nm_per_rad: [K1, K2, K3], torque_breaks_nm: [T1, T2],
//                           reference_stiffness_nm_per_rad: K3, hysteresis_nm: 0, hysteresis_twist_rad,
//                           lost_motion_rad: 0}
//            friction:     {coulomb_nm, static_nm, stribeck_speed_rps, viscous_nm_s_per_rad,
//                           bristle_stiffness_nm_per_rad, bristle_damping_nm_s_per_rad}
//            transmission_error: {torque_ref_nm, exponent, harmonics: [{order, amplitude_nm, torque_gain,
//                           phase_rad}]}
//            sensor:       {lowpass_hz: 0 (off), offset_nm, offset_drift_nm, gain_drift, drift_time_s}
//
// Gear effects (docs/vdrive.md, "The gear as it is"), in signal order within each sub-step:
//   current loop  i' = ωc·(u(t − τd) − i)                  first-order lag after a pure delay τd
//   friction      F = σ0·z + σ1·z' + b_m·ωm,  z' = ωm − σ0·|ωm|·z/g(ωm),
//                 g(ω) = Fc + (Fs − Fc)·exp(−(ω/ωs)²)      LuGre: stiction at standstill (bristles)
//   TE ripple     d_te = Σ_h (a_h + c_h·(|y|/τref)^p)·cos(h·θm + φ_h)   (h = 2, 4 of the wave generator)
//   w = i + d + d_te − F
//   compliance    P(s) = P_r(s)·ωn1²/(s² + 2ζ1ωn1·s + ωn1²): the lowest pole pair is the gear's
//                 torsional mode; its spring is nonlinear: φ'' = ωn1²·(v − τs) − 2ζ1ωn1·φ', v = P_r·w,
//                 τs = κ(φ_e) + τh, κ the piecewise-linear stiffness curve (slope K_i/K_ref), φ_e the
//                 twist less a dead zone of total width lost_motion, τh a Dahl hysteresis torque. With K1 = K2 = K3
//                 = K_ref and no play/hysteresis this is P(s) exactly.
//   sensor        y_s = (1 + g(t))·LPF(y) + o(t),  o, g approaching their drift exponentially (drift_time_s)
#pragma once

#include <Eigen/Dense>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace hdtorque {
class ConfigNode;
}

namespace hdtorque::plant {

inline constexpr int kMaxOrder = 8;  // highest order of den(s) accepted

struct HarmonicConfig {
  int order = 2;             // h: cycles per motor revolution
  double amplitude_nm = 0;   // A_h0, amplitude at standstill
  double speed_gain = 0;     // k_h: A_h(ω) = A_h0·(1 + k_h·|ω|/ω_ref)
  double phase_rad = 0;      // φ_h
};

// Gear effects (each off by default). See the header comment and docs/vdrive.md.
struct CurrentLoopConfig {
  double bandwidth_hz = 0.0;  // first-order lag ωc = 2π·bandwidth; 0: no lag
  double delay_s = 0.0;       // PWM/computation dead time before the lag (≤ kMaxCurrentDelayS)
};

struct ComplianceConfig {
  bool enabled = false;
  // Piecewise-linear stiffness: slope K1 for |τ| < T1, K2 up to T2, K3 above (Nm/rad, output side).
  std::vector<double> stiffness_nm_per_rad;  // 3 entries
  std::vector<double> torque_breaks_nm;      // 2 entries, 0 < T1 < T2
  double reference_stiffness_nm_per_rad = 0; // stiffness P(s) describes; 0 = K3
  double hysteresis_nm = 0.0;        // Dahl hysteresis torque (half width of the loop)
  double hysteresis_twist_rad = 1e-4; // twist over which it builds up (initial slope H/this)
  double lost_motion_rad = 0.0;      // dead zone of the spring: total width in output twist
};

struct FrictionConfig {
  bool enabled = false;
  double coulomb_nm = 0.0;            // Fc (load side)
  double static_nm = 0.0;             // Fs ≥ Fc (break-away)
  double stribeck_speed_rps = 0.1;    // ωs (motor side, rev/s)
  double viscous_nm_s_per_rad = 0.0;  // b_m per motor rad/s
  double bristle_stiffness_nm_per_rad = 20.0;  // σ0 per motor rad
  double bristle_damping_nm_s_per_rad = 1.0;   // σ1 per motor rad/s
};

struct TeHarmonicConfig {
  int order = 2;
  double amplitude_nm = 0.0;  // a_h: at zero transmitted torque
  double torque_gain = 0.0;   // c_h (Nm) at |y| = torque_ref
  double phase_rad = 0.0;
};

struct TransmissionErrorConfig {
  double torque_ref_nm = 35.0;
  double exponent = 1.0;  // p
  std::vector<TeHarmonicConfig> harmonics;  // empty: off
};

struct SensorDynamicsConfig {
  double lowpass_hz = 0.0;      // first-order low-pass of the sensor; 0: none
  double offset_nm = 0.0;       // o(0)
  double offset_drift_nm = 0.0; // o(∞) − o(0)
  double gain_drift = 0.0;      // g(∞) (relative), g(0) = 0
  double drift_time_s = 600.0;  // time constant of the drift
};

inline constexpr double kMaxCurrentDelayS = 2.0e-3;

struct GearConfig {
  CurrentLoopConfig current_loop;
  ComplianceConfig compliance;
  FrictionConfig friction;
  TransmissionErrorConfig transmission_error;
  SensorDynamicsConfig sensor;
  bool any() const {
    return current_loop.bandwidth_hz > 0.0 || current_loop.delay_s > 0.0 || compliance.enabled ||
           friction.enabled || !transmission_error.harmonics.empty() || sensor.lowpass_hz > 0.0 ||
           sensor.offset_nm != 0.0 || sensor.offset_drift_nm != 0.0 || sensor.gain_drift != 0.0;
  }
};

struct PlantConfig {
  // P(s) = num(s)/den(s), coefficients from the highest power of s down.
  std::vector<double> num{4.83e10};
  std::vector<double> den{1.0, 998.95, 1.22e6, 7.28e7, 4.84e10};
  // Mismatch: per complex pole pair (sorted by ωn ascending), factors on ωn and ζ. Empty = 1.
  // The DC gain is kept (the numerator is rescaled with den(0)).
  std::vector<double> resonance_scale;
  std::vector<double> damping_scale;

  double substep_s = 1.0e-4;
  double torque_limit_nm = 98.0;  // |u_applied| ≤ this

  // Load mechanics.
  double inertia_kg_m2 = 1.0;      // load-side inertia J (see docs/vdrive.md for the choice)
  double gravity_torque_nm = 35.4; // G in τ_g = G·sin(θload)
  double gear_ratio = 50.0;        // N, θm = N·θload
  double viscous_nm_s_per_rad = 0.0;
  double initial_speed_rps = 11.4; // motor side, revolutions per second
  double initial_theta_m_rad = 0.0;
  bool locked = false;             // output held still (θ stays initial, speed 0): bench tests

  // Ripple (input disturbance).
  double ripple_scale = 1.0;
  double ripple_speed_ref_rps = 11.4;  // ω_ref in A_h(ω), motor side
  std::vector<HarmonicConfig> harmonics{{2, 1.0, 0.5, 0.4}, {4, 0.3, 0.6, -1.1}};

  // Torque sensor and ADC.
  double noise_std_nm = 0.05;
  double sensor_range_nm = 100.0;  // ± range
  int adc_bits = 10;               // 0: no quantisation

  // Motor encoder.
  std::int64_t counts_per_rev = 6000;
  std::int64_t encoder_offset_counts = 0;

  GearConfig gear;
};

// Reads the `plant:` section with strict keys (unknown key → ConfigError with "did you mean").
// A null/empty section gives the defaults. Checks: den(s) leading coefficient non-zero, order 1..8,
// deg num ≤ deg den, all poles in the open left half plane, scale lists no longer than the number of
// complex pole pairs, ranges of every number. Non-RT.
PlantConfig load_plant_config(hdtorque::ConfigNode& plant_section);

// Throws std::invalid_argument with a message naming the field when a PlantConfig built in code is
// invalid (load_plant_config() reports the same problems with FILE:LINE instead). Non-RT.
void validate_plant_config(const PlantConfig& cfg);

// The complex pole pairs of den(s), sorted by ωn: (ωn rad/s, ζ). Non-RT.
struct PolePair {
  double wn_rad_s;
  double zeta;
};
std::vector<PolePair> pole_pairs(const std::vector<double>& den);

using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxOrder, 1>;
using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxOrder, kMaxOrder>;
using RowVec = Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxOrder>;

// Continuous state-space form of P(s): x' = A x + B w, y = C x + D w.
struct StateSpace {
  Mat a;
  Vec b;
  RowVec c;
  double d = 0;
};

struct PlantOutputs {
  double sensor_torque_nm = 0;   // what the drive reports: noise + ADC (+ injected sensor faults)
  std::int32_t encoder_counts = 0;
  // True values, for logging and tests.
  double torque_nm = 0;      // y
  double theta_m_rad = 0;    // motor angle, unwrapped
  double omega_m_rad_s = 0;  // motor speed
  double ripple_nm = 0;      // d at the current angle and speed
  double applied_u_nm = 0;   // command after the torque limit (held during the last advance)
  double time_s = 0;         // plant time
  // Gear effects (0 when off).
  double current_nm = 0;     // output of the current loop (torque actually produced)
  double friction_nm = 0;    // motor friction, load side
  double te_ripple_nm = 0;   // transmission-error ripple at the current angle and torque
  double sensor_lp_nm = 0;   // the sensor's low-passed torque, before gain/offset/noise/ADC
};

struct PlantState {
  Vec x;                       // state of P(s) (realisation above)
  double theta_load_rad = 0;
  double omega_load_rad_s = 0;
  double applied_u_nm = 0;
  double last_ripple_nm = 0;   // d used in the last sub-step
  double time_s = 0;
  std::uint64_t samples = 0;   // number of sample() calls since reset
  // Gear effects.
  Vec xr;                      // state of P_r(s) (compliance)
  double phi = 0, dphi = 0;    // twist (Nm at K_ref) and its rate
  double play = 0;             // twist after the lost-motion dead zone (φ_e)
  double tau_h = 0;            // hysteresis torque
  double z = 0;                // LuGre bristle deflection (motor rad)
  double current = 0;          // current-loop output
  double sensor_lp = 0;        // sensor low-pass state
  double friction = 0;         // last friction torque
  double te_ripple = 0;        // last TE ripple
  double last_w = 0;           // input of P(s) in the last sub-step
  double y = 0;                // output torque at the end of the last sub-step
};

class Plant {
 public:
  Plant(const PlantConfig& cfg, std::uint64_t seed);

  // Back to the initial state and the seed's noise sequence; run-time parameter changes are kept.
  void reset();

  // RT-safe. Applies u (Nm, clamped to the torque limit; non-finite → 0) as a zero-order hold for dt_s
  // seconds. dt_s ≤ 0 or non-finite does nothing.
  void advance(double u_nm, double dt_s);

  // RT-safe. The outputs at the current plant time (one noise draw per call).
  PlantOutputs sample();

  // True values at the current time without touching the noise generator.
  PlantOutputs peek() const;
  PlantState state() const { return st_; }
  const PlantConfig& config() const { return cfg_; }
  const StateSpace& state_space() const { return ss_; }
  double dc_gain() const;
  // d(θm, ωm) for the current ripple settings.
  double ripple_nm(double theta_m_rad, double omega_m_rad_s) const;
  // Transmission-error ripple d_te(θm, |τ|) (0 without TE harmonics).
  double te_ripple_nm(double theta_m_rad, double transmitted_nm) const;
  // Spring characteristic κ(φ) of the compliance (φ = twist in Nm at the reference stiffness).
  double spring_nm(double phi_nm) const;
  // Sensor offset and relative gain error at plant time t.
  double sensor_offset_nm(double t_s) const;
  double sensor_gain_error(double t_s) const;

  // ---- run-time parameter changes (fault injection, mismatch); take effect at the next advance ----
  // Rebuilds P(s) with pole pair `pair` (0 = lowest ωn) scaled; the state vector is kept. Non-RT.
  void set_resonance_scale_non_rt(std::size_t pair, double wn_scale, double zeta_scale = 1.0);
  void set_ripple_scale(double s) { ripple_scale_ = s; }
  void set_noise_std(double nm) { noise_std_ = nm < 0 ? 0 : nm; }
  void set_torque_limit(double nm) { torque_limit_ = nm < 0 ? 0 : nm; }
  void set_sensor_stuck(bool stuck) { sensor_stuck_ = stuck; }   // sensor repeats its last value
  void add_sensor_spike(double nm) { pending_spike_ = nm; }       // added to the next sample only
  void set_encoder_stuck(bool stuck) { encoder_stuck_ = stuck; }  // encoder repeats its last count
  void set_gravity_torque(double nm) { gravity_ = nm; }

  // Sets one parameter by name (the names a scenario or the virtual drive's fault injection use):
  //   ripple_scale, noise_std_nm, torque_limit_nm, gravity_torque_nm, sensor_stuck (0/1),
  //   sensor_spike_nm, encoder_stuck (0/1), resonance_scale.<pair>, damping_scale.<pair>.
  // Returns false with `error` set for an unknown name or a bad value. Non-RT.
  bool set_parameter_non_rt(std::string_view name, double value, std::string* error);

 private:
  void build_model_non_rt();
  void advance_gear(double u, double dt_s, int steps, double h);  // the loop of advance() with gear effects
  // One sub-step of length h of the pieces advance() and advance_gear() are made of (RT, no allocation):
  double linear_step(double w);            // x ← Ad x + Bd w; returns y = C x + D w
  void integrate_load(double y0, double y1, double h);  // load motion under the mean of y0, y1 (unless locked)
  double current_loop_step(double u_del, double wc, double ec_half, double ec);  // returns the midpoint current
  double friction_step(double omega_m, double h);  // LuGre; returns the friction torque
  double torsion_step(double w, double h);         // compliance (RK4); returns the transmitted torque
  double delayed_command(double t_s) const;
  void discretise(double h);  // in place, no allocation
  double gauss();
  double output_torque() const;

  PlantConfig cfg_;
  std::uint64_t seed_;
  std::vector<double> wn_scale_;
  std::vector<double> zeta_scale_;
  StateSpace ss_;
  double omega0_ = 1.0;  // time scale of the realisation (fixed at construction)
  Mat ad_;
  Vec bd_;
  double disc_h_ = -1.0;  // sub-step length ad_/bd_ belong to

  PlantState st_;
  double ripple_scale_ = 1.0;
  double noise_std_ = 0.0;
  double torque_limit_ = 0.0;
  double gravity_ = 0.0;
  bool sensor_stuck_ = false;
  bool encoder_stuck_ = false;
  double pending_spike_ = 0.0;
  double last_sensor_ = 0.0;
  std::int32_t last_counts_ = 0;
  bool have_last_ = false;

  // Gear effects.
  bool gear_ = false;       // any effect on (else advance() is the linear plant, unchanged)
  StateSpace ssr_;          // P_r(s) (compliance)
  double omega_r_ = 1.0;
  Mat adr_;
  Vec bdr_;
  double disc_hr_ = -1.0;
  double wn1_ = 0.0, zeta1_ = 0.0;  // the compliance mode
  double breaks_phi_[2] = {0, 0};   // T1, T2 expressed as reference twist φ
  double slopes_[3] = {1, 1, 1};    // K_i / K_ref
  // Command history for the current loop's dead time: (start time, value), newest last.
  static constexpr int kHist = 64;
  double hist_t_[kHist] = {};
  double hist_u_[kHist] = {};
  int hist_n_ = 0;
  int hist_head_ = 0;

  // Noise generator: xoshiro256** seeded by splitmix64; Box–Muller with a cached second value.
  std::uint64_t rng_[4] = {0, 0, 0, 0};
  double cached_gauss_ = 0.0;
  bool has_cached_gauss_ = false;
};

}  // namespace hdtorque::plant
