// One call from record to model, and the result file (non-RT).
//
//     IdentResult r = identify_from_record(record, fit_options);   // estimate_frf + fit_plant
//     write_result_yaml("axis0-ident.yaml", r, "axis0-ident.csv");
//
// The YAML result:
//     plant_model:                       # read as is by the controller loader (controller.plant_model)
//       num: [...]                       # %.17g, descending powers of s
//       den: [...]
//     fit:                               # report: modes (wn_rad_s, zeta, f_hz), real_poles, dc_gain,
//       ...                              # rms_error, lines used / unusable with reasons, record file
//     # controller: (proposed) — filled by the controller design step, see the marker in the file
// write_frf_csv() writes the measured points and the fitted response per line (for tools/plot_bode.py).
#pragma once

#include <string>

#include "daemon/design/design.h"
#include "daemon/ident/fit.h"
#include "daemon/ident/frf.h"
#include "daemon/ident/nonlinearity.h"
#include "daemon/ident/record.h"

namespace hdtorque::ident {

struct IdentResult {
  Frf frf;
  FitResult fit;
  FitOptions fit_options;
  std::string axis;
  std::string mode;         // of the record
  double fit_seconds = 0.0; // wall time of fit_plant
  DistortionReport distortion;  // odd_multisine records: the detection lines (nonlinearity.h)
  double amplitude_nm = 0.0;    // of the record's excitation
  std::string record_path;      // set by identify_set()
};

// estimate_frf(rec, frf_opt) then fit_plant(frf, fit_opt), and estimate_distortion(rec, dist_opt)
// for an odd_multisine record. Throws IdentError.
IdentResult identify_from_record(const IdentRecord& rec, const FitOptions& fit_opt,
                                 const FrfOptions& frf_opt = {}, const DistortionOptions& dist_opt = {});

// The runs of one axis at several amplitudes (nonlinearity.h): sorted by amplitude; nominal = the
// run at the median amplitude (its model is the one designed for and written as plant_model).
struct IdentSet {
  std::vector<IdentResult> runs;
  std::size_t nominal = 0;
  Spread wn1;      // first resonance ωn over the runs (rad/s); zero when a run has no complex pair
  Spread dc_gain;
  bool has_wn1 = false;
};
// Identifies every record (identify_from_record) and computes the spreads. Records of different
// axes, periods or loop delays are refused (IdentError naming the record); so are two at the same
// amplitude. paths[i] names records[i] in messages and in the result.
IdentSet identify_set(const std::vector<IdentRecord>& records, const std::vector<std::string>& paths,
                      const FitOptions& fit_opt, const FrfOptions& frf_opt = {},
                      const DistortionOptions& dist_opt = {});

// The design for a set of models (robust over amplitude): design_controller() on req (its plant the
// nominal model), then, per AFC mode, check_afc_stability() with each model of `models` as the true
// plant; while any fails, every gain of that mode is scaled by 0.9 (at most 60 times). ok: both
// modes pass on every model. notes: one line per mode saying so (or naming the model that fails).
struct RobustDesign {
  control::DesignProposal proposal;
  bool ok = false;
  std::vector<std::string> notes;
  // Per model, per mode (dob, conventional): the check on that model.
  std::vector<control::AfcStabilityReport> dob, conventional;
};
RobustDesign design_for_models(const control::DesignRequest& req, const std::vector<control::ContinuousTf>& models,
                               const std::vector<std::string>& labels);

// What the controller is designed for (control::design_controller): the axis' torque limit and
// the harmonics to cancel. The period and the loop delay come from the record.
struct DesignContext {
  bool enabled = true;              // false: no `controller:` section (fit only)
  double torque_limit_nm = 98.0;
  std::vector<int> harmonics{2, 4};
  // A band whose even or odd distortion is above this (dB relative to the output) and above the
  // noise gets a warning line in the result and the summary (distortion_warnings).
  double max_distortion_db = -30.0;
  // A result with a warning (distortion above max_distortion_db, a resonance or DC gain that moves
  // with the amplitude) gets afc.min_notch_q = nonlinear_notch_q in its proposal (0: never). 3: on
  // the real-gear scenario every cell of docs/results.md converges; with 2 h4 wanders at 5.7 rps.
  double nonlinear_notch_q = 3.0;
  // The first resonance's range the AFC gains must also pass the check on, as factors of the
  // identified one (e.g. {1.0, 1.2}: a gear whose stiffness at the rated torque is 1.44 times the
  // one at the identification's torque; the catalogue's stiffness curve gives it). {1, 1}: none.
  double resonance_band_lo = 1.0;
  double resonance_band_hi = 1.0;
};

// "LO,HI" (0.5 <= LO <= 1 <= HI <= 2, e.g. "1,1.2") into d's resonance band; "" when it is one,
// else what is wrong with it (for the command lines' --resonance-band).
std::string parse_resonance_band(const std::string& text, DesignContext& d);

// d's resonance band as models for a robust design: `nominal` with its first mode's ωn scaled from
// resonance_band_lo to _hi in steps of at most 5 % (the unscaled one left out), appended to models,
// labelled "<label> with the first resonance x<factor>". Nothing for the band {1, 1}.
void add_resonance_band(const DesignContext& d, const control::ContinuousTf& nominal, const std::string& label,
                        std::vector<control::ContinuousTf>& models, std::vector<std::string>& labels);

// The YAML text (see above). After the marker line kControllerMarker comes the `controller:`
// section that control::design_controller proposes for the fitted model (loadable as an axis'
// `controller:` section as is), preceded by comment lines with the design notes and the AFC
// margins of both modes; a model that cannot be designed gives a comment saying why instead.
inline constexpr const char* kControllerMarker =
    "# --- proposed controller: section (designed from plant_model; review before use) ---";
std::string result_yaml(const IdentResult& r, const std::string& record_path, const DesignContext& design = {});
// Throws IdentError "PATH: reason" on I/O failure.
void write_result_yaml(const std::string& path, const IdentResult& r, const std::string& record_path,
                       const DesignContext& design = {});

// Columns: f_hz,bin,usable,h_re,h_im,h_mag_db,h_phase_deg,h_std,snr_db,coherence,fit_re,fit_im,
// fit_mag_db,fit_phase_deg (fit on every line, measured or not). Throws IdentError on I/O failure.
void write_frf_csv(const std::string& path, const IdentResult& r);

// Short human-readable summary (modes, DC gain, error, lines used; distortion bands when measured).
std::string summary_text(const IdentResult& r);

// The set's result: plant_model and fit of the nominal run, then `distortion:` (every run) and
// `amplitude_set:` (per run: amplitude, record, ωn1, ζ1, DC gain with 1-sigma; the spreads), the
// warnings, and after kControllerMarker the robust proposal (design_for_models over every run's
// model). One run: the same as result_yaml() of it.
std::string set_result_yaml(const IdentSet& s, const DesignContext& design = {});
void write_set_result_yaml(const std::string& path, const IdentSet& s, const DesignContext& design = {});
// The set as one JSON object: {"runs": [{amplitude_nm, record, wn1_rad_s, wn1_std, zeta1, dc_gain,
// dc_gain_std, lines_used, distortion: {available, bands: [...]}}], "nominal", "wn1_spread",
// "dc_gain_spread", "warnings": [...]}. Throws IdentError on I/O failure (write_set_json).
std::string set_json(const IdentSet& s, const DesignContext& design = {});
void write_set_json(const std::string& path, const IdentSet& s, const DesignContext& design = {});
// summary_text of every run, then the spreads and the warnings.
std::string set_summary_text(const IdentSet& s, const DesignContext& design = {});
// Per detection and excited line of every run (for tools/plot_bode.py):
// amplitude_nm,f_hz,bin,class,level_nm,noise_nm. Throws IdentError on I/O failure.
void write_distortion_csv(const std::string& path, const IdentSet& s);
// The files of a result, beside FILE.yaml (hdtorque-ident and hdtorquectl identify write the same).
struct SetFiles {
  std::string yaml, json, distortion;  // FILE.yaml, FILE-report.json, FILE-distortion.csv
  std::vector<std::string> frf;        // FILE-frf.csv (one run), else FILE-frf-A.csv per amplitude A
  bool has_distortion = false;         // a run has detection lines: FILE-distortion.csv was written
};
// FILE.yaml without its extension (.yaml / .yml): "dir/joint1.yaml" -> "dir/joint1".
std::string result_stem(const std::string& yaml_path);
// Writes FILE.yaml (write_set_result_yaml), FILE-report.json, the FRF file(s) and, when a run has
// detection lines, FILE-distortion.csv. Throws IdentError "PATH: reason" on I/O failure.
SetFiles write_set_files(const std::string& yaml_path, const IdentSet& s, const DesignContext& design = {});
// All warnings of the set: distortion_warnings of every run against design.max_distortion_db, and one
// line for a significant spread of ωn1 or DC gain over amplitude.
std::vector<std::string> set_warnings(const IdentSet& s, const DesignContext& design = {});

}  // namespace hdtorque::ident
