#!/usr/bin/python3
"""Writes the hand-made seed inputs of every fuzz target into corpus/<target>/seed-*.

Each seed is a well-formed exchange in the target's input format (see the comment at the top of
each fuzz_<target>.cpp): the fuzzer starts from protocol traffic that reaches deep states (a
segmented SDO upload, a drive enabled over PDOs, a valid daemon configuration) instead of having to
find it. Run it again after changing an input format; inputs found by fuzzing are kept beside the
seeds (tools/fuzz.sh --merge).
    /usr/bin/python3 tests/fuzz/make_seeds.py
"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def frame(data=b"", pick=None, fid=None, rtr=False, ext=False, err=False):
    """FuzzInput::frame(): pick = index into the target's id list, or fid = free identifier."""
    assert len(data) <= 8
    c = len(data) | (0x10 if rtr else 0) | (0x20 if ext else 0)
    if fid is not None:
        c |= 0x80 | (0x40 if err else 0)
        ident = struct.pack("<I", fid) if ext else struct.pack("<H", fid)
        return bytes([c]) + ident + bytes(data)
    return bytes([c, pick]) + bytes(data)


def u16(v):
    return struct.pack("<H", v)


def u32(v):
    return struct.pack("<I", v)


def write(target, name, data):
    d = os.path.join(HERE, "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "seed-" + name), "wb") as f:
        f.write(data)


def sdo(cmd, index=0, sub=0, payload=b""):
    body = bytes([cmd]) + u16(index) + bytes([sub]) + payload
    return body + bytes(8 - len(body))


def seg(cmd, payload=b""):
    body = bytes([cmd]) + payload
    return body + bytes(8 - len(body))


# ---- frame_decoders: ids 0x000 0x080 0x085 0x185 0x205 0x585 0x605 0x705 ------------------------
write("frame_decoders", "nmt-sync-emcy-heartbeat",
      frame(b"\x01\x05", pick=0) + frame(b"", pick=1) + frame(b"\x07", pick=1) +
      frame(b"\x10\x23\x01\x00\x00\x00\x00\x00", pick=2) + frame(b"\x05", pick=7) + frame(b"\x00", pick=7))
write("frame_decoders", "sdo-both-directions",
      frame(sdo(0x40, 0x1000), pick=6) + frame(sdo(0x43, 0x1000, 0, u32(0x20192)), pick=5) +
      frame(sdo(0x21, 0x1008, 0, u32(11)), pick=6) + frame(seg(0x00, b"hd-vdri"), pick=6) +
      frame(sdo(0x80, 0x6060, 0, u32(0x06090030)), pick=5) + frame(seg(0x60), pick=6))
write("frame_decoders", "error-frames",
      frame(b"\x00\x04\x00\x00\x00\x00\x80\x00", fid=0x004, err=True) +
      frame(b"\x00\x00\x00\x00\x00\x00\x00\x00", fid=0x040, err=True) +
      frame(b"\x00\x00\x08\x0f\x00\x00\x00\x00", fid=0x208, err=True))
write("frame_decoders", "odd-frames",
      frame(b"\x01\x05", fid=0x000, ext=True) + frame(b"", fid=0x705, rtr=True) +
      frame(b"\x05\x00", pick=7) + frame(b"\x00" * 7, pick=2) + frame(b"\x01\x05\x00", pick=0))

# ---- pdo: count, entries (index, sub, bits), frame (ids 0x185 0x205), values ----------------------
def mapping(entries):
    out = bytes([len(entries)])
    for idx, sub, bits in entries:
        out += u16(idx) + bytes([sub, bits])
    return out


values = b"".join(struct.pack("<Q", v) for v in (0x0627, 0xFF38, 0x12345678, 1, 2, 3, 4, 5))
write("pdo", "tpdo1", mapping([(0x6041, 0, 16), (0x2110, 0, 16), (0x6064, 0, 32)]) +
      frame(b"\x27\x06\x38\xff\x78\x56\x34\x12", pick=0) + values)
write("pdo", "rpdo1", mapping([(0x6040, 0, 16), (0x6071, 0, 16)]) + frame(b"\x0f\x00\x64\x00", pick=1) + values)
write("pdo", "bits", mapping([(0x2000, 1, 1), (0x2000, 2, 3), (0x2000, 3, 12), (0x2000, 4, 48)]) +
      frame(b"\xff" * 8, pick=0) + values)
write("pdo", "invalid", mapping([(0x6041, 0, 0), (0x6041, 0, 65)]) + frame(b"\x00" * 2, pick=0) + values)

# ---- sdo_client: ops 0 upload, 1 download, 3 time, 4 cancel, 2/5..7 frame (ids 0x585 x3, 0x586, 0x605, 0x705)
def cframe(data, pick=0):
    return bytes([2]) + frame(data, pick=pick)


write("sdo_client", "upload-expedited", bytes([0]) + u16(0x1000) + b"\x00" + cframe(sdo(0x43, 0x1000, 0, u32(0x20192))))
write("sdo_client", "upload-segmented",
      bytes([0]) + u16(0x1008) + b"\x00" + cframe(sdo(0x41, 0x1008, 0, u32(9))) +
      cframe(seg(0x00, b"hd-vdri")) + cframe(seg(0x10 | (5 << 1) | 1, b"ve")))
write("sdo_client", "upload-segmented-no-size",
      bytes([0]) + u16(0x1008) + b"\x00" + cframe(sdo(0x40, 0x1008, 0)) + cframe(seg(0x00, b"abcdefg")) +
      cframe(seg(0x10, b"hijklmn")) + cframe(seg(0x00 | (6 << 1) | 1, b"o")))
write("sdo_client", "download-expedited", bytes([1]) + u16(0x1017) + b"\x00" + u16(2) + cframe(sdo(0x60, 0x1017, 0)))
write("sdo_client", "download-segmented",
      bytes([1]) + u16(0x1008) + b"\x00" + u16(20) + cframe(sdo(0x60, 0x1008, 0)) + cframe(seg(0x20)) +
      cframe(seg(0x30)) + cframe(seg(0x20)))
write("sdo_client", "abort-and-timeout",
      bytes([0]) + u16(0x6060) + b"\x00" + cframe(sdo(0x80, 0x6060, 0, u32(0x06090030))) +
      bytes([0]) + u16(0x6061) + b"\x00" + bytes([3, 200]) + bytes([4]) + cframe(b"\x00" * 3, pick=0))

# ---- sdo_server: ops 0 time, 1 reset, 2 enable, 3 frame (ids 0x605 x4, 0x606, 0x585) -------------
def sframe(data, pick=0):
    return bytes([3]) + frame(data, pick=pick)


write("sdo_server", "uploads",
      sframe(sdo(0x40, 0x1000)) + sframe(sdo(0x40, 0x1008)) + sframe(seg(0x60)) + sframe(seg(0x70)) +
      sframe(sdo(0x40, 0x2002)) + sframe(sdo(0x40, 0x3000)) + sframe(sdo(0x40, 0x2003, 9)))
write("sdo_server", "downloads",
      sframe(sdo(0x2B, 0x1017, 0, u16(250))) + sframe(sdo(0x2B, 0x6071, 0, u16(2000))) +
      sframe(sdo(0x2F, 0x2000, 0, b"\x02")) + sframe(sdo(0x22, 0x6072, 0, u32(100))) +
      sframe(sdo(0x2F, 0x6060, 0, b"\x09")) + sframe(sdo(0x23, 0x1000, 0, u32(1))))
write("sdo_server", "segmented-download",
      sframe(sdo(0x21, 0x100A, 0, u32(10))) + sframe(seg(0x00, b"2.0.0-r")) + sframe(seg(0x10 | (4 << 1) | 1, b"c1x")) +
      sframe(sdo(0x20, 0x2FFF, 0)) + sframe(seg(0x00, b"\x01" * 7)) + bytes([0, 200]) + sframe(seg(0x10, b"\x02" * 7)))
write("sdo_server", "protocol-errors",
      sframe(seg(0x10, b"x")) + sframe(sdo(0xA0, 0x1000)) + sframe(sdo(0x80, 0x1000, 0, u32(0x05040000))) +
      sframe(b"\x40\x00\x10", pick=0) + bytes([2, 0]) + sframe(sdo(0x40, 0x1000)) + bytes([2, 1, 1]))

# ---- error_control: ops 0..2 frame (ids 0x000, 0x085 x2, 0x705 x2, 0x706), 3 time, 4 arm, 5 expect, 6 boot, 7 period
def eframe(data, pick):
    return bytes([0]) + frame(data, pick=pick)


write("error_control", "heartbeats-and-timeout",
      bytes([6]) + bytes([7]) + u16(100) + bytes([4]) + bytes([3]) + u16(1000) + bytes([3]) + u16(1000) +
      eframe(b"\x01\x05", 0) + bytes([3]) + u16(5000) + bytes([7]) + u16(0x8000) + bytes([3]) + u16(5000) +
      bytes([5]) + eframe(b"\x00", 3) + eframe(b"\x05", 3) + eframe(b"\x05\x05", 4))
write("error_control", "emcy-storm",
      b"".join(eframe(b"\x10\x23\x01\x00\x00\x00\x00\x00", 1) for _ in range(12)) +
      bytes([3]) + u16(20000) + eframe(b"\x00" * 8, 2) + eframe(b"\x00" * 3, 2))
write("error_control", "nmt-commands",
      bytes([6]) + eframe(b"\x01\x00", 0) + eframe(b"\x02\x05", 0) + eframe(b"\x80\x05", 0) +
      eframe(b"\x82\x05", 0) + bytes([6]) + eframe(b"\x81\x00", 0))

# ---- cia402: mode byte, then steps ---------------------------------------------------------------
write("cia402", "loop-enable", bytes([2]) + bytes([3] * 12) + bytes([3 | 0x10]) + bytes([3 | 0x08] * 10))
write("cia402", "loop-quickstop", bytes([2]) + bytes([3] * 8) + bytes([4] * 4) + bytes([0] * 4) + bytes([2] * 4))
write("cia402", "master-statuswords",
      bytes([0]) + b"".join(bytes([3]) + u16(sw) for sw in (0x0250, 0x0231, 0x0233, 0x0237, 0x0217, 0x0218, 0x021F,
                                                            0x0208, 0x0240, 0xFFFF)) +
      bytes([0x0B]) + u16(0x0208) + bytes([0x0B]) + u16(0x0208) + bytes([3]) + u16(0x0240))
write("cia402", "device-events",
      bytes([1]) + bytes([0]) + u16(6) + bytes([0]) + u16(7) + bytes([0]) + u16(15) + bytes([0]) + u16(2) +
      bytes([3]) + bytes([1]) + u16(0x2310) + bytes([2]) + bytes([0]) + u16(0x80) + bytes([6, 6]) + bytes([4, 5]))

# ---- vdrive: ops 0..3 frame (ids 0x000, 0x080 x2, 0x201 x2, 0x301, 0x601 x2, 0x701), 4/5 time, 6 command, 7 power on
def vframe(data, pick):
    return bytes([0]) + frame(data, pick=pick)


def rpdo(cw, torque_permille):
    return vframe(u16(cw) + struct.pack("<h", torque_permille), 3)


sync = vframe(b"", 1)
enable = (vframe(b"\x01\x01", 0) + rpdo(6, 0) + sync + rpdo(7, 0) + sync + rpdo(15, 100) + sync +
          b"".join(rpdo(15, 100) + sync + bytes([4, 1]) for _ in range(6)))
write("vdrive", "enable-and-run", enable)
write("vdrive", "enable-then-master-dies", enable + bytes([5, 50]) + bytes([4, 250]))
write("vdrive", "enable-then-nmt-stop", enable + vframe(b"\x02\x01", 0) + sync + rpdo(15, 100) + sync)
write("vdrive", "sdo-config",
      vframe(sdo(0x40, 0x1000), 6) + vframe(sdo(0x2B, 0x1017, 0, u16(50)), 6) +
      vframe(sdo(0x23, 0x1400, 1, u32(0x80000201)), 6) + vframe(sdo(0x2F, 0x1600, 0, b"\x00"), 6) +
      vframe(sdo(0x23, 0x1600, 1, u32(0x60400010)), 6) + vframe(sdo(0x2F, 0x1600, 0, b"\x01"), 6) +
      vframe(sdo(0x23, 0x1400, 1, u32(0x00000201)), 6) + vframe(sdo(0x40, 0x1008), 6) + vframe(seg(0x60), 6) +
      vframe(sdo(0x2F, 0x6060, 0, b"\x0a"), 7) + vframe(sdo(0x23, 0x1006, 0, u32(1000)), 7))


def cmd(*words):
    """op 6: first word index, count of extra words, extra word indexes (see fuzz_vdrive.cpp kWords)."""
    return bytes([6, words[0], len(words) - 1] + list(words[1:]))


# word indexes: 0 heartbeat 1 silent 2 reboot 3 fault 4 tpdo 5 sdo 6 plant 7 on 8 off 9 drop 10 all
# 11 delay 12 resume 13 abort 14 clear 15 * 16 ripple_scale ... 24 damping_scale.1 26 "0" 27 "1" 29 0x2310
write("vdrive", "fault-injection",
      enable + cmd(3, 29) + sync + rpdo(0x80, 0) + sync + cmd(4, 9, 27) + sync + cmd(4, 11, 27) + sync + cmd(4, 12) +
      cmd(0, 8) + bytes([5, 10]) + cmd(1, 7) + sync + cmd(1, 8) + cmd(2) + cmd(6, 16, 27) + cmd(5, 13, 30, 15, 29) +
      vframe(sdo(0x40, 0x6071), 6) + cmd(5, 13, 14))

# ---- daemon_config: the shipped configurations ---------------------------------------------------
for name in ("hdtorqued.yaml", "hdtorqued-2axes.yaml"):
    with open(os.path.join(ROOT, "config", name), "rb") as f:
        write("daemon_config", name, f.read())
write("daemon_config", "minimal.yaml", b"""bus: {interface: can0}
cycle: {period_us: 1000}
axes:
  - node_id: 3
    limits: {rated_torque_nm: 35}
    sensors: {torque_nm_per_lsb: 0.01}
    controller: {torque_limit_nm: 30}
""")

# ---- control_request: flags, request line, NUL, daemon text --------------------------------------
requests = ["ping", "status", "status json", "stats json", "stats", "afc on kind=dob axis=0", "afc off",
            "afc reset axis=1", "reference set 1.5", "reference step to=2 from=0 at_s=1 axis=0",
            "reference sine amplitude_nm=1 frequency_hz=2 offset_nm=0.5", "reference gravity amplitude_nm=35.4 ratio=50",
            "reference eq14", "reference config", "gain 2 100 axis=1", "record start /tmp/x.csv", "record stop",
            "fault reset", "fault reset axis=127"]
for i, r in enumerate(requests):
    write("control_request", "%02d-%s" % (i, r.split()[0]), bytes([i % 8]) + r.encode() + b"\0" + b'joint "1"\n\x01')

# ---- exchange_command: limit byte, then per cycle op [ref ff flags version^1 seq] ----------------
def xcmd(op, ref=0.0, ff=0.0, flags=2, version_xor=0, seq=0):
    if not op & 1:
        return bytes([op])
    return bytes([op]) + struct.pack("<ddIII", ref, ff, flags, version_xor, seq)


write("exchange_command", "stream-within-limit", bytes([1]) + b"".join(xcmd(1, 0.1 * i, -0.05 * i, 2 | (i & 1), 0, i) for i in range(20)))
write("exchange_command", "nan-inf-limit", bytes([1]) + xcmd(1, float("nan"), seq=1) + xcmd(1, 1.0, float("inf"), seq=2) +
      xcmd(1, 10.5, seq=3) + xcmd(1, 6.0, 6.0, seq=4) + xcmd(1, -10.0, seq=5) + xcmd(1, 1.0, 99.0, flags=0, seq=6))
write("exchange_command", "header-and-claim", bytes([2]) + xcmd(1, 1.0, seq=1) + xcmd(4) + xcmd(8) + xcmd(0) + xcmd(17, 2.0, seq=2) +
      xcmd(33, 3.0, seq=3) + xcmd(1, 4.0, seq=4, version_xor=3) + xcmd(1, 5.0, flags=0x80, seq=5))
write("exchange_command", "killed-mid-write", bytes([1]) + xcmd(1, 1.0, seq=1) + xcmd(3, 2.0, seq=2) + xcmd(0) + xcmd(0) +
      xcmd(1, -2.0, seq=0) + xcmd(0))

# ---- eds: one small file per vendor quirk the EDS/DCF reader accepts -------------------------------
write("eds", "crlf-short-types.eds",
      b"[1000]\r\nParameterName=Device type\r\nObjectType=0x7\r\nDataType=0x7\r\nAccessType=ro\r\nPDOMapping=0\r\n")
write("eds", "lists-deviceinfo.eds", b"""; comment
[DeviceInfo]
VendorNumber=0x26C
[MandatoryObjects]
SupportedObjects=1
1=0x1000
[1000]
ParameterName=Device Type
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x00060192
PDOMapping=0
""")
write("eds", "tpdo-nodeid.eds", b"""[1800]
ParameterName=TPDO1
ObjectType=0x9
SubNumber=3
[1800sub0]
ParameterName=n
DataType=0x0005
AccessType=ro
DefaultValue=2
[1800sub1]
ParameterName=COB-ID
DataType=0x0007
AccessType=rw
DefaultValue=$NODEID+0x40000180
[1800sub2]
ParameterName=type
DataType=0x0005
AccessType=rw
DefaultValue=255
""")
write("eds", "compact-sub-obj.dcf", b"""[1016]
ParameterName=Consumer heartbeat time
ObjectType=0x8
DataType=0x0007
AccessType=rw
DefaultValue=0
CompactSubObj=2
[1016Name]
NrOfEntries=1
1=Master
[1016Value]
NrOfEntries=1
2=0x000100C8
""")
write("eds", "parameter-value.dcf", b"""[1017]
ParameterName=Heartbeat
DataType=0x0006
AccessType=RW
DefaultValue=0
ParameterValue=100
[1006]
ParameterName=Cycle
ObjectType=7
DataType=7
AccessType=rw
DefaultValue=0x180 + $NODEID
""")
write("eds", "mapping-hex-sub.eds", b"""[1A00]
ParameterName=TPDO1 mapping
SubNumber=12
[1A00subA]
ParameterName=entry 10
DataType=0x0007
AccessType=rw
DefaultValue=0x60410010
[6041]
ParameterName=Statusword
DataType=0x0006
AccessType=ro
PDOMapping=1
[6071]
ParameterName=Target torque
DataType=0x0003
AccessType=rww
PDOMapping=1
""")
