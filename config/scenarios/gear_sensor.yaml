# A strain-gauge torque sensor with its own low-pass and a slow thermal drift of zero and sensitivity;
# otherwise quasi_constant.yaml, 3 s (the drift is sped up to a 2 s time constant so that it shows in
# a short run; a real warm-up takes tens of minutes). Values: temperature effect on zero and on
# sensitivity of the order of 0.1 % of full scale / of the reading per 10 K (typical torque-transducer
# data sheets, e.g. HBM T22), over a 20 K warm-up and the sensor's 100 Nm range: 0.2 Nm and 0.2 %;
# a 1 kHz amplifier low-pass. Chosen, not quoted.
#   hdtorque-sim --scenario config/scenarios/gear_sensor.yaml --controller dob_afc
description: gravity reference with a low-passed, drifting torque sensor
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
  gear:
    sensor: {lowpass_hz: 1000, offset_nm: 0.05, offset_drift_nm: 0.2, gain_drift: 0.002, drift_time_s: 2.0}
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
