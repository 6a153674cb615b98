// Device-side PDOs: creates the communication (0x1400../0x1800..) and mapping (0x1600../0x1A00..)
// objects in an ObjectDictionary, enforces the CiA 301 re-mapping rules on SDO writes, and moves
// values between the OD and PDO frames.
//
// Rules enforced (abort codes returned to the SDO client):
//   COB-ID sub 1: bits 0..29 may change only while bit 31 (not valid) is set -> else 0x06090030;
//     enabling a PDO whose mapping is invalid -> 0x06040043; 29-bit ids are refused (0x06090030).
//   Mapping sub 0 (count): writable only while the PDO is disabled -> else 0x08000022; count > 8 or
//     mapped length > 64 bits -> 0x06040042; an entry naming a missing object -> 0x06020000, an
//     object that is not mappable or has another length -> 0x06040041.
//   Mapping sub 1..8: writable only while the PDO is disabled and count == 0 -> else 0x08000022.
// RT path (device's SYNC handler): apply_rpdo_from_rt() and build_tpdo_from_rt() use entry pointers
// resolved when the mapping changed: no lookup, no allocation.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "drivers/can/can_frame.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/pdo.h"

namespace hdtorque::canopen {

enum class PdoRxResult : std::uint8_t { not_mine, applied, disabled, length_error };

class DevicePdos {
 public:
  DevicePdos(ObjectDictionary& od, std::uint8_t node_id);
  DevicePdos(const DevicePdos&) = delete;
  DevicePdos& operator=(const DevicePdos&) = delete;

  // Creates the objects of one PDO with `defaults` as their default values (set-up).
  void add(const PdoConfig& defaults);
  // Takes one PDO whose objects are already in the OD (e.g. from an EDS) and enforces the same
  // rules on them: communication sub 1 (and 2, 3 where present) and the mapping objects, whose
  // capacity is the number of mapping subentries present (at most 8 are used; a count above the
  // capacity aborts 0x06040042). TPDO inhibit time (sub 3) may change only while the PDO is not
  // valid (0x06090030 otherwise). false: sub 1 of the communication object or sub 0 of the mapping
  // object is missing (set-up).
  bool attach(PdoDirection dir, std::uint16_t number);
  // A synchronous TPDO whose inhibit time (communication sub 3, 100 us units) is not 0 is not sent
  // again before that time has passed since it was last sent (as real drives do). Off by default.
  void set_sync_inhibit(bool on) { sync_inhibit_ = on; }
  // Re-reads every PDO's objects from the OD (after od.reset_to_defaults()).
  void refresh();

  // RPDO: if `f` carries an enabled RPDO's COB-ID, writes its mapped values into the OD.
  PdoRxResult apply_rpdo_from_rt(const can::CanFrame& f);
  // True if `f` has the COB-ID of an enabled RPDO (to buffer it until SYNC). RT-safe.
  bool is_rpdo(const can::CanFrame& f) const;
  // TPDO `number`: builds the frame from the OD. false: not present, disabled or invalid mapping.
  bool build_tpdo_from_rt(std::uint16_t number, can::CanFrame& out);
  // On SYNC: builds every enabled synchronous TPDO that is due (transmission type n: every n-th SYNC).
  // Returns the number of frames written to out. `now_ns`: the device's time (for the inhibit time).
  std::size_t on_sync_from_rt(std::span<can::CanFrame> out, std::int64_t now_ns = 0);

  // Current configuration as seen in the OD (for tests/logs).
  bool current(PdoDirection dir, std::uint16_t number, PdoConfig& out) const;

 private:
  struct Slot {
    PdoConfig cfg;
    bool enabled = false;
    bool mapping_ok = false;
    std::array<OdEntry*, kPdoMaxEntries> targets{};
    std::uint32_t sync_count = 0;
    std::uint8_t capacity = kPdoMaxEntries;  // mapping subentries that exist
    OdEntry* inhibit = nullptr;              // TPDO communication sub 3, when present
    bool sent = false;                       // sent since the last (re)configuration
    std::int64_t last_sent_ns = 0;
  };
  void install_hooks(std::size_t slot_index);
  Slot* find_slot(PdoDirection dir, std::uint16_t number);
  void reload(Slot& s);
  SdoAbort check_mapping_count(const Slot& s, std::uint8_t count) const;

  ObjectDictionary& od_;
  std::uint8_t node_;
  std::vector<Slot> slots_;  // reserved at set-up; never reallocated after add()
  bool sync_inhibit_ = false;
};

}  // namespace hdtorque::canopen
