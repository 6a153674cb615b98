#!/usr/bin/python3
"""Run by tests/exchange/exchange_segment_test.cpp against a segment its RT loop serves.

    python_client_check.py CLIENT_DIR INSTANCE AXIS N
    python_client_check.py CLIENT_DIR INSTANCE AXIS refused:PID
Claims the axis and, once per published cycle, checks the state it reads (the test publishes
sensor_torque_nm = 0.5 cycle, motor_position_rad = 0.001 cycle, cycles increasing, writer_pid = us,
no rejection but torn, client_seq_seen = N - 1 at the end)
and writes command i: reference 0.01 i, feedforward -0.005 i, AFC on for even i. Exit 0 when every
check held; prints what failed otherwise. With refused:PID: exit 0 when claim() raises ClaimRefused
naming PID (which holds the claim) and write_reference() writes nothing.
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
    c.write_reference(0.01 * i, -0.5 * (0.01 * i), i % 2 == 0)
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
