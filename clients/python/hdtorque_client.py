#!/usr/bin/python3
"""Python client of hdtorqued's shared-memory torque exchange (docs/client-interface.md).

Plain Python 3.9+ (mmap, struct, os, socket, fcntl from the standard library; no outside packages).
Same API as the C++ header include/hdtorque/client.h:

    c = Client.open("axis0", "default")
    c.claim()                              # raises ClaimRefused while another client holds it
    while True:
        if not c.wait_next_cycle(0.01):
            continue
        s = c.read_state()                 # dict: cycle, sensor_torque_nm, motor_position_rad, ...
        c.write_reference(tau, 0.0, False)

Transport: open() connects to the service's control socket (HDTORQUE_SOCKET, else the first of
/run/hdtorque, $XDG_RUNTIME_DIR/hdtorque, /tmp/hdtorque-<uid> that answers; hdtorqued.sock for the
instance "default", <instance>.sock otherwise), sends "exchange open axis=NAME" and receives the
axis' sealed state file (socket.recv_fds), mapped read-only. claim() creates the command file
(os.memfd_create with MFD_ALLOW_SEALING), maps it read-write, writes its header, seals it
(F_SEAL_SHRINK | F_SEAL_GROW | F_SEAL_FUTURE_WRITE | F_SEAL_SEAL) and passes it with
"exchange claim axis=NAME" (socket.send_fds); the answer's token is carried by every command.

The byte layout is described once, in the LAYOUT table below; every struct format string and
offset is derived from it, and tests/exchange checks the derived offsets and sizes against
offsetof()/sizeof() of include/hdtorque/exchange.h.

Memory ordering: the seqlock words are read and written as single aligned 8-byte accesses (a
memoryview cast to 'Q'); the payload is copied with struct between them. Python emits no fences, so
this client relies on the x86-64 ordering of plain loads and stores (loads are not reordered with
loads, stores not with stores). On other architectures use the C++ header.
"""
import fcntl
import math
import mmap
import os
import socket
import struct
import time

__version__ = "0.1.0"  # the hdtorque package version (CMakeLists.txt project(); Ops test checks it)
MAGIC = 0x31484358_51544448
LAYOUT_VERSION = 4        # the command file this client writes (with the preview block)
STATE_LAYOUT_VERSION = 3  # the service's state file (its layout is unchanged in version 4)
READ_ATTEMPTS = 16  # seqlock attempts of read_state() before it reports failure
F_ADD_SEALS = getattr(fcntl, "F_ADD_SEALS", 1033)
F_GET_SEALS = getattr(fcntl, "F_GET_SEALS", 1034)
REQUIRED_SEALS = 0x0001 | 0x0002 | 0x0004 | 0x0010  # SEAL, SHRINK, GROW, FUTURE_WRITE
MAX_HARMONICS = 8
REJECT_NAMES = ("torn", "bad_magic", "bad_version", "non_finite", "over_limit", "not_owner", "bad_flags")
SOURCE_NAMES = ("configured", "external", "held", "fallback")
FLAG_AFC_ON = 1
FLAG_FEEDFORWARD = 2
FLAG_REFERENCE_RATE = 4  # version 4: the preview block of the same client_seq carries dr/dt

