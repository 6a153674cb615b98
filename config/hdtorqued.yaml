# hdtorqued: one harmonic-drive axis on vcan0 against hd-vdrive (config/vdrive.yaml).
# Real-time pair (0.7 ms TPDO deadline): a kernel with vcan. Under user-mode Linux use the lockstep
# pair config/hdtorqued-demo.yaml + config/hdtorqued-demo-vdrive.yaml (README, "Build options").
# Every key, its unit and default: docs/configuration.md.
bus:
  interface: vcan0
  bitrate: 1000000            # bit/s (classic CAN)
  max_load_percent: 60        # refuse a configuration whose worst-case bus load is higher

cycle:
  period_us: 1000             # SYNC period
  tpdo_deadline_us: 700       # TPDOs later than this after SYNC count as missed
  max_missed_tpdos: 3         # consecutive misses tolerated (command held), then zero torque
  lockstep: false             # true with a lockstep virtual drive (see docs/daemon.md)
  lockstep_tpdo_timeout_ms: 200
  # SYNC counter (CiA 301 0x1019): 0 = SYNC without data; 2..240 = the SYNC carries a counter and
  # the drive can return it with each sample (axes[].pdo.sample_counter_index), so that a TPDO
  # sampled on an earlier SYNC is recognised as late and not used. Off by default: it needs a drive
  # with such an object (hd-vdrive: 0x2111:00); see config/hdtorqued-demo.yaml.
  sync_counter_overflow: 0

rt:
  priority: 80                # SCHED_FIFO; 0 = none
  cpu: -1                     # -1 = no pinning
  lock_memory: true
  stack_kib: 512              # the RT thread's stack
  prefault_stack_kib: 256     # touched at start-up inside it (at most stack_kib - 64)
  require_realtime: false     # true: refuse to run without SCHED_FIFO and mlockall

canopen:
  sdo_timeout_ms: 200
  boot_timeout_ms: 3000
  heartbeat_period_ms: 100    # written to the drive's 0x1017
  heartbeat_timeout_ms: 350   # no heartbeat for this long: heartbeat lost
  enable_timeout_ms: 2000
  master_node_id: 0x7F        # the master's heartbeat: 0x77F, 1 byte 0x05, sent by the RT loop
  master_heartbeat_ms: 100
  drive_consumer_ms: 300      # the drive's 0x1016:01: no master heartbeat for this long -> 0x6007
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
  file: ""                    # CSV; empty = start without recording (hdtorquectl record start)
  decimation: 1

control_socket:
  path: /run/hdtorque/hdtorqued.sock
  mode: "0660"

axes:
  - name: joint1
    node_id: 1
    identity:
      device_type: 0x00020192
    pdo:
      torque_sensor_index: 0x2110
      torque_sensor_subindex: 0
      sample_counter_index: 0   # object with the sample's SYNC counter (U8), sent in TPDO2; 0 = none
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
        mode: dob
        harmonics:
          - {order: 2, gain_dob: 100, gain_conventional: 3.5}
          - {order: 4, gain_dob: 100, gain_conventional: 3.5}
        phase_advance: true
        predict_angle: true
        # Divergence guard (docs/control.md). A tripped harmonic stays frozen until
        # `hdtorquectl afc reset`; rearm_after_s > 0 re-arms it by itself (at most
        # max_auto_rearms times, then it is latched).
        guard: {rearm_after_s: 0, max_auto_rearms: 3}
      estimator: {counts_per_rev: 6000, speed_filter_hz: 50}
    reference:
      type: gravity
      amplitude_nm: 35.4
      gear_ratio: 50
