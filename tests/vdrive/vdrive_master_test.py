#!/usr/bin/python3
"""hd-vdrive against an independent CANopen master written here with python3-can only.

Runs on a real SocketCAN interface (default vcan1; HDT_VDRIVE_IFACE overrides). Every test starts its
own hd-vdrive process (path: argv[1] or $HDT_BIN_DIR/hd-vdrive) and talks to it frame by frame: SDO
expedited/segmented transfers and abort codes, the five NMT commands, heartbeat period, the CiA 402
state machine over PDOs, PDO remapping, the SYNC-loss and RPDO-loss reactions and the run-time fault
injection over the control socket. Inside user-mode Linux time is coarse, so only generous bounds on
wall-clock durations are asserted; counts of SYNC cycles are exact (lockstep).

Usage: vdrive_master_test.py PATH/TO/hd-vdrive [unittest args]
"""
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
import unittest

import can

IFACE = os.environ.get("HDT_VDRIVE_IFACE", "vcan1")
NODE = 1
BINARY = None

SDO_RX = 0x600 + NODE
SDO_TX = 0x580 + NODE
HB = 0x700 + NODE
EMCY = 0x080 + NODE
TPDO1 = 0x180 + NODE
RPDO1 = 0x200 + NODE


class Drive:
    """One hd-vdrive process plus a bus and a control-socket client."""

    def __init__(self, extra_yaml="", args=()):
        self.dir = tempfile.TemporaryDirectory(prefix="vdrive-test-")
        self.ctl_path = os.path.join(self.dir.name, "ctl.sock")
        cfg = os.path.join(self.dir.name, "vdrive.yaml")
        with open(cfg, "w") as f:
            f.write("vdrive:\n  iface: %s\n  node_id: %d\n  control_socket: %s\n%s" %
                    (IFACE, NODE, self.ctl_path, extra_yaml))
        self.bus = can.Bus(interface="socketcan", channel=IFACE, receive_own_messages=False)
        self.log = open(os.path.join(self.dir.name, "stderr.txt"), "w+")
        self.proc = subprocess.Popen([BINARY, "--config", cfg] + list(args), stderr=self.log, stdout=self.log)
        self.ctl = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.ctl.bind(os.path.join(self.dir.name, "client.sock"))
        self.ctl.settimeout(5.0)

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.bus.shutdown()
        self.ctl.close()
        self.log.close()
        self.dir.cleanup()

    def stderr(self):
        self.log.flush()
        self.log.seek(0)
        return self.log.read()

    # ---- bus helpers ---------------------------------------------------------------------------
    def send(self, cob, data=b""):
        self.bus.send(can.Message(arbitration_id=cob, data=bytes(data), is_extended_id=False))

    def recv(self, cob, timeout=3.0, pred=None):
        """Next frame with this COB-ID (and pred), or None."""
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            m = self.bus.recv(left)
            if m is None:
                return None
            if m.arbitration_id == cob and not m.is_error_frame and (pred is None or pred(m)):
                return m

    def collect_until(self, cob, timeout=3.0):
        """Every frame up to and including the next one with this COB-ID."""
        out = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.bus.recv(max(0.0, end - time.monotonic()))
            if m is None:
                break
            out.append(m)
            if m.arbitration_id == cob:
                break
        return out

    def drain(self, quiet=0.05):
        while self.bus.recv(quiet) is not None:
            pass

    def wait_bootup(self, timeout=10.0):
        m = self.recv(HB, timeout, lambda m: bytes(m.data) == b"\x00")
        if m is None:
            raise AssertionError("no boot-up from node %d; hd-vdrive said:\n%s" % (NODE, self.stderr()))
        return m

    def command(self, text):
        self.ctl.sendto(text.encode(), self.ctl_path)
        reply = self.ctl.recv(512).decode()
        return reply.strip()

    # ---- SDO client (expedited and segmented), independent of the project's code ------------------
    def sdo_upload(self, index, sub):
        self.send(SDO_RX, struct.pack("<BHB4x", 0x40, index, sub))
        r = self.recv(SDO_TX)
        assert r is not None, "no SDO answer for 0x%04X:%02X" % (index, sub)
        cs = r.data[0]
        if cs == 0x80:
            return ("abort", struct.unpack_from("<I", r.data, 4)[0])
        if cs & 0xE0 != 0x40:
            raise AssertionError("bad upload response %s" % r.data.hex())
        if cs & 0x02:  # expedited
            n = 4 - ((cs >> 2) & 3) if cs & 0x01 else 4
            return bytes(r.data[4:4 + n])
        size = struct.unpack_from("<I", r.data, 4)[0] if cs & 0x01 else None
        out = b""
        toggle = 0
        while True:
            self.send(SDO_RX, bytes([0x60 | (toggle << 4)]) + b"\x00" * 7)
            s = self.recv(SDO_TX)
            assert s is not None, "no upload segment"
            if s.data[0] == 0x80:
                return ("abort", struct.unpack_from("<I", s.data, 4)[0])
            assert (s.data[0] >> 4) & 1 == toggle, "toggle bit"
            n = 7 - ((s.data[0] >> 1) & 7)
            out += bytes(s.data[1:1 + n])
            toggle ^= 1
            if s.data[0] & 0x01:
                break
        if size is not None:
            assert len(out) == size, "size %d != %d" % (len(out), size)
        return out

    def sdo_download(self, index, sub, data):
        data = bytes(data)
        if len(data) <= 4:
            cs = 0x23 | ((4 - len(data)) << 2)
            self.send(SDO_RX, struct.pack("<BHB", cs, index, sub) + data + b"\x00" * (4 - len(data)))
            r = self.recv(SDO_TX)
            assert r is not None, "no SDO answer"
            if r.data[0] == 0x80:
                return struct.unpack_from("<I", r.data, 4)[0]
            assert r.data[0] == 0x60, r.data.hex()
            return 0
        return self.sdo_download_segmented(index, sub, data)

    def sdo_download_segmented(self, index, sub, data):
        self.send(SDO_RX, struct.pack("<BHBI", 0x21, index, sub, len(data)))
        r = self.recv(SDO_TX)
        assert r is not None
        if r.data[0] == 0x80:
            return struct.unpack_from("<I", r.data, 4)[0]
        assert r.data[0] == 0x60
        toggle = 0
        pos = 0
        while pos < len(data):
            chunk = data[pos:pos + 7]
            pos += len(chunk)
            last = 1 if pos >= len(data) else 0
            cs = (toggle << 4) | ((7 - len(chunk)) << 1) | last
            self.send(SDO_RX, bytes([cs]) + chunk + b"\x00" * (7 - len(chunk)))
            r = self.recv(SDO_TX)
            assert r is not None
            if r.data[0] == 0x80:
                return struct.unpack_from("<I", r.data, 4)[0]
            assert r.data[0] == 0x20 | (toggle << 4), r.data.hex()
            toggle ^= 1
        return 0

    def u32(self, index, sub=0):
        v = self.sdo_upload(index, sub)
        assert isinstance(v, bytes), v
        return int.from_bytes(v, "little")

    # ---- cyclic exchange -------------------------------------------------------------------------
    def cycle(self, cw=None, torque_pm=0):
        """One SYNC; returns the TPDO1 answer (or None). Then sends RPDO1 if cw is given."""
        self.send(0x080)
        t = self.recv(TPDO1, 3.0)
        if cw is not None:
            self.send(RPDO1, struct.pack("<Hh", cw, torque_pm))
        return t

    def enable(self):
        self.send(0x000, bytes([0x01, NODE]))
        assert self.sdo_download(0x6060, 0, b"\x0a") == 0
        self.cycle(0x06)
        self.cycle(0x07)
        self.cycle(0x0F)
        t = self.cycle(0x0F)
        assert t is not None and struct.unpack_from("<H", t.data, 0)[0] & 0x6F == 0x27, t


