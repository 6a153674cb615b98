// SensorNode: a CiA 404 measuring amplifier with a torque sensor behind it, on its own node id, as
// hd-vdrive emulates it next to the drive (hd-vdrive --sensor-node ID, or vdrive.sensor_node in the
// YAML). Transport-free like VirtualDrive: fed received frames and CLOCK_MONOTONIC time, it queues
// the frames to send (pop_tx()).
//
// Its object dictionary (what a small amplifier with one input channel has, nothing more):
//   0x1000 device type (const; low 16 bits 404), 0x1001 error register, 0x1017 producer heartbeat
//   time (rw, default 0: no heartbeat until the master sets it), 0x1018:01..04 identity,
//   0x1800 / 0x1A00 TPDO1 (default COB-ID 0x180 + node id, transmission type 255: not sent on SYNC,
//   mapping 0x7130:01), CiA 301 re-mapping rules by SDO (DevicePdos),
//   0x7130:01 AI process value INTEGER16, 0x9130:01 AI process value INTEGER32 (both ro, mappable):
//   round((torque − offset_nm) / nm_per_count), clamped to the type, torque = the plant's measured
//   torque at the SYNC (set_measured_nm() before the SYNC frame) plus noise_nm Gaussian noise.
// NMT (reset communication / node: defaults again, boot-up), SDO expedited/segmented, a TPDO on
// every SYNC it is configured for (transmission type 1..240) while Operational.
// Fault injection (command(), the control socket's "sensor ..." words): `tpdo drop N|all`,
// `tpdo resume`, `heartbeat on|off`, `emcy CODE` (EMCY from the node, error register bit 0).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/device_pdo.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo_server.h"

namespace hdtorque::vdrive {

inline constexpr std::uint16_t kObjAiValue16 = 0x7130;  // CiA 404 AI process value, INTEGER16
inline constexpr std::uint16_t kObjAiValue32 = 0x9130;  // CiA 404 AI process value, INTEGER32

struct SensorNodeConfig {
  std::uint8_t node_id = 0;               // 0: no sensor node
  std::uint32_t device_type = 0x00000194; // 0x1000 (profile 404)
  double nm_per_count = 1e-4;             // output Nm per count of the process value
  double offset_nm = 0.0;                 // torque at count 0
  double noise_nm = 0.0;                  // standard deviation of the noise added per sample
  std::uint64_t seed = 7;
};

class SensorNode {
 public:
  explicit SensorNode(const SensorNodeConfig& cfg);
  SensorNode(const SensorNode&) = delete;
  SensorNode& operator=(const SensorNode&) = delete;

  void power_on(std::int64_t now_ns);
  // The plant's measured torque [output Nm] of the coming SYNC's sample.
  void set_measured_nm(double nm) { measured_nm_ = nm; }
  void on_frame(const can::CanFrame& f, std::int64_t now_ns);
  void poll(std::int64_t now_ns);
  bool pop_tx(can::CanFrame& out);
  // "tpdo drop N|all", "tpdo resume", "heartbeat on|off", "emcy CODE"; "" or the reason for refusing.
  std::string command(const std::string& text, std::int64_t now_ns);

  canopen::ObjectDictionary& od() { return od_; }
  canopen::NmtState nmt_state() const { return nmt_.state(); }
  std::uint64_t tpdos_sent() const { return tpdos_sent_; }
  std::uint8_t node_id() const { return cfg_.node_id; }

 private:
  void reboot(std::int64_t now_ns, bool reset_application);
  void drain_nmt();

  SensorNodeConfig cfg_;
  canopen::ObjectDictionary od_;
  std::unique_ptr<canopen::DevicePdos> pdos_;
  std::unique_ptr<canopen::SdoServer> sdo_;
  canopen::NmtSlave nmt_;
  canopen::OdEntry* e_ai16_ = nullptr;
  canopen::OdEntry* e_ai32_ = nullptr;
  double measured_nm_ = 0.0;
  std::int64_t now_ns_ = 0;
  std::int64_t drop_remaining_ = 0;  // -1: until `tpdo resume`
  std::uint64_t tpdos_sent_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  std::vector<can::CanFrame> tx_;
  std::size_t tx_head_ = 0;
};

}  // namespace hdtorque::vdrive
