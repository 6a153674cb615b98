# real_gear.yaml with the controller section that commissioning proposes for this gear, as a user
# gets it: over vcan, hd-vdrive with config/scenarios/ident_real_gear.yaml (output locked),
#   hdtorquectl identify --axis joint1 --out gear.yaml --excitation odd_multisine --bias 20 \
#                        --amplitudes 3,15 --resonance-band 1,1.25
# (the records of IdentifyBus.amplitude_set_on_the_real_gear_shows_distortion_and_the_resonance_moving,
# kept with HDT_TEST_KEEP_DIR, fitted with the same options by
#   hdtorque-ident --from-csv gear-3.record.csv --from-csv gear-15.record.csv --out gear.yaml \
#                  --resonance-band 1,1.25
# ), the `controller:` section of gear.yaml as written: plant_model of the 3 Nm run (first resonance
# 222.1 rad/s, 214.7 at 15 Nm), input-disturbance IMC, DOB-AFC gains checked on both models and on
# the 3 Nm model with its first resonance up to 1.25 times higher (the band: the catalogue's
# stiffness 1.1e5 Nm/rad above 29 Nm against 6.7e4 below, sqrt(1.1e5 / 6.7e4) = 1.28; with a band
# up to 1.2 the proposal's 81 /s tripped the guard at h4 at 35.4 Nm, 20 and 30 rps), and
# min_notch_q 3 (the identification warns of distortion).
# Compare with real_gear.yaml (the nominal design):
#   hdtorque-sim --scenario config/scenarios/real_gear_commissioned.yaml --controller dob_afc
description: "the gear as it is (real_gear.yaml) with the controller commissioning proposes for it"
period_s: 0.001
duration_s: 6.0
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
    friction:
      coulomb_nm: 1.5
      static_nm: 2.5
      stribeck_speed_rps: 0.2
      viscous_nm_s_per_rad: 0.008
      bristle_stiffness_nm_per_rad: 20
      bristle_damping_nm_s_per_rad: 1.0
    transmission_error:
      torque_ref_nm: 35
      exponent: 1.0
      harmonics:
        - {order: 2, amplitude_nm: 0.2, torque_gain: 0.7, phase_rad: 1.2}
        - {order: 4, amplitude_nm: 0.05, torque_gain: 0.25, phase_rad: -0.3}
    current_loop: {bandwidth_hz: 1000, delay_s: 9.4e-5}
    sensor: {lowpass_hz: 1000, offset_nm: 0.05, offset_drift_nm: 0.2, gain_drift: 0.002, drift_time_s: 600}
reference:
  type: gravity
  amplitude_nm: 35.4
  gear_ratio: 50
controller:
  plant_model: {num: [41215825196.06265], den: [1, 767.6795307825587, 905177.6294403186, 78042406.95285179, 40368092418.53119]}
  loop_delay_cycles: 1
  model_delay_cycles: 1.5
  torque_limit_nm: 98
  imc: {design: input_disturbance, wc_rad_s: 300, order: 6}
  dob: {order: 4, cutoff_hz: 180, prewarp: true}
  afc:
    mode: dob
    harmonics:
      - {order: 2, gain_dob: 53.1, gain_conventional: 17.1}
      - {order: 4, gain_dob: 53.1, gain_conventional: 17.1}
    phase_advance: true
    predict_angle: true
    max_amplitude_nm: 10
    min_speed_rad_s: 1
    min_notch_q: 3
    check: {speed_min_rps: 0.5, speed_max_rps: 40, speeds: 60, min_phase_margin_deg: 15, max_sensitivity_db: 14}
