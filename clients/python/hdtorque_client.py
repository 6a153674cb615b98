#!/usr/bin/python3
"""Python client of hdtorqued's shared-memory torque exchange (docs/client-interface.md).

Plain Python 3 (mmap, struct, os, ctypes from the standard library; no outside packages). Same API
as the C++ header clients/cpp/hdtorque_client.h:

    c = Client.open("axis0", "default")
    c.claim()                              # raises ClaimRefused when a live process holds it
    while True:
        if not c.wait_next_cycle(0.01):
            continue
        s = c.read_state()                 # dict: cycle, sensor_torque_nm, motor_position_rad, ...
        c.write_reference(tau, 0.0, False)

The byte layout is described once, in the LAYOUT table below; every struct format string and
offset is derived from it, and tests/exchange checks the derived offsets and sizes against
offsetof()/sizeof() of daemon/exchange/exchange_layout.h.

Memory ordering: the seqlock words are read and written as single aligned 8-byte accesses (a
memoryview cast to 'Q'); the payload is copied with struct between them. Python emits no fences, so
this client relies on the x86-64 ordering of plain loads and stores (loads are not reordered with
loads, stores not with stores). On other architectures use the C++ header.
Claim: owner_pid is taken with a compare-and-swap through libatomic (ctypes); without libatomic the
claim is written and read back after a millisecond (two clients starting in the same millisecond
could then both believe they hold it; the daemon accepts only one pid).
"""
import ctypes
import ctypes.util
import errno
import mmap
import os
import struct
import time

MAGIC = 0x31484358_51544448
LAYOUT_VERSION = 1
MAX_HARMONICS = 8
REJECT_NAMES = ("torn", "bad_magic", "bad_version", "non_finite", "over_limit", "not_owner", "bad_flags")
SOURCE_NAMES = ("configured", "external", "held", "fallback")
FLAG_AFC_ON = 1
FLAG_FEEDFORWARD = 2

# The one description of the segment: block -> (offset, size, [(field, struct code), ...]).
# Codes: Q u64, I u32, d double, '<n><code>' an array, '<n>s' bytes. Field offsets follow from
# natural alignment of each element, exactly as the C++ compiler lays out the structs.
LAYOUT = {
    "header": (0, 64, [
        ("magic", "Q"), ("version", "I"), ("size", "I"), ("period_ns", "Q"), ("creator_pid", "I"),
        ("reserved0", "I"), ("axis_name", "32s")]),
    "command": (64, 64, [
        ("seq", "Q"), ("owner_pid", "I"), ("layout_version", "I"), ("reference_nm", "d"),
        ("feedforward_nm", "d"), ("flags", "I"), ("client_pid", "I"), ("client_seq", "Q"),
        ("client_time_ns", "Q")]),
    "state": (128, 320, [
        ("seq", "Q"), ("cycle", "Q"), ("sync_time_ns", "Q"), ("sensor_torque_nm", "d"),
        ("motor_position_rad", "d"), ("motor_speed_rad_s", "d"), ("applied_torque_nm", "d"),
        ("u_ff_nm", "d"), ("reference_nm", "d"), ("afc_amplitude_nm", "%dd" % MAX_HARMONICS),
        ("afc_harmonic", "%dI" % MAX_HARMONICS), ("afc_count", "I"), ("statusword", "I"),
        ("fault_flags", "I"), ("source", "I"), ("writer_pid", "I"), ("afc_on", "I"),
        ("rejected", "%dQ" % len(REJECT_NAMES)), ("stale_switches", "Q"), ("resume_switches", "Q"),
        ("client_seq_seen", "Q")]),
}
SEGMENT_SIZE = 448


def _split(code):
    n = code[:-1]
    return (int(n) if n else 1), code[-1]


def field_table():
    """{"block.field": (absolute offset, size, count, code)} derived from LAYOUT."""
    out = {}
    for block, (base, size, fields) in LAYOUT.items():
        off = 0
        for name, code in fields:
            n, c = _split(code)
            elem = 1 if c == "s" else struct.calcsize(c)
            align = 1 if c == "s" else elem
            off = (off + align - 1) // align * align
            nbytes = n * elem
            out[block + "." + name] = (base + off, nbytes, n, code)
            off += nbytes
        assert off <= size, block
    return out


FIELDS = field_table()


