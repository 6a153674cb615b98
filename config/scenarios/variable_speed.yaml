# Variable speed (paper eq. 14, Fig. 12): r = -35.4 sin(theta_m/50) - 1.2 Nm while |theta_m| <= 10 pi,
# + 1.2 Nm afterwards: the load accelerates for five motor revolutions, then decelerates.
# In the simulated plant a positive torque accelerates the load in +theta, so the motor starts at
# -2 rps: the -1.2 Nm then accelerates it (to about -10 rps at 10 pi) and the +1.2 Nm brakes it.
# Harmonics 2 and 4 with the speed-scheduled phase advance. Period 1 ms with the CAN delay.
description: variable speed, eq. 14 reference (paper Fig. 12)
period_s: 0.001
duration_s: 2.2
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: -2.0
reference:
  type: eq14
  amplitude_nm: 35.4
  gear_ratio: 50
  step_nm: 1.2
controller:
  afc:
    mode: dob
    harmonics:
      - {order: 2, gain_dob: 100, gain_conventional: 3.5}
      - {order: 4, gain_dob: 100, gain_conventional: 3.5}
