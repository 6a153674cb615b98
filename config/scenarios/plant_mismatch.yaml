# Plant mismatch: the real actuator's first resonance is 30 % above the controller's nominal model
# ; otherwise as quasi_constant.yaml. Try --resonance-scale 0.7 for -30 %.
description: quasi-constant speed, first resonance +30 % vs the nominal model
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  model:
    resonance_scale: [1.3, 1.0]
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
reference:
  type: gravity
controller:
  afc:
    mode: dob
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 3.5}
      - {order: 4, gain_dob: 100, gain_conventional: 3.5}
