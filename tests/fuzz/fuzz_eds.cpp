// Fuzz target eds: the CiA 306 EDS/DCF reader (drivers/canopen/eds.h parse_eds_string) and the
// boot's check against it (boot_plan.h check_boot_against_eds) on arbitrary text, i.e. what
// `hdtorqued --check-config` does with a vendor's file that is broken, odd or hostile.
//
// Input: the EDS text itself (seeds: small files with each vendor quirk the reader accepts).
// Properties besides "no crash, no UB, no hang":
//   - every rejection is a canopen::EdsError whose text starts with "fuzz.eds:LINE:";
//   - an accepted file: every VAR and subentry has a data type and one of the six access types,
//     find() returns an entry with the asked index and subindex, the mapping helpers agree with the
//     access type, value() is the ParameterValue when there is one;
//   - the check of the default CST boot against it returns (problems or none), each problem with a
//     name, a reason and a fix.
#include <cstddef>
#include <cstdint>
#include <string>

#include "drivers/canopen/boot_plan.h"
#include "drivers/canopen/eds.h"
#include "tests/fuzz/fuzz_input.h"

namespace co = hdtorque::canopen;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;  // the parts of an EDS that matter are small; keeps runs fast
  const std::string text(reinterpret_cast<const char*>(data), size);
  co::EdsFile eds;
  try {
    eds = co::parse_eds_string(text, "fuzz.eds");
  } catch (const co::EdsError& e) {
    FUZZ_CHECK(std::string(e.what()).rfind("fuzz.eds:", 0) == 0);
    return 0;
  }
  // Any other exception escapes and is a crash: --check-config catches only EdsError from here.
  for (const co::EdsObject& o : eds.objects) {
    if (o.is_sub || o.object_type == 0x7) {
      FUZZ_CHECK(o.data_type != 0);
      FUZZ_CHECK(o.readable() || o.writable());
      FUZZ_CHECK(!o.rpdo_mappable() || (o.pdo_mapping && o.writable()));
      FUZZ_CHECK(!o.tpdo_mappable() || (o.pdo_mapping && o.readable()));
      const co::EdsObject* f = eds.find(o.index, o.subindex);
      FUZZ_CHECK(f != nullptr && f->index == o.index && f->subindex == o.subindex);
      FUZZ_CHECK(eds.has_index(o.index));
    }
    if (o.parameter_value) FUZZ_CHECK(&o.value() == &*o.parameter_value);
    (void)co::parse_eds_number(o.value(), 127);
  }
  for (const co::EdsProblem& p : co::check_boot_against_eds(co::BootConfig::default_cst(1), eds)) {
    FUZZ_CHECK(!p.name.empty() && !p.reason.empty() && !p.fix.empty());
  }
  return 0;
}
