// VirtualDrive: a CiA 301 / CiA 402 drive in cyclic synchronous torque mode with a simulated
// actuator behind it, transport-free: fed received frames and CLOCK_MONOTONIC time, it queues the
// frames to send (drained by the owner with pop_tx()). hd-vdrive puts it on a SocketCAN socket; the
// unit tests drive it frame by frame.
//
// Built from drivers/canopen (ObjectDictionary, SdoServer, NmtSlave, DevicePdos, EMCY codec) and
// drivers/cia402 (DeviceStateMachine). Object dictionary: see make_object_dictionary() in the .cpp
// and config/hd-vdrive.eds (a test checks that both agree).
//
// Cycle on SYNC k+1 (identical to hdtorque-sim):
//   1. advance the plant by one period (lockstep: 0x1006, or period_s when 0x1006 = 0; realtime: the
//      elapsed CLOCK_MONOTONIC time) with the command latched at SYNC k;
//   2. latch the newest RPDO received since SYNC k: 0x6040 → state machine, 0x6071 → the command for
//      the next period (u = 0x6071‰ × 0x6076, clamped to ±0x6072‰; 0 unless Operation enabled, mode 10
//      and NMT Operational);
//   3. sample the plant into 0x6041, 0x2110, 0x6064, 0x606C, 0x6077, the SYNC's counter byte into
//      0x2111 (0x1019 > 1; 0 otherwise) and send the due TPDOs.
// SYNC counter: 0x1019 (0, or 2..240) may only be written while 0x1006 = 0 (abort 0x08000022
// otherwise); a SYNC whose length does not match 0x1019 is still processed and reported once with
// EMCY 0x8240.
// So a command sent after SYNC k first shows in the sample taken at SYNC k+2.
//
// Master supervision, as on a real drive (CiA 301 / 402): heartbeat consumer 0x1016:01 (node id <<
// 16 | time ms; starts with the first heartbeat of that node; no heartbeat for the consumer time →
// EMCY 0x8130) and abort connection option 0x6007 (its reaction, also on NMT Stopped and on NMT
// reset communication / node: 0 no action, 1 Fault, 2 disable voltage, 3 quick stop; the torque is
// removed at once by 1..3). Out of NMT Operational nothing else happens: no new RPDO, the last
// 0x6071 stays applied. Optional (off by default, a real drive does not do it by itself): SYNC
// missing for max(sync_timeout_cycles × 0x1006, sync_timeout_min_s) (wall clock) in Operation
// enabled → EMCY 0x8700; no new RPDO for rpdo_timeout_cycles SYNCs → EMCY 0x8250; each removes the
// torque at once and puts the drive in Fault. Every state other than Operation enabled applies zero
// torque. Fault reset (rising edge of controlword bit 7) sends the EMCY "error reset" (0x0000) and
// clears 0x1001.
//
// Vendor drive emulation (cfg.eds_path set, hd-vdrive --eds): the object dictionary is the file's
// (objects, access, defaults, limits, PDO count and mapping capacity, identity; DeviceInfo fills an
// identity the file leaves empty). The behaviour above is attached to the entries the file has; an
// object the file lacks is not there (SDO 0x06020000) and its part of the simulation is left out
// (no 0x1006: the lockstep step is period_s; no 0x6072: no clipping; no 0x2110: no sensor unless the
// profile names one). cfg.profile says what the EDS cannot: 0x6071 in per mille of rated torque
// (mNm / uNm object) or of rated current (mA / A object) × torque constant, then × gear ratio ×
// efficiency = the plant's (output) torque; the position and sensor objects and their scaling;
// synchronous TPDOs keep their inhibit time (communication sub 3), measured on the drive's clock
// (lockstep: SYNC count × period). Problems with the file or the profile: EdsError / ConfigError
// from the constructor.
//
// Threads: one owner thread. The frame path does not allocate except inside OD hooks that run on SDO
// writes (set-up traffic), fault injection and reboot.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/device_pdo.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/sdo_server.h"
#include "drivers/cia402/device.h"
#include "vcan_sim/plant/plant.h"
#include "vcan_sim/vdrive/vdrive_config.h"

namespace hdtorque::vdrive {

inline constexpr std::uint32_t kDeviceType = 0x00020192;  // CiA 402 servo drive, profile 402
inline constexpr std::uint16_t kObjSensorTorque = 0x2110;  // INTEGER16, 0.01 Nm
inline constexpr std::uint16_t kObjSampleSyncCounter = 0x2111;  // UNSIGNED8, counter of the sample's SYNC
inline constexpr std::uint16_t kEmcySyncLength = 0x8240;  // unexpected SYNC data length (CiA 301)
inline constexpr std::uint16_t kEmcyCommunication = 0x8100;

// Builds the drive's object dictionary with default values (no hooks) — what the EDS describes.
void add_standard_objects(canopen::ObjectDictionary& od, const VdriveConfig& cfg);

class VirtualDrive {
 public:
  explicit VirtualDrive(const VdriveConfig& cfg);
  VirtualDrive(const VirtualDrive&) = delete;
  VirtualDrive& operator=(const VirtualDrive&) = delete;

