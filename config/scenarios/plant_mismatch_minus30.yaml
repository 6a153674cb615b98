# Plant mismatch: the real actuator's first resonance is 30 % below the controller's nominal model
# (wn1 = 143.5 rad/s instead of 205.1 rad/s, DC gain and second mode kept); otherwise as
# quasi_constant.yaml. The free-motion twin of ident_resonance_07.yaml (same plant, output free):
# identify on that one, run the redesigned controller on this one (test_daemon_vcan_commissioning).
description: quasi-constant speed, first resonance -30 % vs the nominal model
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  model:
    resonance_scale: [0.7, 1.0]
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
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
