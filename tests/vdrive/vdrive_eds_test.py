#!/usr/bin/python3
"""hd-vdrive emulating the two fixture vendor drives (--eds, --profile) against a python3-can master.

One hd-vdrive process per drive on a real SocketCAN interface (default vcan1; HDT_VDRIVE_IFACE
overrides), started with tests/data/eds/<drive>_cst.eds and config/drives/<drive>-vdrive.yaml. The
checks of one drive share its boot: what the vendor's dictionary says (objects absent, defaults,
COB-ID reserved bit, device type), the 0x6071 base of the profile (rated torque in uNm on the EPOS4,
rated current x torque constant on the C5-E) times gear ratio x efficiency as seen in the sensor
object of a TPDO, the 0x6072 clip, and a synchronous TPDO kept back by its inhibit time. Lockstep:
every count of SYNC cycles is exact.

Usage: vdrive_eds_test.py PATH/TO/hd-vdrive [unittest args]
"""
import os
import struct
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vdrive_master_test as vm  # noqa: E402

SRC = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NODE = vm.NODE
TPDO1 = 0x180 + NODE
RPDO1 = 0x200 + NODE
SDO_TX = 0x580 + NODE
SDO_RX = 0x600 + NODE
NO_OBJECT = 0x06020000

# A plant whose torque follows the command within a cycle (first order, 0.1 ms), locked load, no
# ripple, no noise, fine ADC: the sensor object shows the command's scaling directly.
PLANT_YAML = """plant:
  model: {num: [10000.0], den: [1.0, 10000.0]}
  load: {locked: true}
  ripple: {scale: 0.0}
  sensor: {noise_std_nm: 0.0, range_nm: 100, adc_bits: 20}
"""


def start(drive, period_s):
    d = vm.Drive("  period_s: %g\n%s" % (period_s, PLANT_YAML),
                 ["--eds", os.path.join(SRC, "tests/data/eds/%s_cst.eds" % drive),
                  "--profile", os.path.join(SRC, "config/drives/%s-vdrive.yaml" % drive)])
    d.wait_bootup()
    return d


def ok(d, index, sub, data):
    code = d.sdo_download(index, sub, data)
    assert code == 0, "write 0x%04X:%02X: abort 0x%08X" % (index, sub, code)


def sync_cycle(d, cw=None, torque_pm=0):
    """One SYNC, then an SDO round trip as a barrier; returns the TPDO1 frame of that SYNC or None.
    Then sends RPDO1 (controlword, target torque) when cw is given."""
    d.send(0x080)
    d.send(SDO_RX, struct.pack("<BHB4x", 0x40, 0x1001, 0))
    tpdo = None
    while True:
        m = d.bus.recv(3.0)
        assert m is not None, "no SDO answer after SYNC; hd-vdrive said:\n" + d.stderr()
        if m.arbitration_id == TPDO1:
            tpdo = m
        if m.arbitration_id == SDO_TX:
            break
    if cw is not None:
        d.send(RPDO1, struct.pack("<Hh", cw, torque_pm))
    return tpdo


def map_pdo(d, comm, mapping, cob, entries, ttype=None):
    """Disable, remap and enable one PDO (CiA 301 order)."""
    ok(d, comm, 1, struct.pack("<I", 0x80000000 | cob))
    ok(d, mapping, 0, b"\x00")
    for i, e in enumerate(entries, 1):
        ok(d, mapping, i, struct.pack("<I", e))
    ok(d, mapping, 0, bytes([len(entries)]))
    if ttype is not None:
        ok(d, comm, 2, bytes([ttype]))
    ok(d, comm, 1, struct.pack("<I", cob))


def enable_cst(d):
    """RPDO1 = controlword + target torque, mode 10, NMT start, Operation enabled."""
    map_pdo(d, 0x1400, 0x1600, RPDO1, [0x60400010, 0x60710010], 1)
    ok(d, 0x6060, 0, b"\x0a")
    d.send(0x000, bytes([0x01, NODE]))
    for cw in (0x06, 0x07, 0x0F):
        sync_cycle(d, cw)


def count_tpdos(d, n, torque_pm):
    return sum(1 for _ in range(n) if sync_cycle(d, 0x0F, torque_pm) is not None)


def settle(d, torque_pm, cycles=6):
    """TPDO1 after a few cycles at this command (it shows two SYNCs after it was sent)."""
    t = None
    for _ in range(cycles):
        t = sync_cycle(d, 0x0F, torque_pm) or t
    assert t is not None, "no TPDO1"
    return t


