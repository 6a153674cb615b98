// The record of one identification run and its CSV file (non-RT).
//
// Alignment: index i is the i-th loop cycle of the run.
//     excitation_nm[i]  table value played in cycle i (without the bias)
//     u_nm[i]           command computed in cycle i (as sent, after the controller's saturation);
//                       the drive applies it from the next SYNC, i.e. over [(i+1)T, (i+2)T]
//     y_nm[i]           sensor torque sampled at the SYNC of cycle i
//     saturated[i]      1 when the command of cycle i was limited
// So the sampled path u -> y is z^-L · P_zoh(z) with L = loop_delay_cycles (1 on CAN), see fit.h.
// mode "open_loop": u = bias + excitation; "imc": the excitation (plus bias) is the IMC reference and
// u is whatever the controller sent — the estimator uses the measured u either way.
//
// CSV format (written by write_record_csv, read strictly by read_record_csv):
//     # hdtorque identification record
//     # axis: <name>
//     # period_s: <T>                  # loop_delay_cycles, mode, stop_reason (empty = completed),
//                                      # partial (true: the run ended early; optional when read)
//     # excitation.kind / amplitude_nm / bias_nm / f_lo_hz / f_hi_hz / samples_per_period /
//     #   periods / settle_periods / seed / max_lines / crest_iterations
//     # lines: 4 5 6 ...               (space separated DFT bins)
//     i,t_s,excitation_nm,u_nm,y_nm,saturated
//     0,0,1.25,1.25,0.003,0
//     ...
// Comment lines are "# key: value"; unknown keys are refused, missing required keys (period_s,
// samples_per_period, periods, settle_periods, lines) are refused. Columns are found by name (any
// order, extra columns ignored); i must count 0, 1, 2, ... Errors: IdentError "FILE:LINE: reason".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "daemon/ident/excitation.h"

namespace hdtorque::ident {

struct IdentRecord {
  std::string axis;
  double period_s = 1e-3;
  int loop_delay_cycles = 1;
  std::string mode = "open_loop";  // or "imc"
  ExcitationConfig excitation;
  std::vector<int> lines;
  std::vector<double> excitation_nm, u_nm, y_nm;
  std::vector<std::uint8_t> saturated;
  std::string stop_reason;         // empty when completed
  bool partial = false;            // the run ended before its last sample (always with a stop_reason)
};

// A record with the metadata of `ex` filled in (period_s, excitation config, lines) and the sample
// vectors reserved for ex.total_samples() cycles, ready to be appended to.
IdentRecord start_record(const Excitation& ex, const std::string& axis, int loop_delay_cycles,
                         const std::string& mode = "open_loop");

// Throws IdentError "PATH: reason" when the file cannot be written or the record is inconsistent
// (vectors of different lengths).
void write_record_csv(const std::string& path, const IdentRecord& rec);
// Throws IdentError "PATH:LINE: reason" (LINE 0 when the file cannot be opened).
IdentRecord read_record_csv(const std::string& path);

// Replacing a record file atomically (the daemon's record of a run):
// reserve_record_file() creates an empty temporary file beside `path` (".NAME.XXXXXX" in the same
// directory, mode 0644 before the umask) and returns its path — so a run is refused before it starts
// when the record could not be written; throws IdentError "record PATH: cannot be written: REASON
// (...)" naming the directory when it is missing or not writable by this process.
// commit_record_csv() writes `rec` into that temporary file, flushes it to disk and renames it over
// `path`: until then a previous file at `path` is kept as it was; on an error the temporary file is
// removed and IdentError is thrown. discard_record_file() removes an unused temporary file.
std::string reserve_record_file(const std::string& path);
void commit_record_csv(const std::string& tmp_path, const std::string& path, const IdentRecord& rec);
void discard_record_file(const std::string& tmp_path) noexcept;

}  // namespace hdtorque::ident