# The one description of the segment: block -> (offset, size, [(field, struct code), ...]).
# Codes: Q u64, I u32, d double, '<n><code>' an array, '<n>s' bytes. Field offsets follow from
# natural alignment of each element, exactly as the C++ compiler lays out the structs.
LAYOUT = {
    "header": (0, 64, [
        ("magic", "Q"), ("version", "I"), ("size", "I"), ("period_ns", "Q"), ("creator_pid", "I"),
        ("reserved0", "I"), ("axis_name", "32s")]),
    "command": (64, 64, [
        ("seq", "Q"), ("reserved1", "I"), ("layout_version", "I"), ("reference_nm", "d"),
        ("feedforward_nm", "d"), ("flags", "I"), ("client_pid", "I"), ("client_seq", "Q"),
        ("client_time_ns", "Q"), ("token", "Q")]),
    "state": (128, 320, [
        ("seq", "Q"), ("cycle", "Q"), ("sync_time_ns", "Q"), ("sensor_torque_nm", "d"),
        ("motor_position_rad", "d"), ("motor_speed_rad_s", "d"), ("applied_torque_nm", "d"),
        ("u_ff_nm", "d"), ("reference_nm", "d"), ("afc_amplitude_nm", "%dd" % MAX_HARMONICS),
        ("afc_harmonic", "%dI" % MAX_HARMONICS), ("afc_count", "I"), ("statusword", "I"),
        ("fault_flags", "I"), ("source", "I"), ("writer_pid", "I"), ("afc_on", "I"),
        ("rejected", "%dQ" % len(REJECT_NAMES)), ("stale_switches", "Q"), ("resume_switches", "Q"),
        ("client_seq_seen", "Q"), ("torque_limit_nm", "d")]),
    # Command files of layout version 4 only (CommandFileV4).
    "preview": (448, 64, [("seq", "Q"), ("client_seq", "Q"), ("reference_rate_nm_s", "d")]),
}
SEGMENT_SIZE = 448       # the state file (and a version-3 command file)
COMMAND_FILE_SIZE = 512  # a version-4 command file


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


_CMD_FMT, _CMD_OFF, _CMD_NAMES = _packed_format("command", "layout_version", "token")
_STATE_FMT, _STATE_OFF, _STATE_NAMES = _packed_format("state", "cycle", "torque_limit_nm")
_CMD_SEQ_WORD = FIELDS["command.seq"][0] // 8
_PREVIEW_SEQ_WORD = FIELDS["preview.seq"][0] // 8
_STATE_SEQ_WORD = FIELDS["state.seq"][0] // 8
_STATE_CYCLE_WORD = FIELDS["state.cycle"][0] // 8


def clip_to_limit(nm, own_limit_nm, state):
    """nm clipped to +-min(own_limit_nm, the axis' torque limit the service publishes in
    state["torque_limit_nm"]); the service's limit alone when own_limit_nm <= 0, own_limit_nm alone
    before the service's first publication (0). Not finite -> 0.0 (zero torque, never a limit)."""
    svc = state["torque_limit_nm"]
    lim = own_limit_nm if own_limit_nm > 0 else svc
    if 0 < svc < lim:
        lim = svc
    if not math.isfinite(nm) or not lim > 0:
        return 0.0
    return max(-lim, min(lim, nm))


class ClientError(Exception):
    """The exchange cannot be used (no service, wrong layout, permissions)."""


class ClaimRefused(ClientError):
    """Another client holds the claim (holder_pid)."""

    def __init__(self, message, holder_pid):
        super().__init__(message)
        self.holder_pid = holder_pid


def _check_name(n):
    if not (1 <= len(n) <= 31) or any(not (ch.isascii() and (ch.isalnum() or ch in "_-")) for ch in n):
        raise ClientError("names are 1..31 characters of A-Z a-z 0-9 _ -: %r" % n)


def socket_candidates(instance):
    """The control socket paths tried for an instance, in order (HDTORQUE_SOCKET alone when set)."""
    env = os.environ.get("HDTORQUE_SOCKET")
    if env:
        return [env]
    f = "hdtorqued.sock" if instance == "default" else instance + ".sock"
    out = ["/run/hdtorque/" + f]
    x = os.environ.get("XDG_RUNTIME_DIR", "")
    if x.startswith("/"):
        out.append(x + "/hdtorque/" + f)
    out.append("/tmp/hdtorque-%d/%s" % (os.getuid(), f))
    return out


