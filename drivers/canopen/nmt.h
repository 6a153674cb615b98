// NMT (CiA 301 §7.2.8.3): network management commands, boot-up and heartbeat codecs, and a
// device-side NMT slave with heartbeat producer.
//
// NMT command: COB-ID 0x000, 2 bytes [command specifier, node id (0 = all nodes)].
//   0x01 start (-> Operational), 0x02 stop (-> Stopped), 0x80 enter pre-operational,
//   0x81 reset node (application), 0x82 reset communication.
// Error control: COB-ID 0x700 + node, 1 byte = state: 0x00 boot-up, 0x04 stopped,
//   0x05 operational, 0x7F pre-operational (bit 7 is the node-guarding toggle and is masked).
// All codecs are pure and RT-safe.
#pragma once

#include <cstdint>
#include <optional>

#include "drivers/can/can_frame.h"

namespace hdtorque::canopen {

enum class NmtCommand : std::uint8_t {
  start = 0x01,
  stop = 0x02,
  enter_pre_operational = 0x80,
  reset_node = 0x81,
  reset_communication = 0x82,
};

enum class NmtState : std::uint8_t {
  boot_up = 0x00,
  stopped = 0x04,
  operational = 0x05,
  pre_operational = 0x7F,
};

const char* nmt_command_name(NmtCommand c);
const char* nmt_state_name(NmtState s);

struct NmtMessage {
  NmtCommand command = NmtCommand::start;
  std::uint8_t node = 0;  // 0 = broadcast
};

can::CanFrame encode_nmt(NmtCommand command, std::uint8_t node);
// nullopt: not COB-ID 0x000, length != 2, or unknown command specifier.
std::optional<NmtMessage> decode_nmt(const can::CanFrame& f);

struct HeartbeatMessage {
  std::uint8_t node = 0;
  NmtState state = NmtState::boot_up;
};

can::CanFrame encode_heartbeat(std::uint8_t node, NmtState state);
inline can::CanFrame encode_bootup(std::uint8_t node) { return encode_heartbeat(node, NmtState::boot_up); }
// nullopt: not 0x701..0x77F, length != 1, RTR, or a state byte that is not one of the four.
std::optional<HeartbeatMessage> decode_heartbeat(const can::CanFrame& f);

// Device-side NMT slave + heartbeat producer (state machine, transport-free).
//
// After construction the node is in Initialisation; boot(now) moves it to Pre-operational and
// queues the boot-up frame. NMT commands addressed to the node (or broadcast) change the state;
// reset node / reset communication report the reset through the returned action (the owner
// resets its application or communication objects and calls boot() again).
// Heartbeat: one frame every producer_time_ms (0x1017, 0 = off), from the time of boot().
class NmtSlave {
 public:
  enum class Action : std::uint8_t { none, state_changed, reset_node, reset_communication };

  explicit NmtSlave(std::uint8_t node_id);

  // Enters Pre-operational, queues the boot-up message, restarts the heartbeat timer.
  void boot(std::int64_t now_ns);
  // Feed every received frame; returns what the owner must do. Frames not for NMT: None.
  Action on_frame(const can::CanFrame& f, std::int64_t now_ns);
  // Heartbeat producer; call often (at least every period). Queues a heartbeat when due.
  void poll(std::int64_t now_ns);
  // Next frame to transmit (boot-up, heartbeat), oldest first.
  bool pop_tx(can::CanFrame& out);

  void set_heartbeat_period_ms(std::uint16_t ms, std::int64_t now_ns);
  std::uint16_t heartbeat_period_ms() const { return heartbeat_ms_; }
  // Test/fault injection hook: stop producing heartbeats without changing state.
  void set_heartbeat_muted(bool muted) { muted_ = muted; }

  NmtState state() const { return state_; }
  bool booted() const { return booted_; }
  bool pdo_allowed() const { return booted_ && state_ == NmtState::operational; }
  bool sdo_allowed() const { return booted_ && state_ != NmtState::stopped; }
  std::uint8_t node_id() const { return node_; }

 private:
  void queue(const can::CanFrame& f);
  std::uint8_t node_;
  NmtState state_ = NmtState::boot_up;
  bool booted_ = false;
  bool muted_ = false;
  std::uint16_t heartbeat_ms_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  can::CanFrame tx_[4]{};
  std::uint8_t tx_head_ = 0;
  std::uint8_t tx_count_ = 0;
};

}  // namespace hdtorque::canopen
