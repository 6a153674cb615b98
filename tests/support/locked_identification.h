// The daemon's locked identification (`identify start mode=locked`, daemon/ident) on a simulated
// actuator, for tests: open loop, per CAN cycle k
//     y_k = sensor sample at SYNC k,   u_k = clamp(bias + e_k, ±limit),   recorded (e_k, u_k, y_k)
// and the drive applies u_k from SYNC k + 1 on (the bus's one-cycle delay; u before the first
// command is 0). Sample period 1 ms, the excitation's own table. Non-RT; header-only (links
// hdt_ident and hdt_plant).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include "daemon/ident/excitation.h"
#include "daemon/ident/record.h"
#include "vcan_sim/plant/plant.h"

namespace hdtorque::test {

inline ident::IdentRecord simulate_locked_identification(const plant::PlantConfig& pc, const ident::ExcitationConfig& ec,
                                                        std::uint64_t plant_seed, const std::string& axis = "sim",
                                                        double limit_nm = 98.0) {
  constexpr double kT = 1e-3;
  const ident::Excitation ex = ident::make_excitation(ec, kT);
  plant::Plant pl(pc, plant_seed);
  ident::IdentRecord rec = ident::start_record(ex, axis, 1, "open_loop");
  double u_prev = 0.0;
  for (std::size_t i = 0; i < ex.total_samples(); ++i) {
    const double y = pl.sample().sensor_torque_nm;
    const double e = ex.table[i % ex.table.size()];
    const double v = ec.bias_nm + e;
    const double u = std::fmax(-limit_nm, std::fmin(limit_nm, v));
    rec.excitation_nm.push_back(e);
    rec.u_nm.push_back(u);
    rec.y_nm.push_back(y);
    rec.saturated.push_back(std::fabs(v) > limit_nm ? 1 : 0);
    pl.advance(u_prev, kT);
    u_prev = u;
  }
  return rec;
}

}  // namespace hdtorque::test
