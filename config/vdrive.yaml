# hd-vdrive: the virtual CiA 402 drive (cyclic synchronous torque) with a simulated harmonic-drive
# actuator. Every key is optional; the values below are the defaults. Reference: docs/vdrive.md.
#   hd-vdrive --config config/vdrive.yaml [--iface vcan0] [--node-id 1] [--scenario FILE]
vdrive:
  iface: vcan0
  node_id: 1
  time_mode: lockstep        # lockstep: the plant advances one cycle per SYNC (CI); realtime: wall clock
  plant_start: first_sync    # lockstep: plant time 0 at the first SYNC, or `enable`: first SYNC in
                             # Operation enabled (the plant is frozen until then)
  period_s: 0.001            # default of 0x1006; the lockstep step while 0x1006 is 0
  seed: 1                    # sensor noise generator
  device_name: hd-vdrive     # 0x1008
  identity: {vendor_id: 0x00000000, product_code: 0x48440402, revision: 0x00010000, serial: 1}  # 0x1018
  heartbeat_ms: 100          # default of 0x1017
  rated_torque_nm: 35        # 0x6076 (35000 mNm); 0x6071 is in per mille of it
  max_torque_permille: 2800  # 0x6072 (98 Nm)
  quick_stop_option_code: 2  # 0x605A
  abort_connection_option: 0 # default of 0x6007: reaction on heartbeat consumer timeout (0x1016), NMT
                             # stopped, reset: 0 none, 1 fault, 2 disable voltage, 3 quick stop
  safety:                    # off by default (0): a real drive has no such timeout of its own
    sync_timeout_cycles: 0   # SYNC missing for this many 0x1006 periods in Operation enabled -> Fault
    sync_timeout_min_s: 0.5  # ... but never less than this (default 0.5 s lockstep, 0.02 s realtime)
    rpdo_timeout_cycles: 0   # SYNCs without a new RPDO in Operation enabled -> Fault
  control_socket: ""         # e.g. /run/hd-vdrive.sock: run-time fault injection (docs/vdrive.md)
  faults: []                 # scripted, e.g.
  #  - {at_sync: 2000, command: "tpdo drop 3"}
  #  - {at_s: 1.5, command: "fault 0x2310"}
  #  - {at_s: 2.5, command: "reboot"}

# The simulated actuator: the same keys as the `plant:` section of config/scenarios/*.yaml (with
# --scenario FILE, that file's plant:, period_s and seed are used instead). Defaults = nominal plant.
plant:
  model:
    num: [4.83e10]
    den: [1, 998.95, 1.22e6, 7.28e7, 4.84e10]
    # resonance_scale: [1.3, 1.0]   # mismatch: scale wn of each complex pole pair (by wn); DC gain kept
    # damping_scale: [1.0, 1.0]
  substep_s: 1.0e-4
  torque_limit_nm: 98
  load:
    inertia_kg_m2: 1.0
    gravity_torque_nm: 35.4
    gear_ratio: 50
    viscous_nm_s_per_rad: 0.0
    initial_speed_rps: 11.4
    initial_theta_m_rad: 0.0
    locked: false
  ripple:
    scale: 1.0
    speed_ref_rps: 11.4
    harmonics:
      - {order: 2, amplitude_nm: 1.0, speed_gain: 0.5, phase_rad: 0.4}
      - {order: 4, amplitude_nm: 0.3, speed_gain: 0.6, phase_rad: -1.1}
  sensor:
    noise_std_nm: 0.05
    range_nm: 100
    adc_bits: 10
  encoder:
    counts_per_rev: 6000
    offset_counts: 0
