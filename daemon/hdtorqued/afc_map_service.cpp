// The AFC warm start in the service (docs/afc-map.md): the map file loaded and checked after the
// boot, the verdicts of the check after the start logged, the map saved by `hdtorquectl afc save` and at
// a clean stop.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>

#include "daemon/hdtorqued/afc_map_service.h"

namespace hdtorque::daemon {

namespace {
constexpr std::int64_t kMs = 1000000;

const control::AfcMapConfig& map_config(const AxisConfig& c) { return c.controller.afc.map; }

AfcMapValidity validity_of(const AxisConfig& c, const TorqueLaw& law, const ActuatorIdentity& id) {
  return afc_map_validity(law.afc_map(), id, design_hash_non_rt(law.controller_non_rt()),
                          law.controller_config_non_rt().period_s, c.scaling.gear_ratio);
}
}  // namespace

void AfcMapService::prepare_non_rt(const std::vector<std::unique_ptr<AxisRuntime>>& axes) {
  axes_ = &axes;
  for (std::size_t i = 0; i < axes.size(); ++i) {
    const AxisRuntime& a = *axes[i];
    AxisMap& m = *maps_.emplace_back(std::make_unique<AxisMap>());
    m.map_path = afc_map_file_path(cfg_.state_directory, cfg_.instance, a.cfg->name);
    if (!map_config(*a.cfg).enabled) a.law->afc_map().ready_non_rt();  // learnt for `afc save` only
  }
}

void AfcMapService::after_boot_non_rt(std::size_t i, canopen::FrameIo& nrt, const canopen::FrameSink& dispatch) {
  const AxisRuntime& a = *(*axes_)[i];
  AxisMap& am = *maps_[i];
  if (!map_config(*a.cfg).enabled) return;  // the boot's frames stay as they were without a map
  canopen::SdoPolicy pol;
  pol.timeout_ns = static_cast<std::int64_t>(cfg_.canopen.sdo_timeout_ms) * kMs;
  pol.retries = 1;
  ActuatorIdentity id;
  std::string why;
  std::uint32_t* fields[4] = {&id.vendor_id, &id.product_code, &id.revision, &id.serial};
  for (std::uint8_t sub = 1; sub <= 4 && why.empty(); ++sub) {
    const auto r = canopen::sdo_upload_non_rt(nrt, a.cfg->node_id, 0x1018, sub, pol,
                                              [&dispatch](const can::CanFrame& f) { dispatch(f); });
    if (r.ok()) *fields[sub - 1] = static_cast<std::uint32_t>(r.value());
    else why = "0x1018:0" + std::to_string(sub) + ": " + r.message();
  }
  control::AfcMap& map = a.law->afc_map();
  {
    std::lock_guard<std::mutex> lk(am.map_mu);
    if (map.ready_from_any() && am.identity_known && why.empty() && !(am.identity == id)) {
      map.request_clear_non_rt();  // another actuator behind the node: the learnt ripple is not its own
      spdlog::warn("axis {}: AFC map: the drive's identity changed ({} -> {}): learnt map cleared", a.cfg->name,
                   to_string(am.identity), to_string(id));
    }
    am.identity = id;
    am.identity_known = why.empty();
  }
  if (map.ready_from_any()) return;  // not enabled, or a later boot
  if (!why.empty()) {
    spdlog::warn("axis {}: AFC map not used: the drive's identity could not be read ({}); cold start", a.cfg->name, why);
    map.ready_non_rt();
    return;
  }
  const AfcMapFile f = read_afc_map_non_rt(am.map_path);
  if (!f.found) {
    spdlog::info("axis {}: no AFC map in {}: cold start", a.cfg->name, am.map_path);
  } else if (!f.error.empty()) {
    spdlog::error("axis {}: AFC map ignored: {}; cold start", a.cfg->name, f.error);
  } else if (const std::string m = afc_map_mismatch(f.validity, validity_of(*a.cfg, *a.law, am.identity)); !m.empty()) {
    spdlog::warn("axis {}: AFC map {} discarded: {}; cold start", a.cfg->name, am.map_path, m);
  } else {
    const std::size_t n = load_afc_map_entries_non_rt(f, map);
    am.map_loaded = n > 0;
    spdlog::info("axis {}: AFC map {}: {} entries ({} harmonics, {} speed x {} load bins): warm start", a.cfg->name,
                 am.map_path, n, map.harmonic_count(), map.speed_bins(), map.load_bins());
  }
  am.map_events_seen = map.event_seq_from_any();
  map.ready_non_rt();
}

void AfcMapService::poll_events_non_rt() {
  for (std::size_t i = 0; i < axes_->size(); ++i) {
    const AxisRuntime& a = *(*axes_)[i];
    AxisMap& am = *maps_[i];
    const control::AfcMap& map = a.law->afc_map();
    const std::uint32_t seq = map.event_seq_from_any();
    if (seq == am.map_events_seen) continue;
    am.map_events_seen = seq;
    const control::AfcMapEvent e = map.event_non_rt();
    if (e.verdict == control::AfcMapVerdict::discarded) {
      spdlog::warn("axis {}: AFC map discarded after two revolutions: harmonic {} residual {:.4f} Nm > {:.4f} "
                   "Nm estimated without the map (at {:.2f} rps); adaptation restarts from zero",
                   a.cfg->name, e.order, e.residual_nm, e.level_nm, e.speed_rps);
    } else if (e.verdict == control::AfcMapVerdict::accepted) {
      spdlog::info("axis {}: AFC map kept after two revolutions: worst harmonic {} residual {:.4f} Nm, {:.4f} "
                   "Nm estimated without the map (at {:.2f} rps)",
                   a.cfg->name, e.order, e.residual_nm, e.level_nm, e.speed_rps);
    }
  }
}

std::string AfcMapService::save_non_rt(std::size_t i, const std::string& file, bool after_stop, std::string& done) {
  const AxisRuntime& a = *(*axes_)[i];
  AxisMap& am = *maps_[i];
  control::AfcMap& map = a.law->afc_map();
  const std::string path = file.empty() ? am.map_path : file;
  std::lock_guard<std::mutex> lk(am.map_mu);
  if (!am.identity_known)
    return map.config().enabled ? "the drive's identity (0x1018) has not been read: nothing to save the map for"
                                : "controller.afc.map.enabled is false: the drive's identity (0x1018), which the map "
                                  "records, is read only with the map enabled";
  if (!map.ready_from_any()) return "the AFC map is not loaded yet";
  std::vector<control::AfcMapEntry> table;
  if (after_stop) {
    table = map.entries_non_rt();
  } else {
    if (!map.take_snapshot_non_rt(2000)) return "the RT loop did not hand over the AFC map within 2 s";
    table = map.snapshot_non_rt();
  }
  const std::vector<AfcMapFileEntry> entries = afc_map_file_entries(map, table);
  if (entries.empty()) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "nothing converged to save: no bin adapted over %g motor revolutions (controller.afc.map."
                  "min_revolutions)",
                  map.config().min_revolutions);
    return b;
  }
  const std::string err = write_afc_map_non_rt(path, a.cfg->name, validity_of(*a.cfg, *a.law, am.identity), entries);
  if (!err.empty()) return err;
  done = std::to_string(entries.size()) + " entries in " + path;
  return "";
}

void AfcMapService::save_at_stop_non_rt() {
  for (std::size_t i = 0; i < axes_->size(); ++i) {
    const AxisRuntime& a = *(*axes_)[i];
    const AxisMap& am = *maps_[i];
    if (!map_config(*a.cfg).enabled || !a.law->afc_map().ready_from_any()) continue;
    std::string done;
    const std::string err = save_non_rt(i, "", true, done);
    if (err.empty()) {
      spdlog::info("axis {}: AFC map saved at stop: {}", a.cfg->name, done);
      continue;
    }
    // A map discarded at this start and nothing learnt since: it goes, so that it is not tried again.
    std::error_code ec;
    if (am.map_loaded && a.law->afc_map().discards_from_any() > 0 && std::filesystem::remove(am.map_path, ec)) {
      spdlog::info("axis {}: AFC map {} removed: discarded at this start, nothing converged since", a.cfg->name,
                   am.map_path);
      continue;
    }
    spdlog::info("axis {}: AFC map not saved at stop: {}", a.cfg->name, err);
  }
}

}  // namespace hdtorque::daemon
