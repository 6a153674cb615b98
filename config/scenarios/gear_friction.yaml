# Motor-side friction (LuGre: Coulomb, Stribeck, viscous, stiction at standstill by the bristle
# deflection), referred to the load side; otherwise quasi_constant.yaml, 3 s.
# Order of magnitude: the no-load running and starting torques of a size-32 Harmonic Drive gear at the
# input (some 0.03-0.05 Nm, Harmonic Drive CSF/CSG catalogue, "No Load Running Torque" and "Starting
# Torque") times the ratio 50 give 1.5-2.5 Nm at the output; the Stribeck speed and the bristle values
# are chosen (bristle stiffness: the presliding mode of the 10 kg m^2 load is sqrt(20 * 50 / 10) = 10 rad/s).
#   hdtorque-sim --scenario config/scenarios/gear_friction.yaml --controller dob_afc
description: gravity reference with motor-side Coulomb, Stribeck and viscous friction (LuGre)
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
  gear:
    friction:
      coulomb_nm: 1.5
      static_nm: 2.5
      stribeck_speed_rps: 0.2
      viscous_nm_s_per_rad: 0.008
      bristle_stiffness_nm_per_rad: 20
      bristle_damping_nm_s_per_rad: 1.0
reference:
  type: gravity
  amplitude_nm: 35.4
  gear_ratio: 50
controller:
  imc: {wc_rad_s: 200, order: 4}
  dob: {order: 4, cutoff_hz: 180, prewarp: true}
  afc:
    mode: dob
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 3.5}
      - {order: 4, gain_dob: 100, gain_conventional: 3.5}
    phase_advance: true
    predict_angle: true