class VdriveTest(unittest.TestCase):
    extra_yaml = ""

    def setUp(self):
        self.d = Drive(self.extra_yaml)
        self.d.wait_bootup()

    def tearDown(self):
        self.d.close()

    def test_identity_objects_expedited_and_segmented(self):
        d = self.d
        self.assertEqual(d.u32(0x1000), 0x00020192)
        self.assertEqual(d.u32(0x1018, 0), 4)
        self.assertEqual(d.u32(0x1018, 2), 0x48440402)
        self.assertEqual(d.sdo_upload(0x1008, 0), b"hd-vdrive")
        self.assertEqual(d.u32(0x1014), 0x80 + NODE)
        self.assertEqual(d.u32(0x6502) & (1 << 9), 1 << 9)
        # Segmented download of 4 bytes is legal too.
        self.assertEqual(d.sdo_download_segmented(0x1006, 0, struct.pack("<I", 2000)), 0)
        self.assertEqual(d.u32(0x1006), 2000)

    def test_abort_codes(self):
        d = self.d
        self.assertEqual(d.sdo_upload(0x2000, 0), ("abort", 0x06020000))
        self.assertEqual(d.sdo_download(0x1000, 0, struct.pack("<I", 1)), 0x06010002)
        self.assertEqual(d.sdo_download(0x6041, 0, struct.pack("<H", 1)), 0x06010002)
        self.assertEqual(d.sdo_download(0x6040, 0, struct.pack("<I", 6)), 0x06070010)
        self.assertEqual(d.sdo_download(0x6060, 0, b"\x04"), 0x06090030)
        self.assertEqual(d.sdo_download(0x1600, 0, b"\x01"), 0x08000022)
        self.assertEqual(d.sdo_download_segmented(0x1008, 0, b"other-name"), 0x06010002)

    def test_nmt_all_five_commands(self):
        d = self.d
        d.send(0x000, bytes([0x01, NODE]))
        self.assertIsNotNone(d.recv(HB, 3, lambda m: m.data[0] == 0x05))
        d.send(0x000, bytes([0x02, 0]))  # broadcast
        self.assertIsNotNone(d.recv(HB, 3, lambda m: m.data[0] == 0x04))
        d.drain()
        d.send(SDO_RX, struct.pack("<BHB4x", 0x40, 0x1000, 0))
        self.assertIsNone(d.recv(SDO_TX, 0.5), "SDO answered while stopped")
        d.send(0x000, bytes([0x80, NODE]))
        self.assertIsNotNone(d.recv(HB, 3, lambda m: m.data[0] == 0x7F))
        self.assertEqual(d.sdo_download(0x1017, 0, struct.pack("<H", 500)), 0)
        d.send(0x000, bytes([0x82, NODE]))
        d.wait_bootup(3)
        self.assertEqual(d.u32(0x1017), 100)  # communication objects back to defaults
        self.assertEqual(d.sdo_download(0x6072, 0, struct.pack("<H", 1000)), 0)
        d.send(0x000, bytes([0x81, NODE]))
        d.wait_bootup(3)
        self.assertEqual(d.u32(0x6072), 2800)  # application objects too

    def test_heartbeat_period_follows_0x1017(self):
        d = self.d
        self.assertEqual(d.sdo_download(0x1017, 0, struct.pack("<H", 50)), 0)
        d.drain(0.01)
        stamps = []
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            m = d.recv(HB, 1.0)
            if m is not None:
                stamps.append(m.timestamp)
        self.assertGreaterEqual(len(stamps), 10)
        mean_ms = (stamps[-1] - stamps[0]) / (len(stamps) - 1) * 1000
        print("heartbeat 0x1017=50 ms: %d frames, mean interval %.1f ms" % (len(stamps), mean_ms))
        self.assertGreater(mean_ms, 40)
        self.assertLess(mean_ms, 90)
        self.assertEqual(d.sdo_download(0x1017, 0, struct.pack("<H", 0)), 0)
        d.drain(0.1)
        self.assertIsNone(d.recv(HB, 0.5), "heartbeat with 0x1017 = 0")

    def test_state_machine_over_pdos(self):
        d = self.d
        d.send(0x000, bytes([0x01, NODE]))
        self.assertEqual(d.sdo_download(0x6060, 0, b"\x0a"), 0)
        self.assertEqual(d.sdo_upload(0x6061, 0), b"\x0a")
        sw = lambda t: struct.unpack_from("<H", t.data, 0)[0]
        self.assertEqual(sw(d.cycle(0x06)) & 0x4F, 0x40)  # switch on disabled
        self.assertEqual(sw(d.cycle(0x07)) & 0x6F, 0x21)  # ready to switch on
        self.assertEqual(sw(d.cycle(0x0F)) & 0x6F, 0x23)  # switched on
        self.assertEqual(sw(d.cycle(0x0F, 300)) & 0x6F, 0x27)  # operation enabled
        d.cycle(0x0F, 300)
        self.assertEqual(struct.unpack("<h", d.sdo_upload(0x6077, 0))[0], 300)  # torque actual, per mille
        self.assertEqual(sw(d.cycle(0x07, 300)) & 0x6F, 0x27)  # disable operation latched at next SYNC
        self.assertEqual(sw(d.cycle(0x07, 300)) & 0x6F, 0x23)
        d.cycle(0x07, 300)
        self.assertEqual(struct.unpack("<h", d.sdo_upload(0x6077, 0))[0], 0)  # no torque outside OE

    def test_tpdo1_default_layout_and_remapping(self):
        d = self.d
        d.send(0x000, bytes([0x01, NODE]))
        t = d.cycle()
        self.assertEqual(len(t.data), 8)  # statusword, 0x2110, 0x6064
        d.send(0x000, bytes([0x80, NODE]))
        self.assertEqual(d.sdo_download(0x1800, 1, struct.pack("<I", 0x80000000 | TPDO1)), 0)
        self.assertEqual(d.sdo_download(0x1A00, 0, b"\x00"), 0)
        self.assertEqual(d.sdo_download(0x1A00, 1, struct.pack("<I", 0x60410010)), 0)
        self.assertEqual(d.sdo_download(0x1A00, 2, struct.pack("<I", 0x606C0020)), 0)
        self.assertEqual(d.sdo_download(0x1A00, 0, b"\x02"), 0)
        self.assertEqual(d.sdo_download(0x1800, 2, b"\x02"), 0)  # every 2nd SYNC
        self.assertEqual(d.sdo_download(0x1800, 1, struct.pack("<I", TPDO1)), 0)
        d.send(0x000, bytes([0x01, NODE]))
        got = 0
        for _ in range(6):
            d.send(0x080)
            m = d.recv(TPDO1, 0.3)
            if m is not None:
                got += 1
                self.assertEqual(len(m.data), 6)
                vel = struct.unpack_from("<i", m.data, 2)[0]
                self.assertGreater(vel, 60000)  # ~11.4 rps × 6000 counts
        self.assertEqual(got, 3)

    def test_rpdo_loss_faults_after_configured_cycles_when_switched_on(self):
        # Off by default (a real drive has no RPDO timeout of its own): switched on here.
        self.d.close()
        self.d = Drive("  safety: {rpdo_timeout_cycles: 5}\n")
        self.d.wait_bootup()
        d = self.d
        d.enable()
        n = 0
        emcy = None
        while emcy is None and n < 20:
            d.send(0x080)
            n += 1
            for m in d.collect_until(TPDO1):  # the EMCY comes before that SYNC's TPDO
                if m.arbitration_id == EMCY:
                    emcy = m
        self.assertIsNotNone(emcy)
        code = struct.unpack_from("<H", emcy.data, 0)[0]
        self.assertEqual(code, 0x8250)
        # The first SYNC latched the RPDO sent after enabling; then 5 SYNCs without one.
        print("RPDO loss: EMCY 0x%04X at the %d. SYNC without a new RPDO" % (code, n - 1))
        self.assertEqual(n - 1, 5)
        t = d.cycle()
        self.assertEqual(struct.unpack_from("<H", t.data, 0)[0] & 0x4F, 0x08)  # fault
        self.assertEqual(int.from_bytes(d.sdo_upload(0x603F, 0), "little"), 0x8250)
        # Fault reset -> EMCY error reset, switch on disabled.
        d.send(RPDO1, struct.pack("<Hh", 0x80, 0))
        d.send(0x080)
        r = d.recv(EMCY, 3)
        self.assertEqual(bytes(r.data), b"\x00" * 8)

    def test_fault_injection_over_control_socket(self):
        d = self.d
        self.assertEqual(d.command("fault 0x2310"), "ok")
        e = d.recv(EMCY, 3)
        self.assertIsNotNone(e)
        self.assertEqual(struct.unpack_from("<HB", e.data, 0), (0x2310, 0x01))
        self.assertEqual(d.u32(0x1003, 0), 1)
        self.assertEqual(d.u32(0x1003, 1), 0x2310)
        self.assertTrue(d.command("bogus").startswith("error:"))
        self.assertEqual(d.command("heartbeat off"), "ok")
        d.drain(0.15)
        self.assertIsNone(d.recv(HB, 0.5))
        self.assertEqual(d.command("heartbeat on"), "ok")
        self.assertIsNotNone(d.recv(HB, 3))
        self.assertEqual(d.command("sdo abort 0x1018 2 0x08000020"), "ok")
        self.assertEqual(d.sdo_upload(0x1018, 2), ("abort", 0x08000020))
        self.assertEqual(d.command("reboot"), "ok")
        d.wait_bootup(3)
        d.send(0x000, bytes([0x01, NODE]))
        self.assertEqual(d.command("tpdo drop 2"), "ok")
        got = []
        for timeout in (0.3, 0.3, 3.0):
            d.send(0x080)
            got.append(d.recv(TPDO1, timeout) is not None)
        self.assertEqual(got, [False, False, True])
        self.assertEqual(d.command("silent on"), "ok")
        d.drain(0.2)
        self.assertIsNone(d.recv(HB, 0.5))
        self.assertEqual(d.command("silent off"), "ok")
        self.assertEqual(d.u32(0x1000), 0x00020192)


