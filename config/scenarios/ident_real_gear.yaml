# Identification plant: the gear of real_gear.yaml (torque-dependent stiffness with its break at
# 29 Nm, hysteresis, lost motion, LuGre motor friction, transmission-error ripple, current loop,
# sensor low-pass and drift; sources in the gear_*.yaml files), output locked as on a test bench.
# Measured at several amplitudes around a bias, its fitted first resonance moves with the amplitude
# and the detection lines of an odd multisine show distortion above the noise:
#   hdtorquectl identify --axis joint1 --out gear.yaml --excitation odd_multisine --bias 20 \
#                        --amplitudes 3,15
description: "output locked, the gear as it is (real_gear.yaml): identification at several amplitudes"
period_s: 0.001
duration_s: 6.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    locked: true
    initial_speed_rps: 0.0
    inertia_kg_m2: 10.0
  gear:
    compliance:
      stiffness_nm_per_rad: [6.7e4, 1.1e5, 1.2e5]
      torque_breaks_nm: [29, 108]
      reference_stiffness_nm_per_rad: 6.7e4
      hysteresis_nm: 0.5
      hysteresis_twist_rad: 2.0e-5
      lost_motion_rad: 1.45e-4
    friction:
      coulomb_nm: 1.5
      static_nm: 2.5
      stribeck_speed_rps: 0.2
      viscous_nm_s_per_rad: 0.008
      bristle_stiffness_nm_per_rad: 20
      bristle_damping_nm_s_per_rad: 1.0
    transmission_error:
      torque_ref_nm: 35
      exponent: 1.0
      harmonics:
        - {order: 2, amplitude_nm: 0.2, torque_gain: 0.7, phase_rad: 1.2}
        - {order: 4, amplitude_nm: 0.05, torque_gain: 0.25, phase_rad: -0.3}
    current_loop: {bandwidth_hz: 1000, delay_s: 9.4e-5}
    sensor: {lowpass_hz: 1000, offset_nm: 0.05, offset_drift_nm: 0.2, gain_drift: 0.002, drift_time_s: 600}
reference:
  type: constant
  value_nm: 2.0
controller:
  imc: {wc_rad_s: 200, order: 4}
  dob: {order: 4, cutoff_hz: 180, prewarp: true}
  afc:
    mode: off
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 3.5}
      - {order: 4, gain_dob: 100, gain_conventional: 3.5}
