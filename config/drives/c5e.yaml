# hdtorqued on a Nanotec C5-E (CiA 402, cyclic synchronous torque), here the one hd-vdrive emulates
# from tests/data/eds/c5e_cst.eds with config/drives/c5e-vdrive.yaml (the demo's actuator: harmonic
# drive 50:1, 80 % efficient, 17-bit encoder on the output, torque sensor 100 mV/Nm on analog
# input 1). docs/drives.md, "Worked example: C5-E", walks through every key below; for a real drive
# change bus.interface, eds: (the vendor's file), the motor's rated current (0x203B:01 in the sdo:
# list) and torque constant, gear, sensor scale and the lockstep/timeout keys marked "emulation".
#   hd-vdrive --config config/hdtorqued-demo-vdrive.yaml --eds tests/data/eds/c5e_cst.eds \
#             --profile config/drives/c5e-vdrive.yaml &
#   hdtorqued --config config/drives/c5e.yaml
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
  file: out/drives/c5e/telemetry.csv
  decimation: 1

control_socket:
  path: /tmp/hdtorqued-c5e.sock
  mode: "0660"

axes:
  - name: joint1
    node_id: 1
    eds: ../../tests/data/eds/c5e_cst.eds  # the vendor's EDS (relative to this file's folder)
    identity:
      device_type: 0x00060192     # 0x1000 of the C5-E
    gear: {ratio: 50, efficiency: 0.8}
    torque_scaling:
      rated_from: current         # no 0x6076: 0x6071 is per mille of the motor rated current ...
      current_object: 0x203B:01   # ... 0x203B:01, in mA
      current_unit: mA
      torque_constant_nm_per_a: 0.25
    sdo:                          # written after the PDO mapping, before the mode of operation
      - {index: 0x203B, subindex: 1, type: u32, value: 3500}   # motor rated current 3.5 A (0.875 Nm)
    pdo:
      torque_sensor_index: 0x3320 # analog input 1 value, INTEGER32 (mV): goes to TPDO2 (TPDO1 is full)
      torque_sensor_subindex: 1
      torque_sensor_bits: 32
      torque_sensor_signed: true
      position_index: 0x6064      # position actual value: 17-bit encoder on the OUTPUT shaft
      position_bits: 32
      position_side: output
    limits:
      max_torque_permille: 2800   # written to 0x6072 (the C5-E defaults to 100: 10 %) and read back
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
      estimator: {counts_per_rev: 131072, speed_filter_hz: 50}
    reference:
      type: gravity
      amplitude_nm: 35.4
      gear_ratio: 50
