# Torque-exchange plant: the nominal model exactly, output locked, no ripple, no sensor noise and
# no ADC step, so that with reference 0 the command u equals a client's feedforward up to the RPDO
# resolution (the latency measurement of the external-reference vcan test).
description: "nominal plant, output locked, no ripple, no noise"
period_s: 0.001
duration_s: 2.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    locked: true
    initial_speed_rps: 0.0
  ripple:
    scale: 0.0
  sensor:
    noise_std_nm: 0.0
    adc_bits: 0
reference:
  type: constant
  value_nm: 0.0
controller:
  imc: {wc_rad_s: 200, order: 4}
  dob: {order: 4, cutoff_hz: 180, prewarp: true}
  afc:
    mode: off
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 3.5}
      - {order: 4, gain_dob: 100, gain_conventional: 3.5}
