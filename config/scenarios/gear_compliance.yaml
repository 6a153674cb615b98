# The gear's torsional stiffness as it is: soft near zero torque, stiffer with load (three-segment
# curve), with hysteresis and lost motion; otherwise quasi_constant.yaml (gravity reference, 11.4 rps,
# 10 kg m^2), 3 s. The nominal P(s) is taken as the small-signal model at low torque (K_ref = K1), so
# the first resonance rises by sqrt(K2/K1) = 1.28 once |tau| > T1 = 29 Nm.
# Stiffness curve: Harmonic Drive AG, CHA series servo actuator manual 1018854 (12/2015), section 4.2,
# torsion-angle example: T1 = 29 Nm, T2 = 108 Nm, K1 = 6.7e4, K2 = 1.1e5, K3 = 1.2e5 Nm/rad (a size-32
# gear, the size for this actuator's 35 Nm rated / 98 Nm peak torque). Lost motion as defined in the
# same catalogues (twist at +-4 % of rated torque); the values below (0.5 arcmin, 0.5 Nm hysteresis)
# are chosen inside the catalogues' "lost motion <= 1 arcmin" class, not quoted.
#   hdtorque-sim --scenario config/scenarios/gear_compliance.yaml --controller dob_afc
description: gravity reference on a gear with torque-dependent stiffness, hysteresis and lost motion
period_s: 0.001
duration_s: 3.0
seed: 1
loop_delay_cycles: 1
plant:
  load:
    initial_speed_rps: 11.4
    inertia_kg_m2: 10.0
  gear:
    compliance:
      stiffness_nm_per_rad: [6.7e4, 1.1e5, 1.2e5]
      torque_breaks_nm: [29, 108]
      reference_stiffness_nm_per_rad: 6.7e4
      hysteresis_nm: 0.5
      hysteresis_twist_rad: 2.0e-5
      lost_motion_rad: 1.45e-4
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
