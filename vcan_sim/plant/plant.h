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
};

struct PlantState {
  Vec x;                       // state of P(s) (realisation above)
  double theta_load_rad = 0;
  double omega_load_rad_s = 0;
  double applied_u_nm = 0;
  double last_ripple_nm = 0;   // d used in the last sub-step
  double time_s = 0;
  std::uint64_t samples = 0;   // number of sample() calls since reset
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

  // Noise generator: xoshiro256** seeded by splitmix64; Box–Muller with a cached second value.
  std::uint64_t rng_[4] = {0, 0, 0, 0};
  double cached_gauss_ = 0.0;
  bool has_cached_gauss_ = false;
};

}  // namespace hdtorque::plant
