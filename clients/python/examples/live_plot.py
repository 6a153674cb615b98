#!/usr/bin/python3
"""Live trace of the reference in use vs the measured torque of one axis (matplotlib, Debian's
python3-matplotlib). Read-only by default: it does not claim the command side, so it can watch an
axis another client drives. With --sine AMPLITUDE_NM it claims the axis and streams a sine
reference (--hz, default 1 Hz) at the cycle rate, clipped to the axis' torque limit, and prints the
cycle, the source in use and the service's rejection counts once a second.

    /usr/bin/python3 clients/python/examples/live_plot.py --axis axis0 [--instance default]
        [--window 5] [--sine 2.0 --hz 1]
"""
import argparse
import collections
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import hdtorque_client  # noqa: E402


def main():
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="EXAMPLES\n"
               "  live_plot.py --axis axis0                      watch an axis another client drives\n"
               "  live_plot.py --axis joint1 --instance arm0 --sine 2.0 --hz 1\n"
               "                                                 claim it and stream a 2 Nm, 1 Hz sine\n")
    ap.add_argument("--version", action="version",
                    version="live_plot.py %s (exchange layout %d)" % (hdtorque_client.__version__,
                                                                      hdtorque_client.LAYOUT_VERSION))
    ap.add_argument("--axis", default="axis0")
    ap.add_argument("--instance", default="default")
    ap.add_argument("--window", type=float, default=5.0, help="seconds shown")
    ap.add_argument("--sine", type=float, default=None, help="stream a sine reference of this amplitude (Nm)")
    ap.add_argument("--hz", type=float, default=1.0)
    a = ap.parse_args()

    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    try:
        c = hdtorque_client.Client.open(a.axis, a.instance)
        if a.sine is not None:
            c.claim()
    except hdtorque_client.ClientError as e:
        print("live_plot: %s" % e, file=sys.stderr)
        return 1
    n = int(a.window * 1e9 / max(c.period_ns, 1))
    t, r, y = (collections.deque(maxlen=n) for _ in range(3))
    t0 = time.monotonic()
    next_print = [t0 + 1.0]

    fig, ax = plt.subplots()
    line_r, = ax.plot([], [], label="reference in use (Nm)")
    line_y, = ax.plot([], [], label="sensor torque (Nm)")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper left")
    title = ax.set_title("")

    def update(_frame):
        # Drain the cycles published since the last frame (the plot refreshes at ~20 Hz).
        deadline = time.monotonic() + 0.04
        while time.monotonic() < deadline:
            if not c.wait_next_cycle(0.005):
                break
            s = c.read_state()
            if a.sine is not None:
                x = a.sine * math.sin(2 * math.pi * a.hz * (time.monotonic() - t0))
                c.write_reference(hdtorque_client.clip_to_limit(x, abs(a.sine), s))
                if time.monotonic() >= next_print[0]:
                    next_print[0] += 1.0
                    print("cycle %d  source %s  limit %.3f Nm  rejected %s  last %s"
                          % (s["cycle"], s["source_name"], s["torque_limit_nm"],
                             {k: v for k, v in s["rejected"].items() if v} or 0,
                             c.last_rejection() or "accepted"), flush=True)
            t.append(s["sync_time_ns"] * 1e-9)
            r.append(s["reference_nm"])
            y.append(s["sensor_torque_nm"])
        if t:
            line_r.set_data(t, r)
            line_y.set_data(t, y)
            ax.set_xlim(t[0], max(t[-1], t[0] + 1e-3))
            lo, hi = min(min(r), min(y)), max(max(r), max(y))
            ax.set_ylim(lo - 0.1 - 0.1 * abs(lo), hi + 0.1 + 0.1 * abs(hi))
            s = c.read_state()
            title.set_text("%s: source %s, cycle %d" % (a.axis, s["source_name"], s["cycle"]))
        return line_r, line_y, title

    _anim = FuncAnimation(fig, update, interval=50, blit=False, cache_frame_data=False)
    plt.show()
    c.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
