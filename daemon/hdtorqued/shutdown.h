// shutdown_axes_non_rt: hdtorqued's stop sequence for the axes of one bus (supervisor thread), with
// its clock, the RT loop's stop and the log injected (ShutdownIo) so that tests drive it.
//
//   1. every axis that takes part (request != off): request ramp_down; wait until each reports
//      ramp_done, at most shutdown.ramp_ms + 500 ms (×20 in lockstep) — else a warning;
//   2. request disable; wait until each reports ready to switch on / switch on disabled / fault,
//      at most 500 ms (5 s in lockstep) — else a warning;
//   3. request off for every axis; wait until the loop's off sequences ended (safety.off_cycles
//      RPDOs of zero torque and safety.off_controlword, cycle.h) and two more cycles passed (at most
//      200 ms + off_cycles periods, ×20 in lockstep); stop the RT loop;
//   4. NMT enter pre-operational to every node on the non-RT FrameIo. A send that fails (e.g. a full
//      transmit queue, ENOBUFS) is retried 10 times 2 ms apart; a frame still not sent is logged as
//      an error naming the node and the I/O's last error, and the remaining nodes are still sent
//      theirs. A final line says either that all nodes went pre-operational or how many did not.
// Nothing here fails the shutdown: the counts are returned for the caller (the service exits 0).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "daemon/cycle/cycle.h"
#include "daemon/config/daemon_config.h"
#include "drivers/canopen/frame_io.h"

namespace hdtorque::daemon {

class ShutdownIo {
 public:
  enum class Level : std::uint8_t { info, warn, error };
  virtual ~ShutdownIo() = default;
  virtual std::int64_t now_ns() = 0;
  virtual void sleep_ms(int ms) = 0;
  virtual std::uint64_t cycles() = 0;  // cycles completed by the RT loop so far
  virtual void stop_rt_loop() = 0;     // returns once the RT loop has ended
  virtual void log(Level level, const std::string& line) = 0;
};

struct ShutdownResult {
  bool ramp_done_in_time = true;
  bool disabled_in_time = true;
  std::size_t nmt_unsent = 0;  // nodes whose NMT enter pre-operational frame could not be sent
};

// `axes[i]` is the shared state of cfg.axes[i] (BusCycle::axis(i)); `nrt` the non-RT socket.
ShutdownResult shutdown_axes_non_rt(const DaemonConfig& cfg, const std::vector<AxisShared*>& axes,
                                    canopen::FrameIo& nrt, ShutdownIo& io);

}  // namespace hdtorque::daemon
