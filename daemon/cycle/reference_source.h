// ReferenceSource: an axis' external torque reference as the RT cycle sees it (the product's is the
// shared-memory exchange of daemon/law/external_reference.h; the cycle never includes it).
//
// Per cycle k, for an axis that has one (also while the axis is off or not controlled):
//   read_from_rt()            in the cycle's read phase, before the law's update: the client's
//                             newest command, if any, which the law's update then uses;
//   publish_from_rt(applied)  in the cycle's write phase, after the one clamp: what was applied in
//                             cycle k (u_k as sent in the RPDO) and the law's state after its update
//                             (LawOutput::report), published to the client as the state block.
// Both must not allocate, lock, log, throw or block.
#pragma once

#include <cstdint>

#include "daemon/cycle/axis_law.h"

namespace hdtorque::daemon {

inline constexpr std::uint32_t kLawFaultDrive = 1u << 0;           // statusword fault bit
inline constexpr std::uint32_t kLawFaultStale = 1u << 1;           // TPDOs stale (max_missed_tpdos)
inline constexpr std::uint32_t kLawFaultNotControlling = 1u << 2;  // the law's output is not applied (u = 0)

// What the cycle did with the axis in cycle k, after every clamp.
struct ReferenceApplied {
  std::uint64_t cycle = 0;       // cycle number k
  std::int64_t sync_ns = 0;      // CLOCK_MONOTONIC of SYNC k
  double y_nm = 0.0;             // sensor torque used this cycle
  double u_nm = 0.0;             // torque sent in this cycle's RPDO
  std::uint16_t statusword = 0;
  std::uint32_t fault_flags = 0; // kLawFault*
  LawReport law;                 // the law's state after this cycle's update
};

class ReferenceSource {
 public:
  virtual ~ReferenceSource() = default;
  virtual void read_from_rt() noexcept = 0;
  virtual void publish_from_rt(const ReferenceApplied& applied) noexcept = 0;
};

}  // namespace hdtorque::daemon