def _request(path, line, send_fd=None):
    """(status line, received fd or None) of one request on a new connection; OSError on connect."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.settimeout(5.0)
        s.connect(path)
        data = (line + "\n").encode()
        if send_fd is None:
            s.sendall(data)
        else:
            socket.send_fds(s, [data], [send_fd])
        chunks, fds = [], []
        while True:
            msg, got, _, _ = socket.recv_fds(s, 4096, 4)
            fds.extend(got)
            if not msg:
                break
            chunks.append(msg)
    finally:
        s.close()
    for f in fds[1:]:
        os.close(f)
    lines = b"".join(chunks).decode("ascii", "replace").strip("\n").split("\n")
    return lines[-1] if lines and lines[-1] else "ERR no answer from " + path, (fds[0] if fds else None)


class Client:
    def __init__(self, mm, socket_path, axis, instance):
        self._mm = mm
        self._q = memoryview(mm).cast("Q")
        self._cmd = None
        self._cq = None
        self.socket_path = socket_path
        self.axis = axis
        self.instance = instance
        self.pid = os.getpid()
        self._seq = 0
        self.token = 0
        self._rejected_at_write = None
        self._last_cycle = self._q[_STATE_CYCLE_WORD]
        self.poll_interval = 50e-6

    @classmethod
    def open(cls, axis_name, instance="default", socket_path=None):
        _check_name(instance)
        _check_name(axis_name)
        tried = []
        for path in ([socket_path] if socket_path else socket_candidates(instance)):
            try:
                status, fd = _request(path, "exchange open axis=" + axis_name)
            except OSError as e:
                tried.append("%s: %s" % (path, e.strerror or e))
                continue
            if not status.startswith("OK") or fd is None:
                if fd is not None:
                    os.close(fd)
                raise ClientError("%s: exchange open axis=%s: %s" % (path, axis_name, status))
            try:
                mm = mmap.mmap(fd, SEGMENT_SIZE, mmap.MAP_SHARED, mmap.PROT_READ)
            finally:
                os.close(fd)
            h = cls._header(mm)
            why = None
            if h["magic"] != MAGIC:
                why = "wrong magic (not an hdtorque exchange file, or not yet initialised)"
            elif h["version"] != STATE_LAYOUT_VERSION:
                why = "layout version %d differs from this client's %d" % (h["version"], STATE_LAYOUT_VERSION)
            elif h["size"] != SEGMENT_SIZE:
                why = "size field differs from this client's layout"
            elif h["axis_name"].split(b"\0", 1)[0].decode("ascii", "replace") != axis_name:
                why = "axis name in the header differs"
            if why:
                mm.close()
                raise ClientError("state file of %s: %s" % (axis_name, why))
            return cls(mm, path, axis_name, instance)
        raise ClientError("no control socket answers (is hdtorqued running with instance %r? set HDTORQUE_SOCKET "
                          "to its control_socket.path): %s" % (instance, "; ".join(tried)))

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

    def claim(self):
        """Takes the claim with a new sealed command file; raises ClaimRefused while another holds it."""
        if self._cmd is not None:
            return True
        fd = os.memfd_create("hdtorque.%s.%s.command" % (self.instance, self.axis),
                             os.MFD_CLOEXEC | os.MFD_ALLOW_SEALING)
        try:
            os.ftruncate(fd, COMMAND_FILE_SIZE)
            cmd = mmap.mmap(fd, COMMAND_FILE_SIZE, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
            h = self.header()
            _, _, fields = LAYOUT["header"]
            fmt = "<" + "".join(c for _, c in fields[1:])
            struct.pack_into(fmt, cmd, 8, LAYOUT_VERSION, COMMAND_FILE_SIZE, h["period_ns"], self.pid, 0,
                             self.axis.encode("ascii"))
            struct.pack_into("<Q", cmd, 0, MAGIC)  # magic last (x86-64: stores in order)
            fcntl.fcntl(fd, F_ADD_SEALS, REQUIRED_SEALS)
            status, rfd = _request(self.socket_path, "exchange claim axis=" + self.axis, fd)
        finally:
            os.close(fd)
        if rfd is not None:
            os.close(rfd)
        if not status.startswith("OK") or "token=" not in status:
            cmd.close()
            holder = 0
            if "claimed by pid " in status:
                holder = int(status.split("claimed by pid ", 1)[1].split()[0])
            raise ClaimRefused(status, holder)
        self.token = int(status.split("token=", 1)[1][:16], 16)
        self._cmd = cmd
        self._cq = memoryview(cmd).cast("Q")
        self._seq = 0
        return True

    def release(self):
        if self._cmd is None:
            return
        try:
            _request(self.socket_path, "exchange release axis=%s token=%016x" % (self.axis, self.token))
        except OSError:
            pass
        self._cq.release()
        self._cmd.close()
        self._cmd = self._cq = None
        self.token = 0

    def holds_claim(self):
        return self._cmd is not None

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

    def try_read_state(self):
        """A whole copy of the newest state block as a dict, or None after READ_ATTEMPTS attempts that
        all met a publication in progress (no sleep, no unbounded spin)."""
        vals = None
        for _ in range(READ_ATTEMPTS):
            s0 = self._q[_STATE_SEQ_WORD]
            if not s0 & 1:
                v = struct.unpack_from(_STATE_FMT, self._mm, _STATE_OFF)
                if self._q[_STATE_SEQ_WORD] == s0:
                    vals = v
                    break
        if vals is None:
            return None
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

    def read_state(self):
        """try_read_state() that raises ClientError when no whole copy was obtained."""
        s = self.try_read_state()
        if s is None:
            raise ClientError("state block in mid-write for %d attempts (RT writer preempted, or the service gone)"
                              % READ_ATTEMPTS)
        return s

    def write_reference(self, nm, ff_nm=0.0, afc_on=False, rate_nm_s=None):
        """Streams one command; False when no claim is held (nothing written). Commands beyond the
        service's torque limit (state "torque_limit_nm") or not finite are rejected there:
        last_rejection() tells whether this one was. rate_nm_s: the reference's slope dr/dt, with
        which the service's IMC follows r + (dr/dt) n T (the reference preview, n its reference
        delay in cycles); None: no slope."""
        if self._cmd is None:
            return False
        seen = self._last_cycle  # a write does not count as having seen a cycle
        before = self.try_read_state()
        self._last_cycle = seen
        self._rejected_at_write = None if before is None else before["rejected"]
        flags = FLAG_FEEDFORWARD | (FLAG_AFC_ON if afc_on else 0) | (FLAG_REFERENCE_RATE if rate_nm_s is not None else 0)
        values = {"layout_version": LAYOUT_VERSION, "reference_nm": float(nm), "feedforward_nm": float(ff_nm),
                  "flags": flags, "client_pid": self.pid, "client_seq": self._seq,
                  "client_time_ns": time.clock_gettime_ns(time.CLOCK_MONOTONIC), "token": self.token}
        # The preview block first (its client_seq ties it to this command), then the command.
        podd = self._cq[_PREVIEW_SEQ_WORD] | 1
        self._cq[_PREVIEW_SEQ_WORD] = podd
        struct.pack_into("<Qd", self._cmd, FIELDS["preview.client_seq"][0], self._seq,
                         float(rate_nm_s) if rate_nm_s is not None else 0.0)
        self._cq[_PREVIEW_SEQ_WORD] = podd + 1
        self._seq += 1
        odd = self._cq[_CMD_SEQ_WORD] | 1
        self._cq[_CMD_SEQ_WORD] = odd
        struct.pack_into(_CMD_FMT, self._cmd, _CMD_OFF, *[values[n] for n in _CMD_NAMES])
        self._cq[_CMD_SEQ_WORD] = odd + 1
        return True

    def last_rejection(self):
        """The reason ("over_limit", "non_finite", ...) the service rejected the last command written
        (once it has read it, one cycle after the write), or None when it was not rejected, not yet
        read, or the state could not be read."""
        before = self._rejected_at_write
        s = self.try_read_state() if before is not None else None
        if s is None:
            return None
        for name in REJECT_NAMES:
            if s["rejected"][name] > before[name]:
                return name
        return None

    def close(self):
        if self._mm is None:
            return
        self.release()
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
