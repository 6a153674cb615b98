# hd-vdrive profile of a maxon EPOS4 Module 50/5 driving the simulated actuator: what its EDS
# (tests/data/eds/epos4_cst.eds) cannot state. Keys: docs/vdrive.md, "Vendor drives".
#   hd-vdrive --config config/hdtorqued-demo-vdrive.yaml \
#     --eds tests/data/eds/epos4_cst.eds --profile config/drives/epos4-vdrive.yaml
device_type: 0x00020192   # 0x1000 (the EDS gives no value)
# 0x6071 is per mille of the motor rated torque 0x6076 (default 0: the master writes it through
# `sdo:`; 875000 uNm here gives 35 Nm at the output per 1000 per mille with the gear below).
rated_torque: {object: 0x6076:00, unit: uNm}
gear: {ratio: 50, efficiency: 0.8}   # the plant's harmonic drive (plant.load.gear_ratio 50)
max_torque_clip: true                # no 0x6072 in this dictionary: nothing to clip to
position: {object: 0x6064:00, counts_per_rev: 4096, side: motor}   # 1024-line encoder, quadrature
# Torque sensor on analog input 1 (0x3160:01, INTEGER16, mV): 10 V at 100 Nm.
sensor: {object: 0x3160:01, mv_per_nm: 100, offset_mv: 0, noise_mv: 1.0}
tpdo_inhibit_sync: true              # TPDO inhibit time (default 1 ms) holds for SYNC TPDOs too
