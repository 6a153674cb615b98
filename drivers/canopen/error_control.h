// Master-side error control: heartbeat consumer (with reboot detection) and EMCY consumer (with
// storm limiting). Both are fed frames and CLOCK_MONOTONIC time; neither allocates, locks or blocks,
// so they may run on any thread (the daemon runs them on its non-RT socket thread).
//
// HeartbeatConsumer: frames 0x700 + node. A heartbeat with state 0x00 is a boot-up: expected after
// the master's own NMT reset (expect_bootup()), otherwise a reboot of the drive (Event::rebooted:
// the drive lost its configuration; the master must zero torque and re-run the boot sequence).
// Timeout: no heartbeat within timeout_ns of the last one (or of arm()) -> Event::timed_out, once;
// the next heartbeat gives Event::recovered.
//
// EmcyConsumer: frames 0x080 + node, 8 bytes. More than storm_max messages within storm_window_ns
// -> Event::storm once, further messages in the window are counted as suppressed (the owner should
// not log each); a code 0x0000 is an error reset.
#pragma once

#include <array>
#include <cstdint>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/nmt.h"

namespace hdtorque::canopen {

class HeartbeatConsumer {
 public:
  enum class Event : std::uint8_t {
    none,           // nothing new (same state as before, or not our frame)
    state_changed,  // first heartbeat or a new NMT state
    boot_up,        // boot-up that was expected
    rebooted,       // boot-up that was not expected
    timed_out,      // heartbeat lost
    recovered,      // heartbeat back after a timeout
    malformed,      // 0x700 + node with a bad length or state byte
  };

  HeartbeatConsumer(std::uint8_t node, std::int64_t timeout_ns);

  Event on_frame(const can::CanFrame& f, std::int64_t now_ns);
  Event poll(std::int64_t now_ns);
  // Start supervising from now even before the first heartbeat arrives.
  void arm(std::int64_t now_ns);
  void disarm() { armed_ = false; }
  // The next boot-up is ours (we sent NMT reset).
  void expect_bootup() { bootup_expected_ = true; }

  bool alive() const { return armed_ && !timed_out_ && seen_; }
  bool timed_out() const { return timed_out_; }
  NmtState state() const { return state_; }
  std::int64_t last_seen_ns() const { return last_ns_; }
  std::uint32_t timeouts() const { return timeouts_; }
  std::uint32_t reboots() const { return reboots_; }
  std::uint8_t node() const { return node_; }
  std::int64_t timeout_ns() const { return timeout_ns_; }

 private:
  std::uint8_t node_;
  std::int64_t timeout_ns_;
  bool armed_ = false;
  bool seen_ = false;
  bool timed_out_ = false;
  bool bootup_expected_ = false;
  NmtState state_ = NmtState::boot_up;
  std::int64_t last_ns_ = 0;
  std::uint32_t timeouts_ = 0;
  std::uint32_t reboots_ = 0;
};

class EmcyConsumer {
 public:
  enum class Event : std::uint8_t { none, emcy, error_reset, storm, suppressed, malformed };

  EmcyConsumer(std::uint8_t node, std::uint32_t storm_max = 10, std::int64_t storm_window_ns = 1'000'000'000);

  Event on_frame(const can::CanFrame& f, std::int64_t now_ns);

  const EmcyMessage& last() const { return last_; }
  bool error_active() const { return active_; }
  std::uint32_t received() const { return received_; }
  std::uint32_t suppressed() const { return suppressed_; }
  std::uint32_t malformed() const { return malformed_; }
  // Last up to 8 messages, newest at history(0).
  const EmcyMessage& history(std::size_t i) const;
  std::size_t history_size() const { return hist_count_; }

 private:
  std::uint8_t node_;
  std::uint32_t storm_max_;
  std::int64_t window_ns_;
  std::int64_t window_start_ns_ = 0;
  std::uint32_t in_window_ = 0;
  bool storm_ = false;
  bool active_ = false;
  EmcyMessage last_{};
  std::array<EmcyMessage, 8> hist_{};
  std::size_t hist_head_ = 0;
  std::size_t hist_count_ = 0;
  std::uint32_t received_ = 0;
  std::uint32_t suppressed_ = 0;
  std::uint32_t malformed_ = 0;
};

}  // namespace hdtorque::canopen
