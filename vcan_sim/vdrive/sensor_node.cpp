#include "vcan_sim/vdrive/sensor_node.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/emcy.h"

namespace hdtorque::vdrive {

using canopen::Access;
using canopen::DataType;

SensorNode::SensorNode(const SensorNodeConfig& cfg) : cfg_(cfg), nmt_(cfg.node_id), rng_(cfg.seed) {
  tx_.reserve(64);
  od_.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::constant, cfg_.device_type);
  od_.add_var(0x1001, 0, "Error register", DataType::unsigned8, Access::read_only, 0);
  od_.add_var(0x1017, 0, "Producer heartbeat time (ms)", DataType::unsigned16, Access::read_write, 0);
  od_.add_var(0x1018, 0, "Identity object: highest sub-index", DataType::unsigned8, Access::constant, 4);
  od_.add_var(0x1018, 1, "Vendor-ID", DataType::unsigned32, Access::read_only, 0);
  od_.add_var(0x1018, 2, "Product code", DataType::unsigned32, Access::read_only, 0x48440404);
  od_.add_var(0x1018, 3, "Revision number", DataType::unsigned32, Access::read_only, 0x00010000);
  od_.add_var(0x1018, 4, "Serial number", DataType::unsigned32, Access::read_only, 1);
  od_.add_var(kObjAiValue16, 0, "AI input PV: highest sub-index", DataType::unsigned8, Access::constant, 1);
  od_.add_var(kObjAiValue16, 1, "AI input PV 1 (INTEGER16)", DataType::integer16, Access::read_only, 0, true);
  od_.add_var(kObjAiValue32, 0, "AI input PV: highest sub-index", DataType::unsigned8, Access::constant, 1);
  od_.add_var(kObjAiValue32, 1, "AI input PV 1 (INTEGER32)", DataType::integer32, Access::read_only, 0, true);
  pdos_ = std::make_unique<canopen::DevicePdos>(od_, cfg_.node_id);
  canopen::PdoConfig t1;
  t1.direction = canopen::PdoDirection::tpdo;
  t1.number = 1;
  t1.transmission_type = 255;  // event-driven by default: nothing on SYNC until configured
  t1.mapping.add(kObjAiValue16, 1, 16);
  pdos_->add(t1);
  // Inhibit time (100 us) and event timer (ms) of TPDO1, as an amplifier has them (not used on SYNC).
  od_.add_var(0x1800, 0, "TPDO1 communication parameter: highest sub-index", DataType::unsigned8, Access::constant, 5);
  od_.add_var(0x1800, 3, "TPDO1 inhibit time", DataType::unsigned16, Access::read_write, 0);
  od_.add_var(0x1800, 5, "TPDO1 event timer", DataType::unsigned16, Access::read_write, 0);
  sdo_ = std::make_unique<canopen::SdoServer>(od_, cfg_.node_id);
  e_ai16_ = od_.find(kObjAiValue16, 1);
  e_ai32_ = od_.find(kObjAiValue32, 1);
  if (canopen::OdEntry* hb = od_.find(0x1017, 0))
    hb->after_write = [this](canopen::OdEntry& e) { nmt_.set_heartbeat_period_ms(static_cast<std::uint16_t>(e.raw), now_ns_); };
}

void SensorNode::drain_nmt() {
  can::CanFrame f;
  while (nmt_.pop_tx(f)) tx_.push_back(f);
}

void SensorNode::power_on(std::int64_t now_ns) {
  now_ns_ = now_ns;
  reboot(now_ns, true);
}

void SensorNode::reboot(std::int64_t now_ns, bool reset_application) {
  od_.reset_to_defaults(reset_application ? 0x0000 : 0x1000, reset_application ? 0xFFFF : 0x1FFF);
  pdos_->refresh();
  sdo_->reset();
  nmt_.boot(now_ns);
  nmt_.set_heartbeat_period_ms(0, now_ns);
  drain_nmt();
}

