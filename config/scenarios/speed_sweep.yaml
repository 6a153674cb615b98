# Speed sweep through the first resonance: the motor accelerates from 2 to 30 rps in 3 s and back
# to 2 rps in the next 3 s, so that harmonic 2 of the motor angle crosses the plant's first
# resonance (32.6 Hz, 204.6 rad/s) at 16.3 rps twice (t = 1.5 and 4.5 s), and harmonic 4 at 8.1 rps
# twice. No gravity; the load (10 kg m^2 at the output, gear 50) is driven by the reference itself:
# r = 18.43 sin(2 pi t / 6 s) Nm gives the motor speed 2 + 14 (1 - cos(2 pi t / 6 s)) rps, a smooth
# sweep without a reference step (the fastest change, 14.7 rps/s, at the crossings of h2). The controller is what `hdtorquectl design` proposes for the
# nominal plant (config/arm/armK.yaml). Compare with --controller imc (or hdtorque-sim's baseline):
#   hdtorque-sim --scenario config/scenarios/speed_sweep.yaml --controller dob_afc --out afc.csv
#   hdtorque-sim --scenario config/scenarios/speed_sweep.yaml --controller imc --out imc.csv
#   tools/plot_sweep.py --afc afc.csv --imc imc.csv --out DIR
description: speed sweep 2 -> 30 -> 2 rps in 2 x 3 s through the first resonance
period_s: 0.001
duration_s: 6.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: 2.0
    inertia_kg_m2: 10.0
    gravity_torque_nm: 0.0
reference:
  type: sine
  amplitude_nm: 18.43
  frequency_hz: 0.16666667
controller:
  plant_model: {num: [4.83e+10], den: [1, 998.95, 1220000, 72800000, 4.84e+10]}
  loop_delay_cycles: 1
  model_delay_cycles: 1.5
  torque_limit_nm: 98
  imc: {design: input_disturbance, wc_rad_s: 300, order: 6}
  dob: {order: 4, cutoff_hz: 180, prewarp: true}
  afc:
    mode: dob
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 15.2}
      - {order: 4, gain_dob: 100, gain_conventional: 15.2}
    phase_advance: true
    predict_angle: true
    max_amplitude_nm: 10
    min_speed_rad_s: 1
