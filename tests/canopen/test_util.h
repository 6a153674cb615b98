// Helpers for the canopen unit tests: frames from candump text, so expectations read like the bus.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/frame_log.h"

namespace hdtorque::canopen::test {

// F and C are one letter so that expectations read like candump lines.
// NOLINTNEXTLINE(readability-identifier-naming)
inline can::CanFrame F(const std::string& candump) {
  can::CanFrame f;
  EXPECT_TRUE(from_candump(candump, f)) << candump;
  return f;
}

// NOLINTNEXTLINE(readability-identifier-naming)
inline std::string C(const can::CanFrame& f) { return to_candump(f); }

}  // namespace hdtorque::canopen::test
