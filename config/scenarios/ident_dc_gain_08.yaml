# Identification plant: DC gain x0.8 (numerator scaled: 0.8 x 4.83e10). The output is locked (plant.load.locked), as on a test bench with the
# output flange clamped, so that P(s) alone is between the command and the sensor torque. For
# `hdtorquectl identify` against hd-vdrive (--scenario this file) or an hdtorque-sim run; the
# controller below is the nominal design, which this plant does not match.
description: "output locked, DC gain x0.8 (numerator scaled: 0.8 x 4.83e10)"
period_s: 0.001
duration_s: 2.0
seed: 1
loop_delay_cycles: 1
plant:
  model:
    num: [3.864e10]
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
