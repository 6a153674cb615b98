// Master-side boot sequence of one CiA 402 drive (docs/canopen.md), transport-free:
//
//   1. NMT reset communication (0x82) to the node; wait for its boot-up (0x700+id, 0x00) within
//      bootup_timeout_ns.
//   2. SDO upload 0x1000:00; its low 16 bits must be 402 (0x0192); the whole value must equal
//      expected_device_type when that is set. Upload 0x1018:01 (and :02..:04 when expected values
//      are configured) and compare.
//   3. Step down (step_down): 0x6071:00 = 0 (target torque), then 0x6040:00 = 0x0000 (disable
//      voltage: from every CiA 402 state but Fault to Switch on disabled, power stage off), so that a
//      drive left enabled by a master that died keeps no torque while it is reconfigured.
//   3b. For each configured PDO, in the order CiA 301 requires for re-mapping:
//      upload comm:01 (its bit 30 is kept in both writes below), comm:01 = COB-ID | 0x80000000
//      (disable), for a TPDO sent on SYNC comm:03 = 0 (inhibit time) and comm:05 = 0 (event
//      timer), map:00 = 0, map:01..n = entries, map:00 = n, comm:01 = COB-ID (enable),
//      comm:02 = transmission type.
//   3c. The configuration's own writes (sdo_writes), in order.
//   4. 0x1006:00 = communication cycle period (us) — with a SYNC counter (sync_counter_overflow
//      2..240) as 0x1006 = 0, 0x1019:00 = overflow, 0x1006 = period, because CiA 301 lets 0x1019
//      change only while 0x1006 is 0 —, 0x60C2:01/:02 = the period as interpolation time,
//      0x1017:00 = heartbeat producer time (ms), [4b], 0x6072:00 = max torque and its read-back
//      (a lower value read back fails), 0x6060:00 = mode of operation (10 = CST), upload 0x6061:00
//      and require the same mode.
//      Optional objects (0x1006, 0x1019, 0x60C2, 0x6072, 0x18xx:03/:05): with the drive's EDS
//      facts (eds_known) those it lacks are not written, one log line each; without them the
//      0x60C2, 0x6072 and 0x18xx:03/:05 writes are skipped with a log line when the drive answers
//      abort 0x06020000 / 0x06090011.
//   4b. Master supervision (master_node_id != 0): 0x6007:00 = abort connection option (what the
//      drive does on a heartbeat consumer timeout: 1 fault, 2 disable voltage, 3 quick stop), then
//      0x1016:01 = master node id << 16 | consumer time (ms); each read back and compared. A drive
//      without the object (abort 0x06020000 / 0x06090011) fails the boot with a message naming it,
//      unless require_heartbeat_consumer is false (then the step and its read-back are skipped and
//      logged).
//   5. NMT start (0x01).
// Each SDO uses the timeout and retry policy (retries after a timeout only; an abort fails the
// step). A failure names the step, object and abort code: BootError::message() gives e.g.
//   "boot node 5: step 'set mode of operation 0x6060:00 = 10': SDO node 5 0x6060:00: abort 0x06090030 (...)".
// A boot-up from the node in the middle of the sequence (unexpected reboot) fails it.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/frame_io.h"
#include "drivers/canopen/interpolation.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/sdo.h"

