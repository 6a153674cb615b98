#!/usr/bin/python3
"""An independent CANopen CiA 402 drive for tests, written from CiA 301/402 with python3-can only.

It shares no code with the project: it is the "other implementation" our master must interoperate
with. Behaviour: NMT slave (boot-up on start and after reset, heartbeat per 0x1017), SDO server
(expedited and segmented, both directions, with the usual abort codes), PDO mapping objects
0x1400/0x1600/0x1800/0x1A00 (RPDO1/TPDO1), SYNC-driven TPDO1, CiA 402 state machine, EMCY.

Misbehaviour switches (for the master's error paths):
  --device-type HEX          value of 0x1000
  --abort IDX:SUB=CODE       answer every access to that object with this abort code
  --silent IDX               never answer SDO requests for this index
  --toggle-error IDX         segmented upload of IDX: first segment carries the wrong toggle bit
  --wrong-index IDX          answer requests for IDX naming IDX+1
  --short-answer IDX         answer requests for IDX with a 4-byte SDO frame
  --heartbeat-stop N         stop the heartbeat after N heartbeats
  --emcy-storm N             after NMT start, send N EMCY frames back to back
  --reboot-after-syncs N     after N SYNCs in Operational: boot-up again (configuration lost)
  --fault-after-syncs N      after N SYNCs in Operation enabled: fault 0x2310 (EMCY + statusword)
Usage: drive_peer.py --iface vcan2 --node 5 [switches]. Prints "ready" when listening.
"""
import argparse
import struct
import sys
import time

import can

U8, I8, U16, I16, U32, I32, STR = "B", "b", "H", "h", "I", "i", "s"
RO, RW, CONST = "ro", "rw", "const"

ABORT_TOGGLE = 0x05030000
ABORT_BAD_CMD = 0x05040001
ABORT_WRITE_ONLY = 0x06010001
ABORT_READ_ONLY = 0x06010002
ABORT_NO_OBJECT = 0x06020000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_LENGTH = 0x06070010
ABORT_NO_SUB = 0x06090011
ABORT_VALUE = 0x06090030
ABORT_STATE = 0x08000022