  // Power on: boot-up message, Pre-operational, CiA 402 Switch on disabled.
  void power_on(std::int64_t now_ns);
  // Every received frame.
  void on_frame(const can::CanFrame& f, std::int64_t now_ns);
  // Timers: heartbeat, SDO timeout, SYNC supervision, realtime plant, scripted faults by time. Call at
  // least every millisecond.
  void poll(std::int64_t now_ns);
  // Next frame to send, oldest first.
  bool pop_tx(can::CanFrame& out);

  // Fault injection (the same words in the YAML script, on the control socket and in tests):
  //   heartbeat on|off        stop / resume the heartbeat (NMT state unchanged)
  //   silent on|off           send nothing at all (the drive still listens and simulates)
  //   reboot                  power cycle: torque off, OD defaults, boot-up again (the plant keeps moving)
  //   fault CODE              raise a fault: torque off, EMCY CODE, 0x603F = CODE, CiA 402 Fault
  //   tpdo drop N|all         send no TPDO for the next N SYNCs (all: until `tpdo resume`)
  //   tpdo delay CYCLES       send each TPDO CYCLES SYNCs late; `tpdo resume` ends drop and delay
  //   sdo abort IDX SUB|* CODE  answer SDO requests to IDX:SUB with abort CODE; `sdo abort clear`
  //   sdo ignore IDX SUB|* [N|all]  give no answer at all to the next N requests to IDX:SUB (default
  //                           all); `sdo answer` lifts every ignore
  //   plant NAME VALUE        Plant::set_parameter_non_rt (ripple_scale, resonance_scale.0, ...)
  // Returns "" on success or the reason for refusing the command. Non-RT.
  std::string command(const std::string& text, std::int64_t now_ns);

  // Introspection (tests, logs).
  canopen::ObjectDictionary& od() { return od_; }
  const plant::Plant& plant() const { return plant_; }
  plant::Plant& plant() { return plant_; }
  const cia402::DeviceStateMachine& state_machine() const { return sm_; }
  canopen::NmtState nmt_state() const { return nmt_.state(); }
  std::uint64_t sync_count() const { return sync_count_; }
  // TPDO jitter (VdriveConfig::tpdo_jitter): when the next held TPDO is due (INT64_MAX: none).
  std::int64_t next_tx_due_ns() const;
  double applied_command_nm() const { return u_latched_nm_; }
  std::uint32_t boot_count() const { return boots_; }
  // Heartbeat consumer: supervising (a heartbeat seen since 0x1016:01 was set), and its timeouts.
  bool heartbeat_consumer_armed() const { return hb_consumer_armed_; }
  std::uint64_t heartbeat_consumer_timeouts() const { return hb_consumer_timeouts_; }
  bool silent() const { return silent_; }
  // SDO requests left unanswered by `sdo ignore`.
  std::uint64_t sdo_requests_ignored() const { return sdo_ignored_; }
  // Period the plant advances per SYNC in lockstep (s).
  double cycle_period_s() const;
  // SYNC supervision bound in ns (0: off).
  std::int64_t sync_timeout_ns() const;
  // With an EDS: objects of the file that could not be taken (one line each).
  const std::vector<std::string>& eds_notes() const { return eds_notes_; }
  // The plant's measured (sensor) torque of the latest SYNC's sample [output Nm]: what a sensor
  // node (sensor_node.h) sends for that SYNC.
  double plant_sensor_torque_nm() const { return last_sensor_nm_; }
  // Output torque (plant Nm) per 0x6071 step as the dictionary stands now.
  double output_nm_per_permille() const;

 private:
  void build_od();
  void build_od_from_eds();
  void bind_profile();
  void set_sensor_from_plant(double sensor_torque_nm);
  void set_position_from_plant(const plant::PlantOutputs& o);
  void reboot(std::int64_t now_ns, bool reset_application);
  void on_sync(const can::CanFrame& f, std::int64_t now_ns);
  // The parts of on_frame(), by the frame's kind.
  void on_nmt(const can::CanFrame& f, std::int64_t now_ns);
  void on_heartbeat(const can::CanFrame& f, std::int64_t now_ns);
  void on_sdo_request(const can::CanFrame& f, std::int64_t now_ns);
  bool sdo_fault_injected(const can::CanFrame& f);  // an ignored or aborted request (command "sdo ...")
  void keep_rpdo(const can::CanFrame& f);
  // The "tpdo ..." and "sdo ..." commands of command(), w = the words.
  std::string tpdo_command(const std::vector<std::string>& w);
  std::string sdo_command(const std::vector<std::string>& w);
  void latch_rpdos();
  void update_inputs_from_plant();
  void raise_fault(std::uint16_t emcy_code, std::uint8_t error_register_bits);
  void send_emcy(std::uint16_t code, std::uint8_t manufacturer0 = 0);
  // The 0x6007 reaction to a lost connection (`code`: the error code of a fault reaction).
  void abort_connection(std::uint16_t code);
  void queue(const can::CanFrame& f);
  void apply_controlword(std::uint16_t cw);
  void advance_realtime(std::int64_t now_ns);
  void run_scripted_faults(std::int64_t now_ns);
  void drain_nmt();
  double commanded_torque_nm() const;

