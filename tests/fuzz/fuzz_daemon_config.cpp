// Fuzz target daemon_config: hdtorqued's configuration loader and validator (daemon/hdtorqued
// load_daemon_config_string, through ConfigNode::load_string, the control library's controller and
// reference loaders and the control socket's loader) on arbitrary text, i.e. what
// `hdtorqued --check-config FILE` and the service do with a broken or hostile file.
//
// Input: the YAML text itself (seeds: the shipped configurations).
// Properties besides "no crash, no UB, no hang":
//   - every rejection is a hdtorque::ConfigError (the service catches only that one) whose text is
//     "fuzz.yaml:LINE: key.path: reason" with LINE >= 0;
//   - an accepted configuration obeys the cross-field rules the loader documents: 1..N axes with
//     unique node ids 1..127, PDO COB-IDs unique and clear of NMT/SYNC/SDO/heartbeat, TPDO deadline
//     below the period, Q_do cut-off below Nyquist, bus load within bus.max_load_percent, heartbeat
//     timeout above the heartbeat period, interface name 1..15 characters.
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>

#include "common/config_node.h"
#include "daemon/config/daemon_config.h"
#include "tests/fuzz/fuzz_input.h"

namespace dm = hdtorque::daemon;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;  // configuration files are small; keeps each run fast
  const std::string text(reinterpret_cast<const char*>(data), size);
  dm::DaemonConfig c;
  try {
    c = dm::load_daemon_config_string(text, "fuzz.yaml");
  } catch (const hdtorque::ConfigError& e) {
    const std::string what = e.what();
    FUZZ_CHECK(what.rfind("fuzz.yaml:", 0) == 0);
    FUZZ_CHECK(e.file() == "fuzz.yaml" && e.line() >= 0 && !e.reason().empty());
    return 0;
  }
  // Any other exception escapes and is a crash: the service would terminate on it.

  FUZZ_CHECK(!c.axes.empty());
  FUZZ_CHECK(!c.bus.interface.empty() && c.bus.interface.size() <= 15);
  FUZZ_CHECK(c.cycle.tpdo_deadline_us < c.cycle.period_us);
  FUZZ_CHECK(c.canopen.heartbeat_timeout_ms > c.canopen.heartbeat_period_ms);
  FUZZ_CHECK(dm::bus_load_percent(c) <= c.bus.max_load_percent);
  FUZZ_CHECK(c.cycle.lockstep || static_cast<double>(c.cycle.period_us - c.cycle.tpdo_deadline_us) >=
                                       dm::rpdo_wire_time_us(c) + dm::kRpdoMarginUs);
  FUZZ_CHECK(c.rt.prefault_stack_kib + dm::kStackReserveKib <= c.rt.stack_kib);
  std::set<unsigned> nodes;
  std::set<std::uint32_t> cobs;
  const double nyquist = 0.5 / c.period_s();
  for (const auto& ax : c.axes) {
    FUZZ_CHECK(ax.node_id >= 1 && ax.node_id <= 127);
    FUZZ_CHECK(nodes.insert(ax.node_id).second);
    for (std::uint32_t cob : {ax.tpdo_cob(), ax.rpdo_cob()}) {
      FUZZ_CHECK(cob != 0x000 && cob != 0x080 && !(cob >= 0x581 && cob <= 0x67F) && cob < 0x700);
      FUZZ_CHECK(cobs.insert(cob).second);
    }
    FUZZ_CHECK(ax.controller.dob.cutoff_hz < nyquist);
    FUZZ_CHECK(ax.controller.period_s == c.period_s());
    FUZZ_CHECK(ax.scaling.torque_limit_nm == ax.controller.torque_limit_nm);
  }
  return 0;
}
