# hdtorqued for tools/demo.sh: the paper's quasi-constant-speed experiment against hd-vdrive in
# lockstep mode (plant time advances one period per SYNC), AFC off at start and switched on at
# run time with `hdtorquectl afc on`.
# Every key, its unit and default: docs/configuration.md.
bus:
  interface: vcan0
  bitrate: 1000000            # bit/s (classic CAN)
  max_load_percent: 60        # refuse a configuration whose worst-case bus load is higher

cycle:
  period_us: 1000             # SYNC period
  tpdo_deadline_us: 700       # TPDOs later than this after SYNC count as missed
  max_missed_tpdos: 3         # consecutive misses tolerated (command held), then zero torque
  lockstep: true              # the virtual drive runs in lockstep (see docs/daemon.md)
  lockstep_tpdo_timeout_ms: 2000
  sync_counter_overflow: 240  # SYNC carries a counter 1..240 (0x1019); with the sample counter below
                              # a TPDO sampled on an earlier SYNC is late, never used

rt:
  priority: 80                # SCHED_FIFO; 0 = none
  cpu: -1                     # -1 = no pinning
  lock_memory: true
  stack_kib: 512              # the RT thread's stack
  prefault_stack_kib: 256     # touched at start-up inside it (at most stack_kib - 64)
  require_realtime: false

canopen:
  sdo_timeout_ms: 1000         # generous: user-mode Linux time jitters by up to ~100 ms
  boot_timeout_ms: 10000
  heartbeat_period_ms: 100    # written to the drive's 0x1017
  heartbeat_timeout_ms: 10000 # generous: a loaded machine can stall user-mode Linux for seconds
  enable_timeout_ms: 10000
  master_node_id: 0x7F        # the master's heartbeat: 0x77F, 1 byte 0x05, sent by the RT loop
  master_heartbeat_ms: 100
  drive_consumer_ms: 10000    # the drive's 0x1016:01 (generous, as heartbeat_timeout_ms)
  abort_connection_option: quick_stop  # the drive's 0x6007: fault | disable_voltage | quick_stop
  require_heartbeat_consumer: true     # refuse a drive without 0x1016 / 0x6007

fault_policy:
  on_fault: reset             # reset | stop
  max_resets: 3
  fault_window_s: 60
  reset_delay_ms: 500
  on_heartbeat_loss: reset    # reset = zero torque, wait for boot-up, re-configure, resume
  on_heartbeat_return: wait   # wait = zero torque until `hdtorquectl fault reset` | resume
  auto_reset_codes: [0x81xx, 0x82xx, 0x87xx]  # 0x603F classes reset automatically; others held

safety:
  off_cycles: 10              # on going off: RPDOs of torque 0 + off_controlword, then none
  off_controlword: quick_stop # quick_stop (0x02) | disable_voltage (0x00) | shutdown (0x06)

shutdown:
  ramp_ms: 200

telemetry:
  file: out/demo/telemetry.csv
  decimation: 1

control_socket:
  path: /tmp/hdtorqued-demo.sock
  mode: "0660"

axes:
  - name: joint1
    node_id: 1
    identity:
      device_type: 0x00020192
    pdo:
      torque_sensor_index: 0x2110
      torque_sensor_subindex: 0
      sample_counter_index: 0x2111  # hd-vdrive: SYNC counter of the sample (U8), in TPDO2 0x281
      sample_counter_subindex: 0
    limits:
      rated_torque_nm: 35
      max_torque_permille: 2800
    sensors:
      torque_nm_per_lsb: 0.01
    controller:
      loop_delay_cycles: 1
      torque_limit_nm: 98
      imc: {wc_rad_s: 200, order: 4}
      dob: {order: 4, cutoff_hz: 180, prewarp: true}
      afc:
        mode: off                 # switched on at run time
        harmonics:
          - {order: 2, gain_dob: 100, gain_conventional: 3.5}
          - {order: 4, gain_dob: 100, gain_conventional: 3.5}
        phase_advance: true
        predict_angle: true
      estimator: {counts_per_rev: 6000, speed_filter_hz: 50}
    reference:
      type: gravity
      amplitude_nm: 35.4
      gear_ratio: 50