namespace hdtorque::canopen {

inline constexpr std::uint32_t kDeviceProfile402 = 402;  // 0x0192, low 16 bits of 0x1000
inline constexpr std::uint32_t kDeviceProfile404 = 404;  // 0x0194: CiA 404 measuring device (a sensor amplifier)
inline constexpr std::int8_t kModeCyclicSyncTorque = 10;

// An object by index and subindex.
struct ObjectRef {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  friend bool operator==(const ObjectRef&, const ObjectRef&) = default;
};

// One write of the configuration's own list (`axes[].sdo`), made after the PDO mapping.
struct BootSdoWrite {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::vector<std::uint8_t> value;  // little endian, 1..4 bytes (the object's size)
  std::int64_t shown = 0;           // the value, for the log
  std::string label;                // where it was configured: "axes[0].sdo[1] (hdtorqued.yaml:42)"
};

struct ExpectedIdentity {
  std::optional<std::uint32_t> vendor_id;     // 0x1018:01
  std::optional<std::uint32_t> product_code;  // 0x1018:02
  std::optional<std::uint32_t> revision;      // 0x1018:03
  std::optional<std::uint32_t> serial;        // 0x1018:04
};

struct BootConfig {
  std::uint8_t node_id = 1;
  std::optional<std::uint32_t> expected_device_type;  // whole 0x1000 value; profile 402 always checked
  ExpectedIdentity identity;
  std::vector<PdoConfig> pdos;            // written in this order
  std::uint32_t cycle_period_us = 1000;   // 0x1006 (0 = leave alone)
  std::uint8_t sync_counter_overflow = 0; // 0x1019 (0 = not written: SYNC without counter), 2..240
  std::uint16_t heartbeat_producer_ms = 100;  // 0x1017 (0 = off)
  std::int8_t mode_of_operation = kModeCyclicSyncTorque;
  // The device profile 0x1000's low 16 bits must name (402 a drive; 404 a measuring device such as
  // a torque-sensor amplifier on its own node). Not a drive (404): no 0x6060/0x6061 steps either
  // (set_mode false), and the caller leaves out the drive-only ones (step_down, max torque, 0x60C2).
  std::uint32_t device_profile = kDeviceProfile402;
  bool set_mode = true;                   // 0x6060 = mode_of_operation, 0x6061 checked
  std::int64_t bootup_timeout_ns = 2'000'000'000;
  SdoPolicy sdo;
  bool reset_communication = true;        // false: skip NMT reset, assume the node is pre-operational
  bool start_node = true;                 // send NMT start at the end
  bool step_down = true;                  // 0x6071 = 0, 0x6040 = 0x0000 before the PDO mapping
  // Master supervision by the drive (0 = not written): the master's heartbeat node id and the
  // drive's consumer time 0x1016:01, the reaction 0x6007 on its timeout.
  std::uint8_t master_node_id = 0;
  std::uint16_t heartbeat_consumer_ms = 0;
  std::int16_t abort_connection_option = 3;  // CiA 402: 1 fault, 2 disable voltage, 3 quick stop
  bool require_heartbeat_consumer = true;    // false: a drive without 0x1016 / 0x6007 is accepted
  // 0x60C2:01/:02 = interpolation_period_of_us(cycle_period_us) (not written when cycle_period_us
  // is 0 or has no encoding).
  bool write_interpolation_period = true;
  // 0x6072 max torque (per mille of the rated torque), read back after the write: a drive that
  // reads back less (it clips the value) fails the boot naming both. nullopt: not written.
  std::optional<std::uint16_t> max_torque_permille;
  // PDO COB-IDs: upload comm:01 first and keep its bit 30 (no RTR) as the drive has it; bits 29..11
  // are written 0 (11-bit identifier), bit 31 set to disable and clear to enable.
  bool keep_cob_id_reserved_bits = true;
  // TPDOs with a synchronous transmission type (1..240): inhibit time :03 and event timer :05
  // written 0 while the PDO is disabled, so that neither delays nor adds a TPDO to the SYNC's.
  bool zero_sync_tpdo_timers = true;
  // The configuration's own writes, in order, after the PDO mapping and before 0x1006.
  std::vector<BootSdoWrite> sdo_writes;
  // What the drive's EDS says (boot_plan.h: apply_eds_facts()). eds_known false (no EDS): the
  // optional objects (0x60C2:01/:02, 0x6072, 0x18xx:03/:05) are written and skipped, with a log
  // line, when the drive aborts with 0x06020000 / 0x06090011; all others as always. eds_known
  // true: `absent` lists the optional objects and 0x1006 / 0x1019 the EDS lacks; they are not
  // written (one log line each, "0x1006:00 absent in FILE: not written"), every other write
  // must succeed.
  bool eds_known = false;
  std::vector<ObjectRef> absent;
  std::string eds_name;  // the EDS as the configuration names it, for the log
  bool is_absent(std::uint16_t index, std::uint8_t subindex) const;

