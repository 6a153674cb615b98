// ControllerDesign: what the design of a ControllerConfig produces, as a plain value: the
// discretised blocks of the TorqueController (controller.h) as biquad cascades, the AFC's loop
// tables and the derived cycle counts. design_torque_controller() (daemon/design/, non-RT, may
// throw DesignError) computes it; the TorqueController is constructed from it and designs nothing.
//
// For the sample period T = config.period_s:
//     model     P_d(z)             bilinear P (the internal model)
//     qim_pinv  [Q_im P^-1]_d(z)   bilinear of the continuous product (IMC)
//     qdo       Q_do,d(z)          bilinear Butterworth, pre-warped at the cut-off if dob.prewarp
//     qdo_pinv  Q_do,d(z) P_d^-1(z) with the coincident z = -1 pole/zero pairs cancelled (DOB)
//     afc_tables               phase advance conj(G)/|G| and G on [0, Nyquist] (afc.h: Afc::Tables)
//     settle_cycles            S = ceil(2 / (f_do T)), steps without adaptation after a hold
//     reference_delay_cycles   τ_Qim(0) / T + L, the delay of the nominal reference response
#pragma once

#include <cstdint>

#include "daemon/control/afc.h"
#include "daemon/control/controller_config.h"
#include "daemon/control/filters.h"

namespace hdtorque::control {

struct ControllerDesign {
  ControllerConfig config;        // what was designed (the controller keeps it)
  SosCascade model, qim_pinv, qdo_pinv, qdo;
  Afc::Tables afc_tables;
  std::uint32_t settle_cycles = 0;
  double reference_delay_cycles = 0.0;
};

}  // namespace hdtorque::control
