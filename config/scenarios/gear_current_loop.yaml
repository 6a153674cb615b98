# The drive's current loop as a first-order lag after the PWM/computation dead time; otherwise
# quasi_constant.yaml, 3 s. Values: a 1 kHz current-loop bandwidth and 1.5 periods of a 16 kHz PWM
# (94 us), typical of industrial servo drives (e.g. maxon EPOS4: 25 kHz current-control sampling,
# a bandwidth in the kHz range); chosen, not quoted.
#   hdtorque-sim --scenario config/scenarios/gear_current_loop.yaml --controller dob_afc
description: gravity reference with the drive's current-loop lag and dead time
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
  gear:
    current_loop: {bandwidth_hz: 1000, delay_s: 9.4e-5}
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
