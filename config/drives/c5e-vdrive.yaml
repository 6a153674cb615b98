# hd-vdrive profile of a Nanotec C5-E-2-09 driving the simulated actuator: what its EDS
# (tests/data/eds/c5e_cst.eds) cannot state. Keys: docs/vdrive.md, "Vendor drives".
#   hd-vdrive --config config/hdtorqued-demo-vdrive.yaml \
#     --eds tests/data/eds/c5e_cst.eds --profile config/drives/c5e-vdrive.yaml
# No 0x6076: 0x6071 is per mille of the motor rated current 0x203B:01 (mA, default 1000); motor
# torque = current x torque constant (3500 mA x 0.25 Nm/A = 0.875 Nm, 35 Nm at the output).
rated_current: {object: 0x203B:01, unit: mA, torque_constant_nm_per_a: 0.25}
gear: {ratio: 50, efficiency: 0.8}   # the plant's harmonic drive (plant.load.gear_ratio 50)
max_torque_clip: true                # 0x6072 (default 100 per mille) clips 0x6071
position: {object: 0x6064:00, counts_per_rev: 131072, side: output}   # 17-bit encoder on the output
# Torque sensor on analog input 1 (0x3320:01, INTEGER32, counted in mV here): 10 V at 100 Nm.
sensor: {object: 0x3320:01, mv_per_nm: 100, offset_mv: 0, noise_mv: 1.0}
tpdo_inhibit_sync: true              # TPDO inhibit time (default 10 ms) holds for SYNC TPDOs too
