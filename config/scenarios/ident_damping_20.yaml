# Identification plant: first damping x2 (z1 = 0.136), DC gain kept. The output is locked (plant.load.locked), as on a test bench with the
# output flange clamped, so that P(s) alone is between the command and the sensor torque. For
# `hdtorquectl identify` against hd-vdrive (--scenario this file) or an hdtorque-sim run; the
# controller below is the nominal design, which this plant does not match.
description: "output locked, first damping x2 (z1 = 0.136), DC gain kept"
period_s: 0.001
duration_s: 2.0
seed: 1
loop_delay_cycles: 1
plant:
  model:
    damping_scale: [2.0, 1.0]
  load:
    locked: true
    initial_speed_rps: 0.0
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
