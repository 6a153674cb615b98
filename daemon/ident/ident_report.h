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

#include "daemon/ident/fit.h"
#include "daemon/ident/frf.h"
#include "daemon/ident/record.h"

namespace hdtorque::ident {

struct IdentResult {
  Frf frf;
  FitResult fit;
  FitOptions fit_options;
  std::string axis;
  std::string mode;         // of the record
  double fit_seconds = 0.0; // wall time of fit_plant
};

// estimate_frf(rec, frf_opt) then fit_plant(frf, fit_opt). Throws IdentError.
IdentResult identify_from_record(const IdentRecord& rec, const FitOptions& fit_opt,
                                 const FrfOptions& frf_opt = {});

// What the controller is designed for (control::design_controller): the axis' torque limit and
// the harmonics to cancel. The period and the loop delay come from the record.
struct DesignContext {
  bool enabled = true;              // false: no `controller:` section (fit only)
  double torque_limit_nm = 98.0;
  std::vector<int> harmonics{2, 4};
};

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

// Short human-readable summary (modes, DC gain, error, lines used).
std::string summary_text(const IdentResult& r);

}  // namespace hdtorque::ident