class Epos4Test(unittest.TestCase):
    def setUp(self):
        self.d = start("epos4", 0.0005)  # no 0x1006 on this drive: the lockstep step is period_s

    def tearDown(self):
        self.d.close()

    def test_dictionary_uNm_rated_torque_gear_and_the_1ms_inhibit_at_2kHz(self):
        d = self.d
        # What the vendor's dictionary says.
        self.assertEqual(d.sdo_upload(0x1006, 0), ("abort", NO_OBJECT))
        self.assertEqual(d.sdo_download(0x1006, 0, struct.pack("<I", 1000)), NO_OBJECT)
        self.assertEqual(d.sdo_upload(0x6072, 0), ("abort", NO_OBJECT))
        self.assertEqual(d.sdo_upload(0x1019, 0), ("abort", NO_OBJECT))
        self.assertEqual(d.u32(0x1800, 1), 0x40000180 + NODE)  # bit 30 set by default
        self.assertEqual(d.u32(0x1801, 1), 0xC0000280 + NODE)
        self.assertEqual(d.u32(0x1000), 0x00020192)             # from the profile
        self.assertEqual(d.u32(0x1018, 1), 0xFB)                # [DeviceInfo] VendorNumber
        self.assertEqual(d.u32(0x6076), 0)                      # to be written by the master
        self.assertEqual(d.u32(0x1017), 0)                      # no heartbeat by default
        self.assertEqual(d.sdo_upload(0x6007, 0), struct.pack("<h", 3))
        # 12 mapping entries per PDO in this dictionary, no 13th.
        self.assertEqual(d.u32(0x1A00, 0x0C), 0)
        self.assertEqual(d.sdo_upload(0x1A00, 0x0D), ("abort", 0x06090011))
        # The inhibit time may not change while the PDO is valid.
        self.assertEqual(d.sdo_download(0x1800, 3, struct.pack("<H", 0)), 0x06090030)

        # TPDO1: statusword, analog input 1 (mV), position; SYNC; inhibit left at 10 (1 ms).
        map_pdo(d, 0x1800, 0x1A00, TPDO1 | 0x40000000, [0x60410010, 0x31600110, 0x60640020], 1)
        ok(d, 0x6076, 0, struct.pack("<I", 875000))  # uNm
        enable_cst(d)
        # 200 per mille x 0.875 Nm x 50 x 0.8 = 7 Nm at the output, 100 mV/Nm -> 700 mV.
        t = settle(d, 200)
        sw, mv, _pos = struct.unpack("<HhI", bytes(t.data))
        self.assertEqual(sw & 0x6F, 0x27)
        self.assertAlmostEqual(mv, 700, delta=6)
        # At 2 kHz a 1 ms inhibit time passes every other SYNC TPDO.
        self.assertEqual(count_tpdos(d, 20, 200), 10)
        # Inhibit time 0 (written while the PDO is not valid): every SYNC.
        ok(d, 0x1800, 1, struct.pack("<I", 0xC0000000 | TPDO1))
        ok(d, 0x1800, 3, struct.pack("<H", 0))
        ok(d, 0x1800, 1, struct.pack("<I", 0x40000000 | TPDO1))
        self.assertEqual(count_tpdos(d, 20, 200), 20)


class C5eTest(unittest.TestCase):
    def setUp(self):
        self.d = start("c5e", 0.001)

    def tearDown(self):
        self.d.close()

    def test_dictionary_rated_current_scaling_max_torque_clip_and_10ms_inhibit(self):
        d = self.d
        self.assertEqual(d.u32(0x1000), 0x00060192)
        self.assertEqual(d.sdo_upload(0x6076, 0), ("abort", NO_OBJECT))
        self.assertEqual(d.sdo_download(0x6076, 0, struct.pack("<I", 1000)), NO_OBJECT)
        self.assertEqual(d.u32(0x1006), 0)
        self.assertEqual(d.u32(0x1800, 1), 0x180 + NODE)
        self.assertEqual(d.u32(0x203B, 1), 1000)  # rated current, mA
        self.assertEqual(d.sdo_upload(0x6072, 0), struct.pack("<H", 100))
        ok(d, 0x1006, 0, struct.pack("<I", 1000))

        # TPDO1: statusword, analog input 1 (I32), torque actual value; inhibit left at 100 (10 ms).
        map_pdo(d, 0x1800, 0x1A00, TPDO1, [0x60410010, 0x33200120, 0x60770010], 1)
        ok(d, 0x203B, 1, struct.pack("<I", 3500))  # mA
        enable_cst(d)
        # 500 per mille clipped to 0x6072 = 100: 100 x 3.5 A x 0.25 Nm/A x 50 x 0.8 / 1000 = 3.5 Nm.
        t = settle(d, 500, 25)  # a TPDO every 10th SYNC: the last one well after the command
        sw, mv, tq = struct.unpack("<Hih", bytes(t.data))
        self.assertEqual(sw & 0x6F, 0x27)
        self.assertEqual(tq, 100)
        self.assertAlmostEqual(mv, 350, delta=6)
        # At 1 kHz a 10 ms inhibit time passes every tenth SYNC TPDO.
        self.assertEqual(count_tpdos(d, 30, 500), 3)
        ok(d, 0x1800, 1, struct.pack("<I", 0x80000000 | TPDO1))
        ok(d, 0x1800, 3, struct.pack("<H", 0))
        ok(d, 0x1800, 1, struct.pack("<I", TPDO1))
        # 0x6072 = 1000: 500 per mille passes: 17.5 Nm -> 1750 mV.
        ok(d, 0x6072, 0, struct.pack("<H", 1000))
        t = settle(d, 500)
        sw, mv, tq = struct.unpack("<Hih", bytes(t.data))
        self.assertEqual(tq, 500)
        self.assertAlmostEqual(mv, 1750, delta=6)
        self.assertEqual(count_tpdos(d, 20, 500), 20)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        vm.BINARY = os.path.join(os.environ.get("HDT_BIN_DIR", "build/bin"), "hd-vdrive")
    else:
        vm.BINARY = sys.argv.pop(1)
    unittest.main(verbosity=2)