class Drive:
    def __init__(self, bus, node, args):
        self.bus, self.node, self.args = bus, node, args
        self.hb_sent = 0
        self.syncs = 0
        self.reset_all()

    # ---- object dictionary ------------------------------------------------------------------
    def reset_all(self):
        n = self.node
        dt = int(self.args.device_type, 16)
        self.od = {
            (0x1000, 0): [U32, dt, RO], (0x1001, 0): [U8, 0, RO], (0x1006, 0): [U32, 0, RW],
            (0x1008, 0): [STR, b"python peer drive", CONST], (0x1017, 0): [U16, 0, RW],
            (0x1018, 0): [U8, 4, CONST], (0x1018, 1): [U32, 0x0000ABCD, RO], (0x1018, 2): [U32, 0x402, RO],
            (0x1018, 3): [U32, 0x00010001, RO], (0x1018, 4): [U32, 42, RO],
            (0x1400, 0): [U8, 2, CONST], (0x1400, 1): [U32, 0x200 + n, RW], (0x1400, 2): [U8, 255, RW],
            (0x1800, 0): [U8, 2, CONST], (0x1800, 1): [U32, 0x180 + n, RW], (0x1800, 2): [U8, 255, RW],
            (0x1600, 0): [U8, 1, RW], (0x1A00, 0): [U8, 1, RW],
            (0x603F, 0): [U16, 0, RO], (0x6040, 0): [U16, 0, RW], (0x6041, 0): [U16, 0x0250, RO],
            (0x6060, 0): [I8, 0, RW], (0x6061, 0): [I8, 0, RO], (0x6064, 0): [I32, 0, RO],
            (0x606C, 0): [I32, 0, RO], (0x6071, 0): [I16, 0, RW], (0x6072, 0): [U16, 1000, RW],
            (0x6076, 0): [U32, 35000, RO], (0x6077, 0): [I16, 0, RO], (0x2110, 0): [I16, 0, RO],
        }
        for i in range(1, 9):
            self.od[(0x1600, i)] = [U32, 0x60400010 if i == 1 else 0, RW]
            self.od[(0x1A00, i)] = [U32, 0x60410010 if i == 1 else 0, RW]
        self.mappable = {0x6040, 0x6041, 0x6064, 0x606C, 0x6071, 0x6077, 0x2110}
        self.nmt = 0x7F
        self.state = "SOD"
        self.last_cw = 0
        self.rpdo = None
        self.transfer = None
        self.syncs = 0

    def size(self, t):
        return struct.calcsize("<" + t) if t != STR else None

    def get_bytes(self, key):
        t, v, _ = self.od[key]
        if key == (0x6041, 0):
            v = self.statusword()
        return v if t == STR else struct.pack("<" + t, v)

    # ---- transmit ---------------------------------------------------------------------------
    def send(self, cob, data):
        self.bus.send(can.Message(arbitration_id=cob, data=bytes(data), is_extended_id=False))

    def sdo_send(self, data):
        self.send(0x580 + self.node, data)

    def abort(self, idx, sub, code):
        self.transfer = None
        self.sdo_send(struct.pack("<BHBI", 0x80, idx, sub, code))

    def bootup(self):
        self.send(0x700 + self.node, [0x00])
        self.next_hb = time.monotonic() + self.od[(0x1017, 0)][1] / 1000.0

    # ---- CiA 402 ----------------------------------------------------------------------------
    def statusword(self):
        bits = {"SOD": 0x0040, "RTSO": 0x0031, "SO": 0x0033, "OE": 0x0037, "QSA": 0x0017,
                "FRA": 0x001F, "FAULT": 0x0008}[self.state]
        return bits | 0x0200

    def on_controlword(self, cw):
        edge = (cw & 0x80) and not (self.last_cw & 0x80)
        self.last_cw = cw
        s = self.state
        if s == "FAULT":
            if edge:
                self.state = "SOD"
                self.od[(0x603F, 0)][1] = 0
            return
        if s == "FRA":
            return
        c = cw & 0x8F & ~0x80
        if (c & 0x02) == 0:
            cmd = "disable_voltage"
        elif (c & 0x04) == 0:
            cmd = "quick_stop"
        elif (c & 0x01) == 0:
            cmd = "shutdown"
        elif (c & 0x08) == 0:
            cmd = "switch_on"
        else:
            cmd = "enable"
        table = {
            ("SOD", "shutdown"): "RTSO",
            ("RTSO", "switch_on"): "SO", ("RTSO", "enable"): "OE",
            ("RTSO", "disable_voltage"): "SOD", ("RTSO", "quick_stop"): "SOD",
            ("SO", "enable"): "OE", ("SO", "shutdown"): "RTSO",
            ("SO", "disable_voltage"): "SOD", ("SO", "quick_stop"): "SOD",
            ("OE", "switch_on"): "SO", ("OE", "shutdown"): "RTSO", ("OE", "disable_voltage"): "SOD",
            ("OE", "quick_stop"): "QSA", ("QSA", "disable_voltage"): "SOD",
        }
        self.state = table.get((s, cmd), s)

    def fault(self, code):
        self.state = "FAULT"
        self.od[(0x603F, 0)][1] = code
        self.send(0x80 + self.node, struct.pack("<HB5s", code, 0x03, b"\0\0\0\0\0"))

    # ---- PDO --------------------------------------------------------------------------------
    def mapping(self, base):
        out = []
        for i in range(1, self.od[(base, 0)][1] + 1):
            m = self.od[(base, i)][1]
            out.append(((m >> 16) & 0xFFFF, (m >> 8) & 0xFF, m & 0xFF))
        return out

    def on_sync(self):
        if self.nmt != 0x05:
            return
        self.syncs += 1
        if self.args.reboot_after_syncs and self.syncs == self.args.reboot_after_syncs:
            self.reset_all()
            self.bootup()
            return
        if self.rpdo is not None:
            cob_ok = not (self.od[(0x1400, 1)][1] & 0x80000000)
            if cob_ok:
                raw = int.from_bytes(self.rpdo, "little")
                pos = 0
                for idx, sub, bits in self.mapping(0x1600):
                    v = (raw >> pos) & ((1 << bits) - 1)
                    pos += bits
                    t = self.od[(idx, sub)][0]
                    if t in (I8, I16, I32) and v & (1 << (bits - 1)):
                        v -= 1 << bits
                    self.od[(idx, sub)][1] = v
                self.on_controlword(self.od[(0x6040, 0)][1])
            self.rpdo = None
        if self.args.fault_after_syncs and self.state == "OE":
            self.oe_syncs = getattr(self, "oe_syncs", 0) + 1
            if self.oe_syncs == self.args.fault_after_syncs:
                self.fault(0x2310)
        torque = self.od[(0x6071, 0)][1] if self.state == "OE" else 0
        self.od[(0x2110, 0)][1] = max(-32768, min(32767, torque * 35 // 10))
        self.od[(0x6077, 0)][1] = torque
        self.od[(0x6064, 0)][1] = (self.od[(0x6064, 0)][1] + 7) & 0x7FFFFFFF
        cob = self.od[(0x1800, 1)][1]
        if cob & 0x80000000:
            return
        raw, pos = 0, 0
        for idx, sub, bits in self.mapping(0x1A00):
            v = int.from_bytes(self.get_bytes((idx, sub)), "little")
            raw |= (v & ((1 << bits) - 1)) << pos
            pos += bits
        self.send(cob & 0x7FF, raw.to_bytes((pos + 7) // 8, "little"))

    # ---- SDO server -------------------------------------------------------------------------
    def check_misbehaviour(self, idx, sub):
        a = self.args
        if a.silent is not None and idx == a.silent:
            return "silent"
        for spec in a.abort:
            obj, code = spec.split("=")
            i, s = obj.split(":")
            if int(i, 16) == idx and int(s, 16) == sub:
                self.abort(idx, sub, int(code, 16))
                return "done"
        if a.wrong_index is not None and idx == a.wrong_index:
            self.sdo_send(struct.pack("<BHBI", 0x43, idx + 1, sub, 0))
            return "done"
        if a.short_answer is not None and idx == a.short_answer:
            self.sdo_send(struct.pack("<BHB", 0x43, idx, sub))
            return "done"
        return None

    def write(self, idx, sub, data):
        key = (idx, sub)
        if key not in self.od:
            return ABORT_NO_SUB if any(k[0] == idx for k in self.od) else ABORT_NO_OBJECT
        t, _, acc = self.od[key]
        if acc != RW:
            return ABORT_READ_ONLY
        if t == STR:
            self.od[key][1] = bytes(data)
            return 0
        if len(data) != self.size(t):
            return ABORT_LENGTH
        v = struct.unpack("<" + t, bytes(data))[0]
        if key == (0x6060, 0):
            if v != 10:
                return ABORT_VALUE
            self.od[(0x6061, 0)][1] = v
        if idx in (0x1600, 0x1A00):
            comm = 0x1400 if idx == 0x1600 else 0x1800
            if not (self.od[(comm, 1)][1] & 0x80000000):
                return ABORT_STATE
            if sub == 0:
                for i in range(1, v + 1):
                    m = self.od[(idx, i)][1]
                    if (m >> 16) not in self.mappable:
                        return ABORT_NOT_MAPPABLE
            elif self.od[(idx, 0)][1] != 0:
                return ABORT_STATE
        self.od[key][1] = v
        if key == (0x1017, 0):
            self.next_hb = time.monotonic() + v / 1000.0
        return 0

    def on_sdo(self, d):
        if len(d) != 8:
            self.abort(0, 0, ABORT_BAD_CMD)
            return
        cs = d[0] >> 5
        idx, sub = struct.unpack_from("<HB", d, 1)
        if cs in (1, 2):
            m = self.check_misbehaviour(idx, sub)
            if m:
                return
        if cs == 1:  # initiate download
            e, s, n = d[0] & 2, d[0] & 1, (d[0] >> 2) & 3
            if e:
                data = d[4:8 - n] if s else d[4:8]
                key = (idx, sub)
                if not s and key in self.od and self.od[key][0] != STR:
                    data = d[4:4 + self.size(self.od[key][0])]
                code = self.write(idx, sub, data)
                if code:
                    self.abort(idx, sub, code)
                else:
                    self.sdo_send(struct.pack("<BHBI", 0x60, idx, sub, 0))
            else:
                self.transfer = {"dir": "down", "idx": idx, "sub": sub, "toggle": 0, "buf": b"",
                                 "size": struct.unpack_from("<I", d, 4)[0] if s else None}
                self.sdo_send(struct.pack("<BHBI", 0x60, idx, sub, 0))
        elif cs == 0:  # download segment
            tr = self.transfer
            if not tr or tr["dir"] != "down":
                self.abort(0, 0, ABORT_BAD_CMD)
                return
            t = (d[0] >> 4) & 1
            if t != tr["toggle"]:
                self.abort(tr["idx"], tr["sub"], ABORT_TOGGLE)
                return
            n = (d[0] >> 1) & 7
            tr["buf"] += bytes(d[1:8 - n])
            self.sdo_send([0x20 | (t << 4)] + [0] * 7)
            tr["toggle"] ^= 1
            if d[0] & 1:
                self.transfer = None
                code = self.write(tr["idx"], tr["sub"], tr["buf"])
                if code:
                    self.abort(tr["idx"], tr["sub"], code)
        elif cs == 2:  # initiate upload
            key = (idx, sub)
            if key not in self.od:
                self.abort(idx, sub, ABORT_NO_SUB if any(k[0] == idx for k in self.od) else ABORT_NO_OBJECT)
                return
            data = self.get_bytes(key)
            if len(data) <= 4:
                self.sdo_send(struct.pack("<BHB", 0x43 | ((4 - len(data)) << 2), idx, sub) + data.ljust(4, b"\0"))
            else:
                self.transfer = {"dir": "up", "idx": idx, "sub": sub, "toggle": 0, "buf": data, "pos": 0,
                                 "bad_toggle": self.args.toggle_error == idx}
                self.sdo_send(struct.pack("<BHBI", 0x41, idx, sub, len(data)))
        elif cs == 3:  # upload segment
            tr = self.transfer
            if not tr or tr["dir"] != "up":
                self.abort(0, 0, ABORT_BAD_CMD)
                return
            t = (d[0] >> 4) & 1
            if t != tr["toggle"]:
                self.abort(tr["idx"], tr["sub"], ABORT_TOGGLE)
                return
            chunk = tr["buf"][tr["pos"]:tr["pos"] + 7]
            tr["pos"] += len(chunk)
            last = tr["pos"] >= len(tr["buf"])
            sent_t = t ^ 1 if tr["bad_toggle"] else t
            self.sdo_send(bytes([(sent_t << 4) | ((7 - len(chunk)) << 1) | (1 if last else 0)]) + chunk.ljust(7, b"\0"))
            tr["toggle"] ^= 1
            if last:
                self.transfer = None
        elif cs == 4:
            self.transfer = None
        else:
            self.abort(idx, sub, ABORT_BAD_CMD)

    # ---- main loop --------------------------------------------------------------------------
    def on_nmt(self, d):
        if len(d) != 2 or d[1] not in (0, self.node):
            return
        c = d[0]
        if c == 0x01:
            self.nmt = 0x05
            if self.args.emcy_storm:
                for _ in range(self.args.emcy_storm):
                    self.send(0x80 + self.node, struct.pack("<HB5s", 0x4210, 0x09, b"\0\0\0\0\0"))
        elif c == 0x02:
            self.nmt = 0x04
        elif c == 0x80:
            self.nmt = 0x7F
        elif c in (0x81, 0x82):
            self.reset_all()
            self.bootup()

    def run(self):
        self.bootup()
        print("ready", flush=True)
        end = time.monotonic() + self.args.lifetime
        while time.monotonic() < end:
            msg = self.bus.recv(timeout=0.01)
            now = time.monotonic()
            hb = self.od[(0x1017, 0)][1]
            if hb and now >= self.next_hb:
                if self.args.heartbeat_stop is None or self.hb_sent < self.args.heartbeat_stop:
                    self.send(0x700 + self.node, [self.nmt])
                    self.hb_sent += 1
                self.next_hb = max(self.next_hb + hb / 1000.0, now)
            if msg is None or msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
                continue
            cob, d = msg.arbitration_id, bytes(msg.data)
            if cob == 0x000:
                self.on_nmt(d)
            elif cob == 0x080:
                self.on_sync()
            elif cob == 0x600 + self.node and self.nmt != 0x04:
                self.on_sdo(d)
            elif cob == (self.od[(0x1400, 1)][1] & 0x7FF) and self.nmt == 0x05:
                self.rpdo = d


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iface", default="vcan2")
    p.add_argument("--node", type=int, default=5)
    p.add_argument("--device-type", default="0x00020192")
    p.add_argument("--abort", action="append", default=[])
    p.add_argument("--silent", type=lambda s: int(s, 16))
    p.add_argument("--toggle-error", type=lambda s: int(s, 16))
    p.add_argument("--wrong-index", type=lambda s: int(s, 16))
    p.add_argument("--short-answer", type=lambda s: int(s, 16))
    p.add_argument("--heartbeat-stop", type=int)
    p.add_argument("--emcy-storm", type=int, default=0)
    p.add_argument("--reboot-after-syncs", type=int, default=0)
    p.add_argument("--fault-after-syncs", type=int, default=0)
    p.add_argument("--lifetime", type=float, default=60.0)
    args = p.parse_args()
    bus = can.interface.Bus(channel=args.iface, interface="socketcan", receive_own_messages=False)
    try:
        Drive(bus, args.node, args).run()
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
