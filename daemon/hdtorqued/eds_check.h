// Checks each axis that names its drive's EDS or DCF (`axes[].eds`) against that file, before
// anything touches the bus: `hdtorqued --check-config` and the service's start-up run it (non-RT).
//
// What is checked (drivers/canopen/boot_plan.h does the object-level work on the BootConfig that
// make_boot_config() builds for the axis, so the check follows the boot):
//  - every object the boot writes exists, has the written size and a writable access type; every
//    object it reads (0x1000, 0x1018:01.., 0x6061, and 0x6076 for the rated torque) exists and is
//    readable, 0x6076 as a 32-bit value;
//  - every PDO the axis uses exists (0x14xx/0x18xx and 0x16xx/0x1Axx), its mapping has room for
//    the mapped objects, and every mapped object (0x6040, 0x6071; 0x6041, the sensor object,
//    0x6064; the sample counter when mapped) exists, is mappable in that direction and has the
//    mapped bit length;
//  - the device type in the EDS (0x1000, ParameterValue or DefaultValue) is a CiA 402 device and
//    equals the one the boot expects (axes[].identity.device_type); the vendor and product numbers
//    of [DeviceInfo] equal axes[].identity.vendor_id / product_code when those are given.
// Each problem is one line
//   FILE:LINE: key.path: 0xIIII:SS "name" in EDSFILE: reason; fix
// where key.path is the configuration key that makes the boot use the object (FILE:LINE its line,
// or the line of axes[].eds when the key is not in the file) and EDSFILE the `eds:` value as
// written. An EDS that cannot be read or parsed is one line at axes[].eds. Without `eds:` an axis
// is not checked.
#pragma once

#include <string>
#include <vector>

#include "daemon/config/daemon_config.h"

namespace hdtorque::daemon {

std::vector<std::string> check_axes_against_eds_non_rt(const DaemonConfig& cfg);

}  // namespace hdtorque::daemon
