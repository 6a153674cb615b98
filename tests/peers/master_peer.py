#!/usr/bin/python3
"""An independent CANopen master for tests, written from CiA 301/402 with python3-can only.

It drives a device under test through NMT, SDO (expedited and segmented, both directions, and the
abort paths), PDO re-mapping, SYNC/TPDO and the CiA 402 enable sequence, and checks every answer
byte for byte. Exit status 0 when every check passed; otherwise the failed checks are printed and
the status is 1.

Usage: master_peer.py --iface vcan2 --node 7 [--device-name TEXT] [--domain-index HEX|none]
                      [--tpdo1-extra HEX:SUB:BITS]
  --device-name   expected 0x1008 (default "hdtorque device-side test")
  --domain-index  a writable DOMAIN/string object for the segmented download checks (default 2100;
                  "none" skips them)
"""
import argparse
import struct
import sys
import time

import can

FAILS = []


def check(cond, what):
    print(("ok    " if cond else "FAIL  ") + what, flush=True)
    if not cond:
        FAILS.append(what)
    return cond


class Master:
    def __init__(self, bus, node):
        self.bus, self.node = bus, node

    def send(self, cob, data):
        self.bus.send(can.Message(arbitration_id=cob, data=bytes(data), is_extended_id=False))

    def recv(self, cob, timeout=5.0):
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            m = self.bus.recv(timeout=left)
            if m is not None and not m.is_error_frame and m.arbitration_id == cob:
                return bytes(m.data)

    def drain(self):
        while self.bus.recv(timeout=0) is not None:
            pass

    def sdo(self, req, timeout=5.0):
        self.send(0x600 + self.node, req)
        return self.recv(0x580 + self.node, timeout)

    def upload(self, idx, sub):
        """Returns (data, abort_code)."""
        r = self.sdo(struct.pack("<BHBI", 0x40, idx, sub, 0))
        if r is None:
            return None, "timeout"
        if r[0] == 0x80:
            return None, struct.unpack_from("<I", r, 4)[0]
        if r[0] & 0xE0 != 0x40 or struct.unpack_from("<HB", r, 1) != (idx, sub):
            return None, "bad answer " + r.hex()
        if r[0] & 0x02:
            n = (r[0] >> 2) & 3 if r[0] & 1 else 0
            return r[4:8 - n], None
        size = struct.unpack_from("<I", r, 4)[0] if r[0] & 1 else None
        buf, t = b"", 0
        while True:
            s = self.sdo(bytes([0x60 | (t << 4)]) + bytes(7))
            if s is None:
                return None, "timeout"
            if s[0] == 0x80:
                return None, struct.unpack_from("<I", s, 4)[0]
            if (s[0] >> 4) & 1 != t or s[0] & 0xE0:
                return None, "bad segment " + s.hex()
            n = (s[0] >> 1) & 7
            buf += s[1:8 - n]
            if s[0] & 1:
                break
            t ^= 1
        if size is not None and len(buf) != size:
            return None, "size %d != %d" % (len(buf), size)
        return buf, None

    def download(self, idx, sub, data, bad_toggle=False):
        """Returns None on success, else the abort code (or a text)."""
        if len(data) <= 4 and not bad_toggle:
            r = self.sdo(struct.pack("<BHB", 0x23 | ((4 - len(data)) << 2), idx, sub) + bytes(data).ljust(4, b"\0"))
        else:
            r = self.sdo(struct.pack("<BHBI", 0x21, idx, sub, len(data)))
            pos, t = 0, 0
            while r is not None and r[0] != 0x80 and pos < len(data):
                chunk = data[pos:pos + 7]
                pos += len(chunk)
                last = pos >= len(data)
                sent_t = (t ^ 1) if bad_toggle else t
                r = self.sdo(bytes([(sent_t << 4) | ((7 - len(chunk)) << 1) | (1 if last else 0)]) + bytes(chunk).ljust(7, b"\0"))
                t ^= 1
        if r is None:
            return "timeout"
        if r[0] == 0x80:
            return struct.unpack_from("<I", r, 4)[0]
        return None


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iface", default="vcan2")
    p.add_argument("--node", type=int, default=7)
    p.add_argument("--device-name", default="hdtorque device-side test")
    p.add_argument("--domain-index", default="2100")
    a = p.parse_args()
    dom = None if a.domain_index == "none" else int(a.domain_index, 16)
    bus = can.interface.Bus(channel=a.iface, interface="socketcan")
    m = Master(bus, a.node)
    n = a.node
    try:
        m.drain()
        m.send(0x000, [0x82, n])
        # A heartbeat the device sent just before it processed the reset may come first.
        end = time.monotonic() + 10.0
        boot = None
        while boot != b"\x00" and time.monotonic() < end:
            boot = m.recv(0x700 + n, max(0.0, end - time.monotonic()))
            if boot is None:
                break
        check(boot == b"\x00", "boot-up after NMT reset communication (last 0x%03X: %r)" % (0x700 + n, boot))

        d, e = m.upload(0x1000, 0)
        check(d == struct.pack("<I", 0x00020192), "0x1000 expedited upload = 0x00020192 (%r %r)" % (d, e))
        d, e = m.upload(0x1008, 0)
        check(d == a.device_name.encode(), "0x1008 upload (%r %r)" % (d, e))
        check(m.download(0x1017, 0, struct.pack("<H", 100)) is None, "0x1017 = 100 download")
        d, e = m.upload(0x1017, 0)
        check(d == struct.pack("<H", 100), "0x1017 reads back 100")

        # abort paths
        check(m.upload(0x2000, 0)[1] == 0x06020000, "upload of a missing object: 0x06020000")
        check(m.upload(0x1018, 9)[1] == 0x06090011, "upload of a missing subindex: 0x06090011")
        check(m.download(0x1000, 0, b"\0\0\0\0") == 0x06010002, "write of a read-only object: 0x06010002")
        check(m.download(0x1017, 0, b"\0\0\0\0") == 0x06070010, "4 bytes to a UNSIGNED16: 0x06070010")
        check(m.download(0x6060, 0, b"\x07") == 0x06090030, "mode 7 refused: 0x06090030")
        if dom is not None:
            check(m.download(dom, 0, b"0123456789abcdefghij", bad_toggle=True) == 0x05030000,
                  "segmented download with wrong toggle: 0x05030000")
        r = m.sdo(bytes([0xE0]) + bytes(7))
        check(r is not None and r[0] == 0x80 and struct.unpack_from("<I", r, 4)[0] == 0x05040001,
              "unknown command specifier: 0x05040001")
        if dom is not None:
            check(m.download(dom, 0, b"0123456789abcdefghij") is None, "segmented download of 20 bytes")
            d, e = m.upload(dom, 0)
            check(d == b"0123456789abcdefghij", "segmented upload returns the 20 bytes")
        else:
            # a segmented download to a numeric object is refused by its length, not mis-stored
            check(m.download(0x1017, 0, b"0123456789") == 0x06070010, "10 bytes to a UNSIGNED16: 0x06070010")

        # PDO re-mapping in CiA order; mapping while valid is refused
        check(m.download(0x1A00, 0, b"\x00") == 0x08000022, "mapping count while TPDO valid: 0x08000022")
        check(m.download(0x1800, 1, struct.pack("<I", 0x80000180 + n)) is None, "disable TPDO1")
        check(m.download(0x1A00, 0, b"\x00") is None, "clear TPDO1 mapping")
        check(m.download(0x1A00, 1, struct.pack("<I", 0x60410010)) is None, "map statusword")
        check(m.download(0x1A00, 2, struct.pack("<I", 0x60640020)) is None, "map position")
        check(m.download(0x1A00, 0, b"\x02") is None, "TPDO1 count 2")
        check(m.download(0x1800, 1, struct.pack("<I", 0x180 + n)) is None, "enable TPDO1")
        check(m.download(0x1800, 2, b"\x01") is None, "TPDO1 every SYNC")
        check(m.download(0x6060, 0, b"\x0a") is None, "mode 10 (CST)")
        d, e = m.upload(0x6061, 0)
        check(d == b"\x0a", "0x6061 shows 10")

        m.send(0x000, [0x01, n])
        hb, end = None, time.monotonic() + 5.0
        while hb != b"\x05" and time.monotonic() < end:
            hb = m.recv(0x700 + n, 1.0)  # one sent before the start was processed may say 0x7F
        check(hb == b"\x05", "heartbeat shows operational (%r)" % hb)

        def sync_sw(cw=None):
            if cw is not None:
                m.send(0x200 + n, struct.pack("<Hh", cw, 0))
            m.send(0x080, [])
            t = m.recv(0x180 + n, 5.0)
            if t is None or len(t) != 6:
                return None
            return struct.unpack_from("<H", t, 0)[0]

        sw = sync_sw()
        check(sw is not None and sw & 0x4F == 0x40, "TPDO1 of 6 bytes, switch on disabled (%r)" % sw)
        sw = sync_sw(0x06)
        sw = sync_sw(0x06)
        check(sw is not None and sw & 0x6F == 0x21, "ready to switch on after 0x06 (%r)" % sw)
        sw = sync_sw(0x07)
        sw = sync_sw(0x07)
        check(sw is not None and sw & 0x6F == 0x23, "switched on after 0x07 (%r)" % sw)
        sw = sync_sw(0x0F)
        sw = sync_sw(0x0F)
        check(sw is not None and sw & 0x6F == 0x27, "operation enabled after 0x0F (%r)" % sw)

        m.send(0x000, [0x02, n])
        time.sleep(0.2)
        m.drain()
        check(m.sdo(struct.pack("<BHBI", 0x40, 0x1000, 0, 0), timeout=1.0) is None, "no SDO answer when stopped")
    finally:
        bus.shutdown()
    if FAILS:
        print("%d check(s) failed" % len(FAILS), flush=True)
        return 1
    print("all checks passed", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