  VdriveConfig cfg_;
  canopen::ObjectDictionary od_;
  std::unique_ptr<canopen::SdoServer> sdo_;
  std::unique_ptr<canopen::DevicePdos> pdos_;
  canopen::NmtSlave nmt_;
  cia402::DeviceStateMachine sm_;
  plant::Plant plant_;

  // Cached entry pointers (resolved in build_od()).
  canopen::OdEntry* e_controlword_ = nullptr;
  canopen::OdEntry* e_statusword_ = nullptr;
  canopen::OdEntry* e_target_torque_ = nullptr;
  canopen::OdEntry* e_max_torque_ = nullptr;
  canopen::OdEntry* e_rated_torque_ = nullptr;
  canopen::OdEntry* e_position_ = nullptr;
  canopen::OdEntry* e_velocity_ = nullptr;
  canopen::OdEntry* e_torque_actual_ = nullptr;
  canopen::OdEntry* e_sensor_ = nullptr;
  canopen::OdEntry* e_error_code_ = nullptr;
  canopen::OdEntry* e_error_register_ = nullptr;
  canopen::OdEntry* e_mode_ = nullptr;
  canopen::OdEntry* e_mode_display_ = nullptr;
  canopen::OdEntry* e_cycle_period_ = nullptr;
  canopen::OdEntry* e_sync_overflow_ = nullptr;
  canopen::OdEntry* e_sample_counter_ = nullptr;
  canopen::OdEntry* e_abort_connection_ = nullptr;
  canopen::OdEntry* e_hb_consumer_ = nullptr;
  bool hb_consumer_armed_ = false;
  std::int64_t hb_consumer_last_ns_ = 0;
  std::uint64_t hb_consumer_timeouts_ = 0;
  bool sync_length_reported_ = false;

  // Scaling (profile): target torque ‰ × raw rated value × torque_per_pm_raw_ = plant torque (Nm).
  double torque_per_pm_raw_ = 1e-6;
  double rated_nm_per_raw_ = 1e-3;  // motor rated torque per raw unit of the rated object
  double gear_ = 1.0;               // ratio × efficiency
  bool clip_max_torque_ = true;
  bool position_from_encoder_ = true;  // the plant's encoder counts as they are
  double position_counts_per_rad_ = 0;
  bool sensor_from_profile_ = false;
  double last_sensor_nm_ = 0.0;
  std::mt19937_64 sensor_rng_;
  std::normal_distribution<double> sensor_noise_{0.0, 1.0};
  std::int64_t drive_time_ns_ = 0;  // the drive's clock for TPDO inhibit times
  std::vector<std::string> eds_notes_;

  std::vector<can::CanFrame> tx_;  // outbox (reserved; drained by pop_tx)
  std::size_t tx_head_ = 0;

  // RPDOs received since the last SYNC (latest per COB-ID), applied at the next SYNC.
  std::array<can::CanFrame, 4> pending_rpdo_{};
  std::array<bool, 4> pending_valid_{};

  double u_latched_nm_ = 0.0;
  std::uint64_t sync_count_ = 0;
  std::uint64_t syncs_without_rpdo_ = 0;
  std::int64_t last_sync_ns_ = 0;
  std::int64_t last_plant_ns_ = 0;
  std::int64_t start_ns_ = 0;
  std::int64_t now_ns_ = 0;  // time of the frame or poll being handled
  bool plant_running_ = false;
  bool supervising_sync_ = false;
  bool was_nmt_operational_ = false;
  std::uint32_t boots_ = 0;

  // Fault injection.
  bool silent_ = false;
  std::int64_t tpdo_drop_remaining_ = 0;  // -1: until resumed
  std::uint32_t tpdo_delay_cycles_ = 0;
  std::deque<std::pair<std::uint64_t, can::CanFrame>> delayed_tpdos_;  // (send at SYNC n, frame)
  // TPDO jitter: frames held until their release time (monotonic, so they keep their order).
  void queue_tpdo(const can::CanFrame& f, std::int64_t now_ns);
  void release_jittered(std::int64_t now_ns);
  double jitter_draw_s();
  std::deque<std::pair<std::int64_t, can::CanFrame>> jittered_tpdos_;
  std::int64_t last_release_ns_ = 0;
  std::uint64_t jitter_rng_ = 0;
  struct InjectedAbort {
    std::uint16_t index;
    std::uint8_t sub;
    bool any_sub;
    std::uint32_t code;
  };
  std::vector<InjectedAbort> sdo_aborts_;
  struct InjectedIgnore {
    std::uint16_t index;
    std::uint8_t sub;
    bool any_sub;
    std::int64_t remaining;  // -1: until `sdo answer`
  };
  std::vector<InjectedIgnore> sdo_ignores_;
  std::uint64_t sdo_ignored_ = 0;
  std::vector<bool> fault_done_;
};

}  // namespace hdtorque::vdrive
