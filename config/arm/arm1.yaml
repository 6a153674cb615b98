# Arm demo, bus 1 of 3 (tools/arm-demo.sh): hdtorqued --instance arm1 on vcan1, joints
# 3 and 4 (node ids 3, 4) against two hd-vdrive processes in lockstep. Both joints follow
# the reference a client streams through the torque exchange (reference.type: external; its
# keys say how long a missing command is held, when the fallback starts, its ramp and the safe
# value). Derived from config/hdtorqued-2axes.yaml; keys: docs/configuration.md.
bus:
  interface: vcan1
  bitrate: 1000000            # bit/s (classic CAN)
  max_load_percent: 60        # refuse a configuration whose worst-case bus load is higher

cycle:
  period_us: 1000             # SYNC period
  tpdo_deadline_us: 700       # TPDOs later than this after SYNC count as missed
  max_missed_tpdos: 3         # consecutive misses tolerated (command held), then zero torque
  lockstep: true              # hd-vdrive --time-mode lockstep (see docs/daemon.md)
  lockstep_tpdo_timeout_ms: 2000

rt:
  priority: 80                # SCHED_FIFO; 0 = none
  cpu: -1                     # -1 = no pinning
  lock_memory: true
  stack_kib: 512              # the RT thread's stack
  prefault_stack_kib: 256     # touched at start-up inside it (at most stack_kib - 64)
  require_realtime: false     # true: refuse to run without SCHED_FIFO and mlockall

canopen:
  sdo_timeout_ms: 3000        # generous: three instances under user-mode Linux share one CPU
  boot_timeout_ms: 10000
  heartbeat_period_ms: 100    # written to the drive's 0x1017
  heartbeat_timeout_ms: 10000 # generous: a loaded machine can stall user-mode Linux for seconds
  drive_consumer_ms: 10000    # the drives' 0x1016:01 (generous, as heartbeat_timeout_ms): a stall of
                              # user-mode Linux longer than 300 ms would quick-stop them (EMCY 0x8130)
  enable_timeout_ms: 10000

fault_policy:
  on_fault: reset             # reset | stop
  max_resets: 3
  fault_window_s: 60
  reset_delay_ms: 500
  on_heartbeat_loss: reset    # reset = zero torque, wait for boot-up, re-configure, resume

shutdown:
  ramp_ms: 200

telemetry:
  file: ""                    # CSV; empty = start without recording (hdtorquectl record start)
  decimation: 1

control_socket:                # no path: /run/hdtorque/<instance>.sock (hdtorqued --instance)
  mode: "0660"
  timeout_ms: 10000           # generous: user-mode Linux can stall a client for seconds

axes:
  - name: joint3
    node_id: 3
    identity:
      device_type: 0x00020192
    pdo:
      torque_sensor_index: 0x2110
      torque_sensor_subindex: 0
    limits:
      rated_torque_nm: 35
      max_torque_permille: 2800
    sensors:
      torque_nm_per_lsb: 0.01
    # the section `hdtorquectl design --model NOMINAL.yaml --config config/arm/armK.yaml` proposes
    # for the nominal plant (config/hdtorqued-demo-vdrive.yaml's plant.model): the input-disturbance
    # IMC damps the first mode the joints cross as they speed up; DOB-AFC on harmonics 2 and 4.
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
        check: {speed_min_rps: 0.5, speed_max_rps: 40, speeds: 60, min_phase_margin_deg: 15, max_sensitivity_db: 14}
      estimator: {counts_per_rev: 6000, speed_filter_hz: 50}
    # streamed by a client through /dev/shm/hdtorque.<instance>.<axis>; a missing command is held
    # for 10 cycles, and after 1000 stale cycles the axis ramps to zero torque over 100 ms
    # (docs/client-interface.md). Generous, as the heartbeat above: under user-mode Linux the three
    # buses run in lockstep at their own pace, well below 1 kHz, and the one client serving all six
    # joints stalls for more than 100 cycles of the fastest bus now and then (a robot PC: 20-100).
    # group "": the segment keeps the starting user's group (a demo on vcan; a robot PC uses hdtorque).
    reference: {type: external, hold_cycles: 10, fallback_cycles: 1000, ramp_ms: 100, safe: zero, group: ""}
  - name: joint4
    node_id: 4
    identity:
      device_type: 0x00020192
    pdo:
      torque_sensor_index: 0x2110
      torque_sensor_subindex: 0
    limits:
      rated_torque_nm: 35
      max_torque_permille: 2800
    sensors:
      torque_nm_per_lsb: 0.01
    # the section `hdtorquectl design --model NOMINAL.yaml --config config/arm/armK.yaml` proposes
    # for the nominal plant (config/hdtorqued-demo-vdrive.yaml's plant.model): the input-disturbance
    # IMC damps the first mode the joints cross as they speed up; DOB-AFC on harmonics 2 and 4.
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
        check: {speed_min_rps: 0.5, speed_max_rps: 40, speeds: 60, min_phase_margin_deg: 15, max_sensitivity_db: 14}
      estimator: {counts_per_rev: 6000, speed_filter_hz: 50}
    # streamed by a client through /dev/shm/hdtorque.<instance>.<axis>; a missing command is held
    # for 10 cycles, and after 1000 stale cycles the axis ramps to zero torque over 100 ms
    # (docs/client-interface.md). Generous, as the heartbeat above: under user-mode Linux the three
    # buses run in lockstep at their own pace, well below 1 kHz, and the one client serving all six
    # joints stalls for more than 100 cycles of the fastest bus now and then (a robot PC: 20-100).
    # group "": the segment keeps the starting user's group (a demo on vcan; a robot PC uses hdtorque).
    reference: {type: external, hold_cycles: 10, fallback_cycles: 1000, ramp_ms: 100, safe: zero, group: ""}