def _packed_format(block, first, last):
    """'<'-format of the contiguous fields first..last of a block, and its absolute offset."""
    _, _, fields = LAYOUT[block]
    names = [f for f, _ in fields]
    sel = fields[names.index(first):names.index(last) + 1]
    fmt, pos = "<", None
    start = FIELDS[block + "." + first][0]
    pos = start
    for name, code in sel:
        off = FIELDS[block + "." + name][0]
        if off > pos:
            fmt += "%dx" % (off - pos)
        fmt += code
        pos = off + FIELDS[block + "." + name][1]
    return fmt, start, [f for f, _ in sel]


_CMD_FMT, _CMD_OFF, _CMD_NAMES = _packed_format("command", "layout_version", "client_time_ns")
_STATE_FMT, _STATE_OFF, _STATE_NAMES = _packed_format("state", "cycle", "client_seq_seen")
_CMD_SEQ_WORD = FIELDS["command.seq"][0] // 8
_STATE_SEQ_WORD = FIELDS["state.seq"][0] // 8
_STATE_CYCLE_WORD = FIELDS["state.cycle"][0] // 8
_OWNER_OFF = FIELDS["command.owner_pid"][0]


class ClientError(Exception):
    """The segment cannot be used (missing, wrong layout, permissions)."""


class ClaimRefused(ClientError):
    """Another live process holds the command side (holder_pid)."""

    def __init__(self, message, holder_pid):
        super().__init__(message)
        self.holder_pid = holder_pid


def segment_path(instance, axis):
    for n in (instance, axis):
        if not (1 <= len(n) <= 31) or any(not (ch.isascii() and (ch.isalnum() or ch in "_-")) for ch in n):
            raise ClientError("names are 1..31 characters of A-Z a-z 0-9 _ -: %r" % n)
    return "/dev/shm/hdtorque.%s.%s" % (instance, axis)


def _alive(pid):
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def _libatomic():
    name = ctypes.util.find_library("atomic") or "libatomic.so.1"
    try:
        lib = ctypes.CDLL(name)
        f = lib.__atomic_compare_exchange_4
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_int, ctypes.c_int]
    f.restype = ctypes.c_bool
    return f


