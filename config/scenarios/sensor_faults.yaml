# Sensor faults on the nominal actuator (as quasi_constant.yaml, 3 s): a burst of 40 Nm spikes on
# the torque sensor for 20 ms at 1.0 s, the torque sensor stuck from 1.6 to 1.8 s, the encoder stuck
# (angle frozen while the motor turns) from 2.2 to 2.4 s. `events:` are timed plant parameters
# (daemon/sim/sim.h); tests/control/adaptation_safety_test.cpp runs each fault on its own.
description: quasi-constant speed with a spike burst, a stuck torque sensor and a stuck encoder
period_s: 0.001
duration_s: 3.0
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
  afc:
    mode: dob
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 3.5}
      - {order: 4, gain_dob: 100, gain_conventional: 3.5}
events:
  - {at_s: 1.0, set: sensor_spike_nm, value: 40.0, every_s: 0.001, until_s: 1.02}
  - {at_s: 1.6, set: sensor_stuck, value: 1}
  - {at_s: 1.8, set: sensor_stuck, value: 0}
  - {at_s: 2.2, set: encoder_stuck, value: 1}
  - {at_s: 2.4, set: encoder_stuck, value: 0}
