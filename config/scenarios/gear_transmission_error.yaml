# Ripple from the kinematic transmission error at 2x and 4x the wave-generator angle (the motor angle),
# its amplitude growing with the transmitted torque, alongside the additive ripple of the default plant;
# otherwise quasi_constant.yaml, 3 s. Structure (twice per wave-generator revolution, growing with load):
# Tuttle and Seering, "A nonlinear model of a harmonic drive gear transmission", IEEE Trans. Robotics and
# Automation 12(3), 1996; Ghorbel, Gandhi and Alpeter, "On the kinematic error in harmonic drive gears",
# ASME J. Mechanical Design 123(1), 2001. Amplitudes chosen: at the rated 35 Nm the TE ripple adds
# 0.9 Nm to h2 and 0.3 Nm to h4 (the additive ripple is 1.0 and 0.3 Nm at standstill).
#   hdtorque-sim --scenario config/scenarios/gear_transmission_error.yaml --controller dob_afc
description: gravity reference with transmission-error ripple growing with torque
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
  gear:
    transmission_error:
      torque_ref_nm: 35
      exponent: 1.0
      harmonics:
        - {order: 2, amplitude_nm: 0.2, torque_gain: 0.7, phase_rad: 1.2}
        - {order: 4, amplitude_nm: 0.05, torque_gain: 0.25, phase_rad: -0.3}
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