class Client:
    def __init__(self, mm, path, axis):
        self._mm = mm
        self._q = memoryview(mm).cast("Q")
        self.path = path
        self.axis = axis
        self.pid = os.getpid()
        self._seq = 0
        self._claimed = False
        self._last_cycle = self._q[_STATE_CYCLE_WORD]
        self.poll_interval = 50e-6
        self._cas = _libatomic()
        self._anchor = ctypes.c_char.from_buffer(mm) if self._cas else None

    @classmethod
    def open(cls, axis_name, instance="default"):
        path = segment_path(instance, axis_name)
        try:
            fd = os.open(path, os.O_RDWR)
        except OSError as e:
            hint = {errno.ENOENT: " (is hdtorqued serving this axis?)",
                    errno.EACCES: " (join the segment's group)"}.get(e.errno, "")
            raise ClientError("open(%s): %s%s" % (path, e.strerror, hint)) from None
        try:
            if os.fstat(fd).st_size < SEGMENT_SIZE:
                raise ClientError("%s is smaller than the layout (%d bytes)" % (path, SEGMENT_SIZE))
            mm = mmap.mmap(fd, SEGMENT_SIZE, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
        finally:
            os.close(fd)
        h = cls._header(mm)
        why = None
        if h["magic"] != MAGIC:
            why = "wrong magic (not an hdtorque exchange segment, or not yet initialised)"
        elif h["version"] != LAYOUT_VERSION:
            why = "layout version %d differs from this client's %d" % (h["version"], LAYOUT_VERSION)
        elif h["size"] != SEGMENT_SIZE:
            why = "segment size field differs from this client's layout"
        elif h["axis_name"].split(b"\0", 1)[0].decode("ascii", "replace") != axis_name:
            why = "axis name in the header differs"
        if why:
            mm.close()
            raise ClientError("%s: %s" % (path, why))
        return cls(mm, path, axis_name)

    @staticmethod
    def _header(mm):
        _, _, fields = LAYOUT["header"]
        fmt = "<" + "".join(c for _, c in fields)  # the header has no padding (checked by the test)
        return dict(zip([f for f, _ in fields], struct.unpack_from(fmt, mm, 0)))

    def header(self):
        return self._header(self._mm)

    @property
    def period_ns(self):
        return self.header()["period_ns"]

    def _owner(self):
        return struct.unpack_from("<I", self._mm, _OWNER_OFF)[0]

    def _cas_owner(self, expected, desired):
        if self._cas is None:
            struct.pack_into("<I", self._mm, _OWNER_OFF, desired)
            time.sleep(0.001)
            return self._owner() == desired
        exp = ctypes.c_uint32(expected)
        addr = ctypes.addressof(self._anchor) + _OWNER_OFF
        return bool(self._cas(addr, ctypes.addressof(exp), desired, 5, 5))  # seq_cst

    def claim(self):
        """Takes the command side (free, or its holder is gone); raises ClaimRefused otherwise."""
        for _ in range(8):
            cur = self._owner()
            if cur == self.pid:
                self._claimed = True
                return True
            if cur != 0 and _alive(cur):
                raise ClaimRefused("command side held by live pid %d" % cur, cur)
            self._cas_owner(cur, self.pid)
        raise ClaimRefused("claim contended, holder now pid %d" % self._owner(), self._owner())

    def release(self):
        if self._claimed and self._owner() == self.pid:
            self._cas_owner(self.pid, 0)
        self._claimed = False

    def holds_claim(self):
        return self._claimed and self._owner() == self.pid

    def wait_next_cycle(self, timeout):
        """True when a cycle newer than the last one seen (here or by read_state) was published within
        timeout seconds."""
        deadline = time.monotonic() + timeout
        while True:
            c = self._q[_STATE_CYCLE_WORD]
            if c != self._last_cycle:
                self._last_cycle = c
                return True
            now = time.monotonic()
            if now >= deadline:
                return False
            time.sleep(min(self.poll_interval, deadline - now))

    def read_state(self):
        """A whole copy of the newest state block as a dict (retries while a publication is in progress)."""
        t0 = time.monotonic()
        while True:
            s0 = self._q[_STATE_SEQ_WORD]
            if not s0 & 1:
                vals = struct.unpack_from(_STATE_FMT, self._mm, _STATE_OFF)
                if self._q[_STATE_SEQ_WORD] == s0:
                    break
            if time.monotonic() - t0 > 0.01:
                raise ClientError("state block stays in mid-write (daemon gone?)")
        out, i = {}, 0
        for name in _STATE_NAMES:
            n, _ = _split(FIELDS["state." + name][3])
            out[name] = vals[i] if n == 1 else list(vals[i:i + n])
            i += n
        # A state newer than the cycle wait_next_cycle() saw counts as seen (no second wake-up for it).
        self._last_cycle = max(self._last_cycle, out["cycle"])
        out["rejected"] = dict(zip(REJECT_NAMES, out["rejected"]))
        out["source_name"] = SOURCE_NAMES[out["source"]] if out["source"] < len(SOURCE_NAMES) else "unknown"
        return out

    def write_reference(self, nm, ff_nm=0.0, afc_on=False):
        """Streams one command; False when the claim is not ours (nothing written)."""
        if not self.holds_claim():
            return False
        flags = FLAG_FEEDFORWARD | (FLAG_AFC_ON if afc_on else 0)
        values = {"layout_version": LAYOUT_VERSION, "reference_nm": float(nm), "feedforward_nm": float(ff_nm),
                  "flags": flags, "client_pid": self.pid, "client_seq": self._seq,
                  "client_time_ns": time.clock_gettime_ns(time.CLOCK_MONOTONIC)}
        self._seq += 1
        odd = self._q[_CMD_SEQ_WORD] | 1
        self._q[_CMD_SEQ_WORD] = odd
        struct.pack_into(_CMD_FMT, self._mm, _CMD_OFF, *[values[n] for n in _CMD_NAMES])
        self._q[_CMD_SEQ_WORD] = odd + 1
        return True

    def close(self):
        if self._mm is None:
            return
        self.release()
        self._anchor = None
        self._q.release()
        self._mm.close()
        self._mm = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


if __name__ == "__main__":
    import json
    import sys
    if len(sys.argv) > 1 and sys.argv[1] == "--layout":
        print(json.dumps({k: [v[0], v[1]] for k, v in FIELDS.items()}, indent=1, sort_keys=True))
    else:
        print("usage: hdtorque_client.py --layout   (prints the derived field offsets and sizes)")
