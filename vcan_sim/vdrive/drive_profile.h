// Drive profile of hd-vdrive (--profile FILE, with --eds): what a vendor drive does with its objects
// that its EDS cannot state — the base of 0x6071 (rated torque or rated current × torque constant),
// the gear of the emulated actuator, whether 0x6072 clips the command, which objects carry the
// position and the torque sensor and in which units, and whether a synchronous TPDO keeps its
// inhibit time. Keys: docs/vdrive.md. Non-RT (set-up only).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace hdtorque {
class ConfigNode;
}

namespace hdtorque::vdrive {

struct ObjectRef {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  int line = 0;  // where the profile names it (0: a default)
};

// "0x6076:00", "0x203B:1", "0x6064" (sub-index 0); false when not of that form.
bool parse_object_ref(const std::string& text, ObjectRef& out);
std::string object_ref_text(const ObjectRef& r);  // "0x6076:00"

enum class RatedBase : std::uint8_t {
  torque,   // 0x6071 per mille of a rated torque object (mNm or uNm)
  current,  // per mille of a rated current object (mA or A) × torque constant
};

enum class PositionSide : std::uint8_t { motor, output };

struct DriveProfile {
  std::string file;  // for messages (empty: the built-in defaults)
  std::optional<std::uint32_t> device_type;  // 0x1000; replaces the EDS value
  int device_type_line = 0;

  RatedBase rated_base = RatedBase::torque;
  ObjectRef rated_object{0x6076, 0, 0};
  double rated_unit = 1e-3;             // Nm (Torque) or A (Current) per unit of the object
  double torque_constant_nm_per_a = 0;  // Current only

  double gear_ratio = 1.0;       // motor revolutions per output revolution (the plant's angle is the motor's)
  double gear_efficiency = 1.0;  // output torque = ratio × efficiency × motor torque

  bool max_torque_clip = true;  // 0x6072, where the dictionary has it, clips 0x6071

  ObjectRef position_object{0x6064, 0, 0};
  std::int64_t position_counts_per_rev = 0;  // 0: the plant's encoder counts_per_rev
  PositionSide position_side = PositionSide::motor;

  std::optional<ObjectRef> sensor_object;  // none: 0x2110 (0.01 Nm) where the dictionary has it
  double sensor_mv_per_nm = 0;
  double sensor_offset_mv = 0;
  double sensor_noise_mv = 0;  // standard deviation of added white noise

  bool tpdo_inhibit_sync = true;  // a synchronous TPDO keeps its inhibit time (communication sub 3)
};

// Loads a profile file (top-level keys, strict). ConfigError "FILE:LINE: key: reason" on problems.
DriveProfile load_drive_profile(const std::string& path);
DriveProfile load_drive_profile(hdtorque::ConfigNode& root);

}  // namespace hdtorque::vdrive
