#!/usr/bin/python3
"""Run by tests/exchange/exchange_segment_test.cpp against a segment its RT loop serves.

    python_client_check.py CLIENT_DIR INSTANCE AXIS N
    python_client_check.py CLIENT_DIR INSTANCE AXIS refused:PID
Claims the axis and, once per published cycle, checks the state it reads (the test publishes
sensor_torque_nm = 0.5 cycle, motor_position_rad = 0.001 cycle, cycles increasing, writer_pid = us,
no rejection but torn, client_seq_seen = N - 1 at the end)
and writes command i: reference 0.01 i, feedforward -0.005 i, AFC on for even i, the slope 0.1 i
Nm/s for i divisible by 3. Exit 0 when every
check held; prints what failed otherwise. With refused:PID: exit 0 when claim() raises ClaimRefused
naming PID (which holds the claim) and write_reference() writes nothing.

    python_client_check.py CLIENT_DIR INSTANCE AXIS rejection:LIMIT
Claims the axis, writes 5 x LIMIT: exit 0 when last_rejection() reports "over_limit" within 1 s,
the state's torque_limit_nm is LIMIT, clip_to_limit() clips to it, and the clipped command that
follows is not reported as rejected.
"""
import sys

sys.path.insert(0, sys.argv[1])
import hdtorque_client  # noqa: E402

instance, axis = sys.argv[2], sys.argv[3]
c = hdtorque_client.Client.open(axis, instance)
if sys.argv[4].startswith("refused:"):
    # Another process holds the claim: claim() must refuse naming it, write_reference must not write.
    holder = int(sys.argv[4].split(":")[1])
    try:
        c.claim()
        print("python client check: claim taken from live pid %d" % holder)
        sys.exit(1)
    except hdtorque_client.ClaimRefused as e:
        ok = e.holder_pid == holder and str(holder) in str(e) and not c.write_reference(1.0)
        print("python client: refused: %s" % e)
        sys.exit(0 if ok else 1)
if sys.argv[4].startswith("rejection:"):
    import time
    limit = float(sys.argv[4].split(":")[1])
    c.claim()
    bad = []

    def settle(want):  # last_rejection() until it equals want or 1 s passed
        end = time.monotonic() + 1.0
        got = c.last_rejection()
        while got != want and time.monotonic() < end:
            c.wait_next_cycle(0.1)
            got = c.last_rejection()
        return got

    if not c.wait_next_cycle(1.0):
        bad.append("no cycle")
    c.write_reference(5 * limit)
    got = settle("over_limit")
    if got != "over_limit":
        bad.append("command of %g Nm: last_rejection() %r, not 'over_limit'" % (5 * limit, got))
    s = c.read_state()
    if s["torque_limit_nm"] != limit:
        bad.append("torque_limit_nm %r, not %r" % (s["torque_limit_nm"], limit))
    r = hdtorque_client.clip_to_limit(5 * limit, 0.0, s)
    if r != limit:
        bad.append("clip_to_limit(%g) = %r" % (5 * limit, r))
    c.write_reference(r)
    for _ in range(20):  # give the RT side time to read it
        c.wait_next_cycle(0.1)
    got = c.last_rejection()
    if got is not None:
        bad.append("clipped command reported as rejected: %r" % got)
    for b in bad:
        print("python client check: " + b)
    sys.exit(1 if bad else 0)
n = int(sys.argv[4])
bad = []
c.claim()
if c.header()["period_ns"] != 1_000_000:
    bad.append("period_ns %d" % c.header()["period_ns"])
last_cycle = -1
for i in range(n):
    if not c.wait_next_cycle(1.0):
        bad.append("no cycle within 1 s at command %d" % i)
        break
    s = c.read_state()
    if s["cycle"] <= last_cycle:
        bad.append("cycle went from %d to %d (wait_next_cycle saw %d)" % (last_cycle, s["cycle"], c._last_cycle))
    last_cycle = s["cycle"]
    if s["sensor_torque_nm"] != 0.5 * s["cycle"] or abs(s["motor_position_rad"] - 0.001 * s["cycle"]) > 1e-12:
        bad.append("torn or wrong state at cycle %d: %r" % (s["cycle"], s))
    if i > 0 and s["writer_pid"] != c.pid:
        bad.append("writer_pid %d, expected %d" % (s["writer_pid"], c.pid))
    # torn: a cycle that met this (slow) writer mid-write twice; the write is taken the next cycle.
    if any(v for k, v in s["rejected"].items() if k != "torn"):
        bad.append("rejections %r" % s["rejected"])
    # Every third command with the reference's slope 0.1 i Nm/s (layout version 4, the preview block).
    c.write_reference(0.01 * i, -0.5 * (0.01 * i), i % 2 == 0, rate_nm_s=0.1 * i if i % 3 == 0 else None)
# Keep the claim until the last command has been read (a released claim withdraws the command).
for _ in range(3):
    c.wait_next_cycle(1.0)
if c.read_state()["client_seq_seen"] != n - 1:
    bad.append("last command seen by the RT side: %d" % c.read_state()["client_seq_seen"])
c.close()
for b in bad[:10]:
    print("python client check: " + b)
print("python client: %d commands, %d problems" % (n, len(bad)))
sys.exit(1 if bad else 0)