  // The project's default process data for one CST axis (docs/canopen.md, "Frame table"):
  //   RPDO1: 0x6040:00 controlword U16, 0x6071:00 target torque I16           (4 bytes)
  //   TPDO1: 0x6041:00 statusword U16, 0x2110:00 sensor torque I16 (0.01 Nm), 0x6064:00 position I32
  //          (8 bytes)
  static BootConfig default_cst(std::uint8_t node);
};

struct BootStep {
  enum class Kind : std::uint8_t { nmt_reset, wait_boot_up, upload, download, nmt_start };
  Kind kind = Kind::upload;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::vector<std::uint8_t> value;      // download value (LE)
  // Upload check: value & check_mask must equal check_value (when check is set).
  bool check = false;
  std::uint32_t check_mask = 0xFFFFFFFFu;
  std::uint32_t check_value = 0;
  std::string what;                     // "check device type 0x1000:00"
  // A drive without this object (abort 0x06020000 / 0x06090011): when `missing` is set, the boot
  // fails with it as the reason, or (skip_if_missing) logs it and skips this step and the next
  // `skip_after` steps (its read-back).
  std::string missing;
  bool skip_if_missing = false;
  std::uint8_t skip_after = 0;
  std::string skip_note;  // the log line's reason when skipped ("canopen.require_heartbeat_consumer is false")
  // A PDO COB-ID download whose value depends on what step `cob_source` uploaded (its bit 30 is
  // kept); `value` then holds the COB-ID without that bit until the step begins. -1: none.
  int cob_source = -1;
  // Upload check of a read-back that must not be below check_value (0x6072).
  bool check_at_least = false;
};

struct BootError {
  std::size_t step = 0;
  std::string step_what;
  SdoError sdo;            // code None when the failure is not an SDO abort
  std::string reason;      // "boot-up timeout", "device type 0x00020191 is not a CiA 402 drive", ...
  std::string message(std::uint8_t node) const;
};

class BootSequence {
 public:
  enum class Status : std::uint8_t { idle, running, done, failed };

  explicit BootSequence(BootConfig cfg);

  void start(std::int64_t now_ns);
  // Feed every received frame (from the node's non-RT socket). true if consumed.
  bool on_frame(const can::CanFrame& f, std::int64_t now_ns);
  void poll(std::int64_t now_ns);
  bool pop_tx(can::CanFrame& out);
  // Earliest time poll() must be called (timeouts); 0 when not running.
  std::int64_t deadline_ns() const;

  Status status() const { return status_; }
  const BootError& error() const { return error_; }
  const std::vector<BootStep>& steps() const { return steps_; }
  std::size_t current_step() const { return step_; }
  const BootConfig& config() const { return cfg_; }
  // Values read during the sequence (0x1000, 0x1018:01..04, 0x6061), for logs.
  std::uint32_t device_type() const { return device_type_; }
  // One line per finished step ("SDO download 0x6060:00 = 10 -> ok"); cleared on start().
  const std::vector<std::string>& log() const { return log_; }

 private:
  void build_steps();
  void begin_step(std::int64_t now_ns);
  void step_done(std::int64_t now_ns);
  void on_sdo_failed(const BootStep& st, std::int64_t now_ns);  // retry, skip or fail the step
  bool check_upload(const BootStep& st, std::span<const std::uint8_t> d);  // false: failed
  void fail(std::string reason, const SdoError& sdo = {});
  void queue(const can::CanFrame& f);

  BootConfig cfg_;
  std::vector<BootStep> steps_;
  std::size_t step_ = 0;
  Status status_ = Status::idle;
  BootError error_;
  SdoClient sdo_;
  int attempt_ = 0;
  std::int64_t bootup_deadline_ns_ = 0;
  std::uint32_t device_type_ = 0;
  std::vector<std::uint32_t> read_;  // value uploaded by each step (0 when none)
  std::vector<std::string> absent_log_;  // "0x1006:00 absent in FILE: not written", from build_steps()
  std::vector<std::string> log_;
  std::vector<can::CanFrame> tx_;
};

struct BootResult {
  bool ok = false;
  BootError error;
  std::vector<std::string> log;
  std::uint32_t device_type = 0;  // 0x1000 as read (0 when the boot failed before reading it)
  std::string message(std::uint8_t node) const { return ok ? "ok" : error.message(node); }
};

// Runs the sequence over a blocking FrameIo (non-RT start-up thread). `log` receives one line per
// step; `other` receives frames that were not part of the sequence (heartbeats of other nodes, ...).
BootResult run_boot_non_rt(FrameIo& io, const BootConfig& cfg,
                           const std::function<void(const std::string&)>& log = {},
                           const FrameSink& other = {});

}  // namespace hdtorque::canopen
