// Controller design from an identified plant model (non-RT; what `hdtorquectl design` runs).
//
// Given P(s) (plant_model: num/den, as the identification writes it), the period T, the bus delay
// L and the torque limit, design_controller() proposes a complete ControllerConfig:
//  1. IMC filter. The input-disturbance design (lti.h imc_filter_input_disturbance, wc = 300 rad/s,
//     order relative degree + 2) cancels the model's least-damped pole pair p1 in the disturbance
//     response (1 − Q_im z^-D) P, so a change of the feedforward no longer rings at that mode. It is
//     chosen only for a lightly damped first mode (ζ1 < 0.3) and when it is well conditioned, measured as
//       κ = max over ±5 % of ωn(p1) and ×0.5 / ×2 of ζ(p1) of  peak_ω |(1 − Q_im z^-D) P_pert| /
//           peak_ω |(1 − Q_std z^-D) P_pert|
//     (P_pert: the model with p1 moved; Q_std: the standard design at the same wc; peaks over
//     (0, Nyquist)), with also peak |Q_im| <= 2 (noise) and the IMC loop stable on every P_pert.
//     Accepted when κ <= 1.0: the cancellation never makes the disturbance response worse than the
//     standard filter when the pole is a few percent off. Otherwise: standard, wc = 200 rad/s.
//  2. DOB Q_do: Butterworth, order max(4, relative degree), cut-off 180 Hz (pre-warped); lowered in
//     steps of 10 % (down to 60 Hz) while the DOB-AFC gain of step 3 would be below 10.
//  3. AFC gains per harmonic: for each, the largest gain with which its own loop (the other
//     harmonics off) passes the check over the speed range (max_stable_gain), divided by the safety
//     factor 1.25 (≈ 2 dB of gain), at most 100, rounded down to 3 digits; while the set fails the
//     check together, every gain is scaled by 0.9. Separately for the DOB-AFC (gain_dob) and the
//     conventional AFC (gain_conventional).
//  4. The margins of both modes over the check range (check_afc_stability), in the proposal.
// The proposal is never applied by this library; controller_yaml() renders it.
#pragma once

#include <string>
#include <vector>

#include "daemon/control/controller.h"
#include "daemon/design/afc_stability.h"

namespace hdtorque::control {

struct DesignRequest {
  ContinuousTf plant;
  double period_s = 1e-3;
  double loop_delay_cycles = 1;
  double torque_limit_nm = 98;
  std::vector<int> harmonics{2, 4};
  AfcCheckConfig check{};
  // afc.min_notch_q of the proposal (0 = off); the gains are checked with it.
  double min_notch_q = 0.0;
};

struct DesignProposal {
  ControllerConfig config;
  AfcStabilityReport dob, conventional;
  std::vector<std::string> notes;   // what was chosen and why, one line each
  double imc_conditioning = 0.0;    // κ of step 1 (+inf: the input-disturbance design is not possible)
};

// g rounded down to 3 significant digits (how the design step writes gains); 0 for g <= 0.
double round_gain_3(double g);

// The model with its `pair`-th complex pole pair (by ωn ascending) scaled in ωn and ζ, DC gain
// kept (what hdt_plant's resonance_scale / damping_scale do to the simulated plant).
ContinuousTf perturb_mode(const ContinuousTf& model, std::size_t pair, double wn_scale, double zeta_scale);

// Throws DesignError (field names as in validate(): "plant_model.den", ...) on a model that cannot
// be designed for (unstable, improper, non-minimum-phase, pole above Nyquist).
DesignProposal design_controller(const DesignRequest& req);

// What differs between two configurations, one "key.path: old -> new" line per field (the keys of
// the controller: YAML section; plant_model as whole lists). Empty when nothing differs.
std::vector<std::string> config_changes(const ControllerConfig& from, const ControllerConfig& to);

// The `controller:` section (with that key, indented by `indent` spaces) as YAML that
// load_controller_config() reads back to the same configuration (numbers with 17 significant
// digits). Includes plant_model, delays, torque limit, imc, dob and afc (mode, harmonics, check);
// the guard and estimator are left at their defaults.
std::string controller_yaml(const DesignProposal& p, int indent = 0);

}  // namespace hdtorque::control
