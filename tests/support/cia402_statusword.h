// The minimal CiA 402 device state machine of the simulated drives in tests/daemon (cycle_test.cpp,
// whole_cycle_test.cpp, ident_run_test.cpp, torque_path_test.cpp, external_reference_test.cpp):
// the statusword a drive without faults reports after a controlword, and the same for a drive
// with a fault flag (reset on bit 7).
// Header-only, no dependencies; allocation-free, so it may run inside the cycle's I/O calls.
#pragma once

#include <cstdint>

namespace hdtorque::test {

// The statusword after controlword `cw` in a drive without faults: Switch on disabled 0x0240 (also
// whenever "enable voltage" is clear), Ready to switch on 0x0221 (shutdown), Switched on 0x0223
// (switch on, from ready or operation enabled), Operation enabled 0x0227 (enable operation, from
// switched on or operation enabled); any other controlword leaves `sw` as it is.
inline std::uint16_t cia402_statusword_after(std::uint16_t sw, std::uint16_t cw) noexcept {
  const std::uint16_t c = cw & 0x0F;
  if ((cw & 0x02) == 0) return 0x0240;
  if (c == 0x06) return 0x0221;
  if (c == 0x07 && (sw == 0x0221 || sw == 0x0227)) return 0x0223;
  if (c == 0x0F && (sw == 0x0223 || sw == 0x0227)) return 0x0227;
  return sw;
}

// The same for a drive that may be in Fault (`fault`; the statusword it reports then is the drive's
// own): a controlword with bit 7 (fault reset) clears `fault` and gives Switch on disabled 0x0240;
// any other controlword leaves both as they are. Without a fault: as above.
inline std::uint16_t cia402_statusword_after(std::uint16_t sw, std::uint16_t cw, bool& fault) noexcept {
  if (fault) {
    if (cw & 0x80) {
      fault = false;
      return 0x0240;
    }
    return sw;
  }
  return cia402_statusword_after(sw, cw);
}

}  // namespace hdtorque::test
