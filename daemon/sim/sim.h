// hdt_sim: closed-loop simulation of one axis without a bus (what hdtorque-sim runs; tests use it
// in-process). Non-RT.
//
// Cycle order (identical to hd-vdrive's lockstep mode and to the CAN bus):
//   for k = 0, 1, ...:  out = plant.sample()                   y_k, encoder counts at SYNC k
//                       (θm, ωm) = estimator(counts);  r_k = reference(t_k, θm)
//                       (reference.preview: r(k + n) = the generator's preview, for the IMC)
//                       u_k = controller.step(y_k, θm, ωm, r_k)
//                       plant.advance(u_{k-L}, T)              ZOH over [t_k, t_{k+1}], u_{<0} = 0
// L = loop_delay_cycles (1 on CAN: the command is latched at the next SYNC).
//
// Scenario YAML (top level): period_s, duration_s, seed, loop_delay_cycles, plant: (hdt_plant's
// section), controller: and reference: (control_yaml.h), description (free text), events: (timed plant
// parameter changes, below). Unknown keys are errors (ConfigError with file:line).
//
// events: a list of {at_s, set, value, every_s, until_s}: at cycle k = round(at_s / T) (and, when
// every_s > 0, every round(every_s / T) cycles after it while t < until_s) the plant parameter `set`
// (a Plant::set_parameter_non_rt name) takes `value` before the sample of that cycle. Fault
// injection for tests and scenarios: sensor_spike_nm (next sample only), sensor_stuck,
// encoder_stuck (1/0), resonance_scale.<pair>, ripple_scale, ...
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "daemon/design/control_yaml.h"
#include "daemon/design/ripple_metrics.h"
#include "vcan_sim/plant/plant.h"

namespace hdtorque::sim {

struct PlantEvent {
  double at_s = 0.0;
  std::string name;      // Plant::set_parameter_non_rt name
  double value = 0.0;
  double every_s = 0.0;  // > 0: repeated
  double until_s = 1e300;
};

struct Scenario {
  std::string file;
  std::string description;
  double period_s = 1e-3;
  double duration_s = 2.0;
  std::uint64_t seed = 1;
  int loop_delay_cycles = 1;
  plant::PlantConfig plant{};
  control::ControllerConfig controller{};
  control::ReferenceConfig reference{};
  std::vector<std::pair<std::string, double>> plant_params;  // applied by run() (mismatch, faults)
  std::vector<PlantEvent> events;                           // timed, applied by run()
  bool open_loop = false;  // u = r, no feedback (paper Fig. 6's open-loop response)
  bool controller_sets_loop_delay = false;
  bool controller_sets_model_delay = false;
};

// Reads and validates a scenario file (ConfigError on any problem).
Scenario load_scenario(const std::string& path);

// Command-line style overrides applied on top of a scenario (all optional).
struct Overrides {
  std::optional<control::AfcMode> mode;
  std::optional<double> afc_gain;              // all harmonics, for the selected mode
  std::optional<std::vector<int>> harmonics;
  std::optional<double> duration_s;
  std::optional<double> period_s;
  std::optional<int> loop_delay_cycles;        // plant and controller
  std::optional<double> model_delay_cycles;
  std::optional<bool> phase_advance;
  std::optional<bool> predict_angle;
  std::optional<bool> adaptive_phase;
  std::optional<bool> guard;
  std::optional<bool> open_loop;
  std::optional<double> wc_rad_s;
  std::optional<control::ImcDesign> imc_design;
  std::optional<int> imc_order;
  std::optional<double> dob_cutoff_hz;
  std::optional<std::uint64_t> seed;
  std::optional<control::PreviewMode> preview;  // reference.preview (with preview_cycles for `cycles`)
  std::optional<double> preview_cycles;
  std::optional<double> initial_speed_rps;     // plant.load.initial_speed_rps
  // The load's gravity torque G (plant.gravity_torque_nm) and, for a gravity or eq14 reference,
  // the reference's amplitude with it (the reference compensates the load it is given).
  std::optional<double> gravity_nm;
  // The AFC off until the motor has turned this many revolutions, then on in the selected mode
  // (afc.switch_on_revolution; the mode override must not be off).
  std::optional<double> switch_on_revolution;
  std::vector<std::pair<std::string, double>> plant_params;  // Plant::set_parameter_non_rt
};

// Applies overrides and re-validates (throws control::DesignError / std::invalid_argument).
Scenario apply(Scenario s, const Overrides& o);

struct Trace {
  std::vector<double> t_s, theta_m_rad, omega_m_rad_s, r_nm, y_nm, u_nm, u_fb_nm, u_ff_nm, xi_nm;
  // Extras: true plant values and AFC amplitudes per harmonic.
  std::vector<double> y_true_nm, ripple_nm, u_applied_nm;
  std::vector<double> theta_true_rad;  // the plant's motor angle (differs from θm when the encoder fails)
  std::vector<std::vector<double>> afc_amplitude_nm;  // [harmonic][k]
  std::vector<std::vector<double>> afc_residual_nm;   // [harmonic][k]: the guard's last window residual
  std::vector<int> harmonic_orders;
};

struct RunStats {
  double max_abs_u_nm = 0.0;
  std::uint64_t saturated_steps = 0;
  std::uint32_t guard_events = 0;
  std::vector<std::uint32_t> guard_events_per_harmonic;  // controller's order
  std::vector<control::GuardReason> guard_reasons;       // last reason per harmonic
  std::vector<std::uint32_t> auto_rearms_per_harmonic;  // automatic re-arms (guard.rearm_after_s)
  std::uint64_t invalid_inputs = 0;
  double revolutions = 0.0;
  double final_omega_rps = 0.0;
  bool finite = true;
};

struct RunResult {
  Trace trace;
  RunStats stats;
};

// Runs the closed loop. progress(fraction) is called now and then when given.
RunResult run(const Scenario& s, void (*progress)(double) = nullptr);

// Ripple of e = y − r (sensor) per harmonic order of the controller's AFC list (or `orders`).
// true_torque: e = y_true − r (noise- and ADC-free plant output, for the metric's noise floor).
// true_angle: windows and fit on the plant's motor angle instead of the controller's θm.
std::vector<control::RippleWindow> windows(const Trace& tr, int harmonic, bool true_torque = false,
                                           bool true_angle = false);

// Checks the names and values of scenario events against a plant (std::invalid_argument).
void check_events(const Scenario& s);

struct Summary {
  std::vector<control::RippleComparison> harmonics;       // on the sensor torque (docs/control.md, "Ripple metric")
  std::vector<control::RippleComparison> harmonics_true;  // same on the true torque
  // Revolutions until the sensor ripple stays below half (−6 dB) of IMC alone's, per harmonic.
  std::vector<double> convergence_6db_rev;
  // One fit over the last quarter of the run (control::steady_ripple): the ripple locked to the
  // motor angle, noise averaged down, and the rms of the rest; sensor and true torque, both runs.
  control::SteadyRipple steady, steady_baseline, steady_true, steady_true_baseline;
  RunStats stats;
  RunStats baseline_stats;
};
Summary summarise(const RunResult& afc, const RunResult& baseline, const std::vector<int>& orders);

// CSV with the header t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm,
// y_true_nm,ripple_nm,u_applied_nm,afc_h<h>_nm...,guard_residual_h<h>_nm... (the guard's last window residual)
void write_csv(const Trace& tr, const std::string& path);
std::string summary_json(const Scenario& s, const std::string& controller, const Summary& sum, bool have_baseline);

}  // namespace hdtorque::sim
