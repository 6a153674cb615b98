// MasterHeartbeat: the master's CiA 301 heartbeat (COB-ID 0x700 + master node id, one byte, NMT
// state 0x05 operational), produced by the RT loop itself: BusCycle calls due_from_rt() once per
// cycle, whether or not an axis is active, so the heartbeat stops when the loop stops or stalls
// and the drives' heartbeat consumers (0x1016, written at boot) see the master as lost.
//
// One frame when the period has passed since the previous one (the first cycle sends at once). The
// schedule follows the loop's clock: after a stall longer than a period the next frame goes out at
// once and the schedule restarts from there (no burst of missed heartbeats).
#pragma once

#include <cstdint>

#include "common/rt_annotations.h"
#include "drivers/can/can_frame.h"
#include "drivers/canopen/cob_id.h"

namespace hdtorque::daemon {

class MasterHeartbeat {
 public:
  // node 1..127; period_ns 0 = no heartbeat.
  MasterHeartbeat(std::uint8_t node, std::int64_t period_ns) noexcept : node_(node), period_ns_(period_ns) {}

  // true (and the frame in f) when a heartbeat is due at now_ns.
  bool due_from_rt(std::int64_t now_ns, can::CanFrame& f) noexcept HDT_NONBLOCKING {
    if (period_ns_ <= 0) return false;
    if (started_ && now_ns < next_ns_) return false;
    next_ns_ = started_ && now_ns - next_ns_ < period_ns_ ? next_ns_ + period_ns_ : now_ns + period_ns_;
    started_ = true;
    f = can::CanFrame{};
    f.id = canopen::heartbeat_cob_id(node_);
    f.len = 1;
    f.data[0] = 0x05;  // NMT operational
    return true;
  }

 private:
  std::uint8_t node_;
  std::int64_t period_ns_;
  std::int64_t next_ns_ = 0;
  bool started_ = false;
};

}  // namespace hdtorque::daemon
