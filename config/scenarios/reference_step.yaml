# Reference step on a locked output (paper Fig. 6, constrained motion): the nominal plant without
# ripple, noise or quantisation, r steps from 0 to 1 Nm at t = 10 ms. IMC only is the interesting
# controller here: y follows Q_im = wc^4/(s+wc)^4 delayed by the loop.
description: 1 Nm reference step, locked output, ideal sensor (paper Fig. 6)
period_s: 0.001
duration_s: 0.15
seed: 1
loop_delay_cycles: 1
plant:
  load:
    locked: true
    initial_speed_rps: 0
  ripple:
    scale: 0
  sensor:
    noise_std_nm: 0
    adc_bits: 0
reference:
  type: constant
  value_nm: 0
  steps: [[0.01, 1.0]]
controller:
  afc:
    mode: off
