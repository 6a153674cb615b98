// AfcMapService: the AFC warm start of hdtorqued's axes (docs/afc-map.md) — the drive's identity
// (0x1018) read after each boot, the map file loaded and checked at the first boot (or the learnt
// table cleared when the identity changed at a later one), the verdicts of the check after the start
// logged, the map saved by `hdtorquectl afc save` and at a clean stop.
//
// Threads: prepare_non_rt(), after_boot_non_rt(), poll_events_non_rt() and save_at_stop_non_rt() on
// the supervisor thread; save_non_rt() on the control-socket thread (afc save) or the supervisor's
// (at stop). Lock: map_mu of each axis guards its identity (written after the boot, read by a save).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "daemon/config/afc_map_store.h"
#include "daemon/hdtorqued/axis_runtime.h"
#include "drivers/canopen/frame_io.h"

namespace hdtorque::daemon {

class AfcMapService {
 public:
  explicit AfcMapService(const DaemonConfig& config) : cfg_(config) {}

  // Once the axes are built (`axes`: their configuration and law, kept for the other calls): the map
  // file of each axis; a map not enabled is ready (empty) at once.
  void prepare_non_rt(const std::vector<std::unique_ptr<AxisRuntime>>& axes);
  // After a successful boot of axis i: reads 0x1018 on `nrt` (other frames to `dispatch`), loads and
  // checks the map (first boot), or clears the learnt table when the drive's identity changed (a
  // later boot). Logged.
  void after_boot_non_rt(std::size_t i, canopen::FrameIo& nrt, const canopen::FrameSink& dispatch);
  // Supervisor loop: one log line per warm-start verdict (accepted / discarded).
  void poll_events_non_rt();
  // Writes axis i's map to `file` ("" : its map file): from a snapshot, or after_stop directly from
  // the table (the RT loop has stopped). "" and `done` set on success, else why.
  std::string save_non_rt(std::size_t i, const std::string& file, bool after_stop, std::string& done);
  // The RT loop stopped: saves each enabled map (controller.afc.map.enabled).
  void save_at_stop_non_rt();

 private:
  struct AxisMap {
    std::mutex map_mu;
    ActuatorIdentity identity;        // guarded by map_mu
    bool identity_known = false;      // guarded by map_mu
    std::string map_path;
    bool map_loaded = false;          // entries were taken from map_path at this start
    std::uint32_t map_events_seen = 0;
  };

  const DaemonConfig& cfg_;
  const std::vector<std::unique_ptr<AxisRuntime>>* axes_ = nullptr;
  std::vector<std::unique_ptr<AxisMap>> maps_;  // one per axis, from prepare_non_rt()
};

}  // namespace hdtorque::daemon