class SyncLossTest(unittest.TestCase):
    """SYNC missing in Operation enabled: 0x1006 = 20 ms, bound 10 cycles = 200 ms (user-mode Linux
    stalls for tens of ms, so the bound is kept well above that)."""

    extra_yaml = "  safety: {sync_timeout_cycles: 10, sync_timeout_min_s: 0}\n"

    def setUp(self):
        self.d = Drive(self.extra_yaml)
        self.d.wait_bootup()

    def tearDown(self):
        self.d.close()

    def test_sync_loss_reaction_time_in_cycles(self):
        d = self.d
        self.assertEqual(d.sdo_download(0x1006, 0, struct.pack("<I", 20000)), 0)
        d.enable()
        for _ in range(5):
            d.cycle(0x0F, 200)
            time.sleep(0.02)
        # The last SYNC's time is taken before it is sent (the socket's receive timestamps are the
        # same wall clock): the drive counts its 10 cycles from receiving it, so no earlier than
        # this; the TPDO answering it can come late on a loaded machine and is no lower bound.
        t_sync = time.time()
        d.send(0x080)
        last = d.recv(TPDO1, 3)
        d.send(RPDO1, struct.pack("<Hh", 0x0F, 200))
        self.assertIsNotNone(last)
        e = d.recv(EMCY, 5)
        self.assertIsNotNone(e, "no EMCY after SYNC loss")
        self.assertEqual(struct.unpack_from("<H", e.data, 0)[0], 0x8700)
        dt = e.timestamp - t_sync
        print("SYNC loss: EMCY 0x8700 %.1f ms after the last SYNC = %.2f cycles of 0x1006 (bound 10); "
              "%.1f ms after its TPDO" % (dt * 1000, dt / 0.020, (e.timestamp - last.timestamp) * 1000))
        self.assertGreaterEqual(dt, 0.200 - 0.002)
        self.assertLess(dt, 1.0)
        self.assertEqual(int.from_bytes(d.sdo_upload(0x603F, 0), "little"), 0x8700)
        self.assertEqual(struct.unpack("<h", d.sdo_upload(0x6077, 0))[0], 0)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        BINARY = os.path.join(os.environ.get("HDT_BIN_DIR", "build/bin"), "hd-vdrive")
    else:
        BINARY = sys.argv.pop(1)
    unittest.main(verbosity=2)