void SensorNode::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  now_ns_ = now_ns;
  if (f.error || f.extended) return;
  if (f.id == canopen::kCobNmt) {
    const auto action = nmt_.on_frame(f, now_ns);
    if (action == canopen::NmtSlave::Action::reset_node) reboot(now_ns, true);
    else if (action == canopen::NmtSlave::Action::reset_communication) reboot(now_ns, false);
    drain_nmt();
    return;
  }
  if (f.id == canopen::kCobSync && !f.rtr && f.len <= 1) {
    if (!nmt_.pdo_allowed()) return;
    double nm = measured_nm_;
    if (cfg_.noise_nm > 0.0) nm += cfg_.noise_nm * noise_(rng_);
    const double counts = std::round((nm - cfg_.offset_nm) / cfg_.nm_per_count);
    e_ai16_->set_raw(static_cast<std::uint64_t>(static_cast<std::int64_t>(std::clamp(counts, -32768.0, 32767.0))));
    e_ai32_->set_raw(
        static_cast<std::uint64_t>(static_cast<std::int64_t>(std::clamp(counts, -2147483648.0, 2147483647.0))));
    std::array<can::CanFrame, 4> out{};
    const std::size_t n = pdos_->on_sync_from_rt(out, now_ns);
    for (std::size_t i = 0; i < n; ++i) {
      if (drop_remaining_ != 0) continue;
      tx_.push_back(out[i]);
      ++tpdos_sent_;
    }
    if (n > 0 && drop_remaining_ > 0) --drop_remaining_;
    return;
  }
  if (f.id == canopen::sdo_rx_cob_id(cfg_.node_id)) {
    sdo_->set_enabled(nmt_.sdo_allowed());
    if (!nmt_.sdo_allowed()) return;
    if (auto r = sdo_->on_frame(f, now_ns)) tx_.push_back(*r);
  }
}

void SensorNode::poll(std::int64_t now_ns) {
  now_ns_ = now_ns;
  nmt_.poll(now_ns);
  drain_nmt();
  if (auto r = sdo_->poll(now_ns)) tx_.push_back(*r);
}

bool SensorNode::pop_tx(can::CanFrame& out) {
  if (tx_head_ >= tx_.size()) {
    tx_.clear();
    tx_head_ = 0;
    return false;
  }
  out = tx_[tx_head_++];
  return true;
}

std::string SensorNode::command(const std::string& text, std::int64_t /*now_ns*/) {
  std::istringstream is(text);
  std::vector<std::string> w;
  for (std::string s; is >> s;) w.push_back(s);
  const std::string usage = "sensor commands: tpdo drop N|all, tpdo resume, heartbeat on|off, emcy CODE";
  if (w.empty()) return usage;
  if (w[0] == "tpdo" && w.size() == 2 && w[1] == "resume") {
    drop_remaining_ = 0;
    return "";
  }
  if (w[0] == "tpdo" && w.size() == 3 && w[1] == "drop") {
    if (w[2] == "all") {
      drop_remaining_ = -1;
      return "";
    }
    try {
      std::size_t pos = 0;
      const long long n = std::stoll(w[2], &pos, 0);
      if (pos != w[2].size() || n < 0) return "tpdo drop: '" + w[2] + "' is not a count or all";
      drop_remaining_ = n;
      return "";
    } catch (...) {
      return "tpdo drop: '" + w[2] + "' is not a count or all";
    }
  }
  if (w[0] == "heartbeat" && w.size() == 2 && (w[1] == "on" || w[1] == "off")) {
    nmt_.set_heartbeat_muted(w[1] == "off");
    return "";
  }
  if (w[0] == "emcy" && w.size() == 2) {
    try {
      std::size_t pos = 0;
      const unsigned long code = std::stoul(w[1], &pos, 0);
      if (pos != w[1].size() || code > 0xFFFF) return "emcy: '" + w[1] + "' is not a 16-bit code";
      canopen::EmcyMessage m;
      m.node = cfg_.node_id;
      m.code = static_cast<std::uint16_t>(code);
      m.error_register = code == 0 ? 0 : canopen::kErrRegGeneric;
      if (canopen::OdEntry* er = od_.find(0x1001, 0)) er->set_raw(m.error_register);
      tx_.push_back(canopen::encode_emcy(m));
      return "";
    } catch (...) {
      return "emcy: '" + w[1] + "' is not a 16-bit code";
    }
  }
  return "unknown sensor command '" + text + "' (" + usage + ")";
}

}  // namespace hdtorque::vdrive
