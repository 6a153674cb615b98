# Quasi-constant speed (paper Figs. 9-11): the motor starts at ~11.4 rps and the output torque
# has to cancel gravity on the load, r = -35.4 sin(theta_m / 50). Period 1 ms with the CAN delay.
description: quasi-constant speed, gravity-compensating reference (paper Figs. 9-11)
period_s: 0.001
duration_s: 1.5
seed: 1
loop_delay_cycles: 1
plant:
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
