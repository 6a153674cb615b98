// Fuzz target vdrive: the virtual drive (vcan_sim/vdrive) as one device under attack: its SDO server
// with the real object dictionary and hooks, PDO re-mapping over SDO, NMT slave, RPDO latching, the
// CiA 402 device state machine, SYNC handling with the plant, and the fault-injection command parser.
//
// Input: a sequence of operations, one byte each (low 3 bits) plus arguments:
//   0..3 a frame (FuzzInput::frame(), ids biased to node 1: 0x000 NMT, 0x080 SYNC, 0x201 RPDO1,
//        0x301 RPDO2, 0x601 SDO, 0x701)
//   4 poll after a time step (1 byte × 1 ms)      5 poll after a long step (1 byte × 100 ms)
//   6 a fault-injection command built from a word list and fuzzed numbers/words
//   7 power_on again
// Properties besides "no crash, no UB, no uncaught exception":
//   - torque is applied only in CiA 402 Operation enabled (as on a real drive, the NMT state does not
//     gate it: out of Operational the last 0x6071 stays applied unless 0x6007 reacts), and never
//     above 0x6072 × 0x6076;
//   - the statusword object always decodes to the state machine's state;
//   - every frame sent is a classic 11-bit frame of at most 8 bytes from node 1 (or SYNC-free ids);
//   - a silent drive sends nothing.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "drivers/canopen/cob_id.h"
#include "drivers/cia402/cia402.h"
#include "tests/fuzz/fuzz_input.h"
#include "vcan_sim/vdrive/virtual_drive.h"

namespace can = hdtorque::can;
namespace vd = hdtorque::vdrive;

namespace {

std::string word(hdtorque::fuzz::FuzzInput& in) {
  static const char* const kWords[] = {
      "heartbeat", "silent", "reboot", "fault", "tpdo", "sdo", "plant", "on", "off", "drop", "all",
      "delay", "resume", "abort", "clear", "*", "ripple_scale", "noise_std_nm", "torque_limit_nm",
      "gravity_torque_nm", "sensor_stuck", "sensor_spike_nm", "encoder_stuck", "resonance_scale.0",
      "damping_scale.1", "resonance_scale.", "0", "1", "-1", "0x2310", "0x6071", "1e308", "-1e308",
      "nan", "inf", "4294967296", "99999999999999999999", "resonance_scale.99999999999999999999",
      "0x", "1e-320", "1000", "1001", "65535"};
  const std::uint8_t c = in.u8();
  if (c < 200) return kWords[c % (sizeof kWords / sizeof kWords[0])];
  // A fuzzed word: up to 12 printable bytes.
  std::string w;
  const unsigned n = c % 13;
  for (unsigned i = 0; i < n; ++i) {
    const auto b = static_cast<char>(0x21 + in.u8() % 94);
    w.push_back(b);
  }
  return w;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hdtorque::fuzz::FuzzInput in(data, size);
  vd::VdriveConfig cfg;
  cfg.plant.noise_std_nm = 0.0;
  vd::VirtualDrive drive(cfg);
  std::int64_t now = 1'000'000'000;
  drive.power_on(now);

  auto check = [&] {
    const double u = drive.applied_command_nm();
    FUZZ_CHECK(std::isfinite(u));
    if (u != 0.0) {
      FUZZ_CHECK(drive.state_machine().torque_allowed());
      const double max_nm = static_cast<double>(drive.od().find(hdtorque::cia402::kObjMaxTorque, 0)->raw) *
                            static_cast<double>(drive.od().find(hdtorque::cia402::kObjRatedTorque, 0)->raw) * 1e-6;
      FUZZ_CHECK(std::fabs(u) <= max_nm * (1.0 + 1e-9));
    }
    const auto sw = static_cast<std::uint16_t>(drive.od().find(hdtorque::cia402::kObjStatusword, 0)->raw);
    FUZZ_CHECK(hdtorque::cia402::decode_statusword(sw) == drive.state_machine().state());
    can::CanFrame f;
    int sent = 0;
    while (drive.pop_tx(f)) {
      FUZZ_CHECK(!drive.silent());
      FUZZ_CHECK(!f.extended && !f.error && f.len <= 8 && f.id <= 0x7FF);
      FUZZ_CHECK(++sent < 4096);
    }
  };

  for (int step = 0; step < 400 && !in.empty(); ++step) {
    const std::uint8_t op = in.u8() & 0x07u;
    switch (op) {
      case 4:
        now += static_cast<std::int64_t>(in.u8()) * 1'000'000;
        drive.poll(now);
        break;
      case 5:
        now += static_cast<std::int64_t>(in.u8()) * 100'000'000;
        drive.poll(now);
        break;
      case 6: {
        std::string text = word(in);
        const unsigned extra = in.u8() % 5;
        for (unsigned i = 0; i < extra; ++i) text += " " + word(in);
        (void)drive.command(text, now);
        break;
      }
      case 7:
        drive.power_on(now);
        break;
      default:
        drive.on_frame(in.frame({0x000, 0x080, 0x080, 0x201, 0x201, 0x301, 0x601, 0x601, 0x701}), now);
        break;
    }
    check();
  }
  return 0;
}
