// The AFC warm-start map of an axis (control/afc_map.h) as a file (docs/afc-map.md), kept across
// restarts in the state directory (tare_store.h: `state_directory`):
//   <state directory>/<instance>.<axis>.afcmap      YAML, format hdtorque-afc-map, version 1
// The file records what it is valid for: the actuator's identity (0x1018 as read at the boot), the
// hash of the controller's discretised design (plant model, IMC, DOB, period, delay), the gear
// ratio, the harmonics and the bins. A map that does not match all of them is not used (one log
// line naming the first difference). Written atomically (temporary file, fsync, rename, fsync of
// the folder). Non-RT (file I/O).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "daemon/control/afc_map.h"
#include "daemon/control/controller.h"

namespace hdtorque::daemon {

inline constexpr int kAfcMapVersion = 1;
inline constexpr const char* kAfcMapFormat = "hdtorque-afc-map";

// CiA 301 0x1018:01..04.
struct ActuatorIdentity {
  std::uint32_t vendor_id = 0, product_code = 0, revision = 0, serial = 0;
  bool operator==(const ActuatorIdentity&) const = default;
};
std::string to_string(const ActuatorIdentity& id);

// What a map is valid for.
struct AfcMapValidity {
  ActuatorIdentity identity;
  std::string design_hash;            // 16 hex digits (design_hash_non_rt)
  double period_s = 0.0;
  double gear_ratio = 0.0;
  std::vector<int> orders;            // the AFC's harmonics, in configuration order
  std::vector<double> speed_edges_rps;
  std::vector<double> load_edges_nm;
};

struct AfcMapFileEntry {
  int speed_bin = 0, load_bin = 0, order = 0;
  double a_nm = 0.0, b_nm = 0.0, revolutions = 0.0;
};

std::string afc_map_file_path(const std::string& state_dir, const std::string& instance, const std::string& axis);

// FNV-1a (64 bit) over the period, the loop delay and every discretised coefficient of the
// controller (model, IMC, DOB inverse, DOB filter), each printed with 9 significant digits.
std::string design_hash_non_rt(const control::TorqueController& ctl);

// The validity of `map` for this axis and drive.
AfcMapValidity afc_map_validity(const control::AfcMap& map, const ActuatorIdentity& id, const std::string& design_hash,
                                double period_s, double gear_ratio);

// The valid entries of `entries` (a table of `map`'s shape) as file entries.
std::vector<AfcMapFileEntry> afc_map_file_entries(const control::AfcMap& map,
                                                  const std::vector<control::AfcMapEntry>& entries);

// "" on success, else why (naming the file and the error). axis: a comment in the file.
std::string write_afc_map_non_rt(const std::string& path, const std::string& axis, const AfcMapValidity& v,
                                 const std::vector<AfcMapFileEntry>& entries);

struct AfcMapFile {
  bool found = false;        // no file: cold start
  std::string error;         // "FILE:LINE: key: reason" for a file that exists but is not a valid map
  AfcMapValidity validity;
  std::vector<AfcMapFileEntry> entries;
};
AfcMapFile read_afc_map_non_rt(const std::string& path);

// "" when a map valid for `file` may be used where `expected` holds, else the first difference
// ("actuator identity differs: file vendor 0x..., drive vendor 0x...").
std::string afc_map_mismatch(const AfcMapValidity& file, const AfcMapValidity& expected);

// Non-RT, while the RT side does not use the table: the file's entries into map's table (all
// others cleared); returns how many were taken.
std::size_t load_afc_map_entries_non_rt(const AfcMapFile& f, control::AfcMap& map);

}  // namespace hdtorque::daemon
