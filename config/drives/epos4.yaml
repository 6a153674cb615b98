# hdtorqued on a maxon EPOS4 (CiA 402, cyclic synchronous torque), here the one hd-vdrive emulates
# from tests/data/eds/epos4_cst.eds with config/drives/epos4-vdrive.yaml (the demo's actuator: harmonic
# drive 50:1, 80 % efficient, torque sensor 100 mV/Nm on analog input 1). docs/drives.md, "Worked
# example: EPOS4", walks through every key below; for a real drive change bus.interface, eds: (the
# vendor's file), the motor's rated torque (0x6076 in the sdo: list), gear, sensor scale and the
# lockstep/timeout keys marked "emulation".
#   hd-vdrive --config config/hdtorqued-demo-vdrive.yaml --eds tests/data/eds/epos4_cst.eds \
#             --profile config/drives/epos4-vdrive.yaml &
#   hdtorqued --config config/drives/epos4.yaml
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
  sync_counter_overflow: 0    # no SYNC counter (no sample-counter object on this drive)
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
  file: out/drives/epos4/telemetry.csv
  decimation: 1

control_socket:
  path: /tmp/hdtorqued-epos4.sock
  mode: "0660"

axes:
  - name: joint1
    node_id: 1
    eds: ../../tests/data/eds/epos4_cst.eds  # the vendor's EDS (relative to this file's folder)
    identity:
      device_type: 0x00020192     # 0x1000 (the EPOS4's EDS states no value)
    gear: {ratio: 50, efficiency: 0.8}
    torque_scaling:
      rated_from: object          # 0x6071 is per mille of the motor rated torque 0x6076 ...
      object: 0x6076:00
      unit: uNm                   # ... in micro-Nm on the EPOS4
    sdo:                          # written after the PDO mapping, before the mode of operation
      - {index: 0x6076, subindex: 0, type: u32, value: 875000}   # motor rated torque 0.875 Nm (defaults to 0)
    pdo:
      torque_sensor_index: 0x3160 # analog input 1 voltage, INTEGER16 in mV
      torque_sensor_subindex: 1
      torque_sensor_bits: 16
      torque_sensor_signed: true
      position_index: 0x6064      # position actual value: motor encoder, 4096 counts per motor revolution
      position_bits: 32
      position_side: motor
    limits:
      rated_torque_nm: 0.875      # motor side; must equal what the drive reads back from 0x6076
      max_torque_permille: 2800   # 0x6072: the EPOS4 has none, not written
    sensors:
      torque_nm_per_lsb: 0.01     # 100 mV/Nm at the output: 1 mV = 0.01 Nm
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
      estimator: {counts_per_rev: 4096, speed_filter_hz: 50}
    reference:
      type: gravity
      amplitude_nm: 35.4
      gear_ratio: 50
