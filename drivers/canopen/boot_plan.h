// What the boot sequence (boot.h) does to a drive's object dictionary over SDO, as a list, and a
// check of that list and of the configured PDO mappings against the drive's EDS/DCF (eds.h).
// Non-RT (allocates).
//
// planned_sdo_writes() is the one place that says which objects BootSequence writes for a
// BootConfig; a unit test runs the real sequence against an in-process drive and requires the set
// of downloads it makes to equal this list, so the two cannot drift apart. planned_sdo_reads()
// does the same for the uploads (0x1000, 0x1018:01.., the PDO COB-IDs, 0x6072, 0x6061).
//
// check_boot_against_eds() reports, for one BootConfig and one EDS:
//  - every planned write: the object exists (the optional ones of optional_when_absent() may be
//    absent: the boot leaves them out), its data type has the size the boot writes, and its
//    access type is writable; every planned read: exists and is readable; the configuration's
//    own writes (sdo_writes) are left to the caller, which knows where they were configured;
//  - every PDO: its communication (0x14xx/0x18xx) and mapping (0x16xx/0x1Axx) objects exist, the
//    mapping has at least as many entry subindexes as the PDO maps; every mapped object exists, has
//    PDOMapping=1 and an access type for that direction (RPDO: written by the master, so rw, wo or
//    rww; TPDO: read, so ro, rw, rwr or const) and a data type of the mapped bit length;
//  - the device type: the low 16 bits of 0x1000's value (ParameterValue, else DefaultValue) are 402,
//    and the whole value equals BootConfig::expected_device_type when that is set (a 0x1000
//    without a value cannot be checked and is not reported).
// Each problem names the object, the EDS's name for it (or the boot's when absent), what the boot
// uses it for, the reason and a fix.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "drivers/canopen/boot.h"
#include "drivers/canopen/eds.h"
#include "drivers/canopen/object_dictionary.h"

namespace hdtorque::canopen {

struct PlannedWrite {
  enum class Purpose : std::uint8_t {
    pdo_cob_id,             // 0x14xx/0x18xx:01 (disable, then enable)
    pdo_mapping_count,      // 0x16xx/0x1Axx:00
    pdo_mapping_entry,      // 0x16xx/0x1Axx:01..
    pdo_transmission_type,  // 0x14xx/0x18xx:02
    cycle_period,           // 0x1006:00
    sync_counter_overflow,  // 0x1019:00
    heartbeat_producer,     // 0x1017:00
    mode_of_operation,      // 0x6060:00
    step_down_torque,       // 0x6071:00 = 0 before the mapping
    step_down_controlword,  // 0x6040:00 = 0x0000 (disable voltage) before the mapping
    abort_connection,       // 0x6007:00, the drive's reaction when the master's heartbeat stops
    heartbeat_consumer,     // 0x1016:01, the drive's consumer of the master's heartbeat
    pdo_inhibit_time,       // 0x18xx:03 = 0 (TPDOs sent on SYNC), optional
    pdo_event_timer,        // 0x18xx:05 = 0 (TPDOs sent on SYNC), optional
    interpolation_period,   // 0x60C2:01, optional
    interpolation_index,    // 0x60C2:02, optional
    max_torque,             // 0x6072:00 (read back), optional
    configured_sdo,         // an entry of BootConfig::sdo_writes (entry = its position)
  };
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  DataType type = DataType::unsigned32;  // what the boot encodes (its size is what goes on the bus)
  Purpose purpose = Purpose::cycle_period;
  int pdo = -1;        // position in BootConfig::pdos for the PDO purposes, else -1
  int entry = -1;      // mapping entry (0-based) for PdoMappingEntry, else -1
  std::string what;    // "communication cycle period", "TPDO1 mapping entry 2", ...
};

struct PlannedRead {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  DataType type = DataType::unsigned32;
  std::string what;    // "device type", "vendor id", "mode of operation display"
  int pdo = -1;        // position in BootConfig::pdos for a PDO's COB-ID, else -1
};

// Writes the boot leaves out when the drive does not have the object (with an EDS that lacks it;
// without an EDS when the drive aborts with 0x06020000 / 0x06090011): 0x1006, 0x60C2:01/:02,
// 0x6072, 0x18xx:03/:05. (0x1019 is also left out when the EDS lacks it, but a configured SYNC
// counter then stays a problem of the EDS check.)
bool optional_when_absent(PlannedWrite::Purpose p);

// Sets cfg.eds_known, cfg.eds_name and cfg.absent: the objects of the boot that may be left out
// (0x1006, 0x1019, 0x60C2:01/:02, 0x6072, the sync TPDOs' :03/:05) and that the EDS does not have.
void apply_eds_facts(BootConfig& cfg, const EdsFile& eds, const std::string& eds_name);

// Each (index, subindex) the boot downloads, once, in the order of its first write.
std::vector<PlannedWrite> planned_sdo_writes(const BootConfig& cfg);
// Each (index, subindex) the boot uploads, in order.
std::vector<PlannedRead> planned_sdo_reads(const BootConfig& cfg);

struct EdsProblem {
  enum class Kind : std::uint8_t {
    write,        // a planned write (write is set)
    read,         // a planned read (read is set)
    pdo_object,   // a PDO's communication or mapping object (pdo set, write set)
    mapped,       // an object mapped into a PDO (pdo, entry set)
    device_type,  // 0x1000's value
  };
  Kind kind = Kind::write;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::string name;     // the EDS's ParameterName, or the boot's description when absent
  std::string reason;   // "absent from the EDS", "read-only (AccessType ro)", ...
  std::string fix;      // what to change
  int line = 0;         // line in the EDS (0 when absent)
  std::optional<PlannedWrite> write;
  std::optional<PlannedRead> read;
  int pdo = -1;         // BootConfig::pdos position
  int entry = -1;       // mapping entry (0-based)
};

std::vector<EdsProblem> check_boot_against_eds(const BootConfig& cfg, const EdsFile& eds);

// "0x1006:00".
std::string object_label(std::uint16_t index, std::uint8_t subindex);

}  // namespace hdtorque::canopen
