#!/usr/bin/python3
"""plot_arm.py: summary table and per-joint plots of a tools/arm-demo.sh run.

    plot_arm.py --dir OUT [--buses 3] [--compare DIR] [--harmonics 2,4] [--resonance-hz F] [--band 0.1]
                [--settle-cycles 300]

Reads what the run left in OUT: status0-armK.json / status-armK.json (hdtorquectl --instance armK
status --json at the start and the end of the client's run), syncs0-vcanK / syncs-vcanK (SYNC frames
on bus K counted right after each, from the candump sync-vcanK.log), cpu0-armK / cpu1-armK ("PID TICKS":
utime + stime from /proc/PID/stat before and after the client's run), t0 / t1 (wall clock), clk_tck,
and armK.jointN.csv (hdtorque-arm-client: cycle, seq, reference_nm, in_use_nm, source, measured_nm,
latency_cycles, motor_position_rad, motor_speed_rad_s, afc_on, fault_flags) and status-run-armK.json
(the status taken last while the client was streaming). Prints per bus: cycles completed vs SYNCs sent over the client's run, missed TPDOs
(whole run), client-to-drive latency median / max in cycles, CPU seconds and share of one core per
instance; writes
OUT/summary.json and OUT/armK.jointN.png (reference written, reference in use, measured torque;
e = y - r with its ripple per harmonic and the motor speed; latency, over the cycle).

Per joint (e = measured_nm - in_use_nm, both of the same state block), over the rows where the axis
follows the client (source external or held, no fault flag; their share is printed as "follow";
before it, the axis is on its safe reference until resume_cycles fresh commands in a row, with the
AFC as safe_afc_on says): the AFC's kind and state in status-run-armK.json; y - r rms over all
those rows ("rms all") and, like every figure after it, over those from --settle-cycles cycles
after the axis first followed the client (the ramp from the safe reference to the client's,
ramp_ms, and the AFC's start from zero); the share of rows with the AFC on (State::afc_on) and of rows with a fault
flag; rms of e over the run; rms of e in the crossing windows of harmonic h, the rows where
h |omega_m| / 2 pi lies within --band (relative, default 10 %) of the plant's first resonance
(--resonance-hz, default 32.56 Hz = 204.6 rad/s, the nominal plant); the worst 1000-cycle rms; the
median ripple of each harmonic per half motor revolution, computed by tools/plot_demo.py's
windows() on each stretch of one direction of rotation. --compare DIR: a run of the same demo with
the AFC off (tools/arm-demo.sh --afc-off): its per-joint figures are printed beside these, with the
ratio, and stored under "compare" in summary.json.
"""
import argparse
import glob
import json
import os
import statistics
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_demo import windows  # noqa: E402  the single-axis demo's ripple metric, half revolutions

TWO_PI = 2.0 * np.pi


def read(path, default=None):
    try:
        with open(path) as f:
            return f.read().strip()
    except OSError:
        return default


def direction_runs(omega, min_len=50):
    """(start, stop, sign) of the stretches of one direction of rotation at least min_len rows long."""
    sign = np.where(omega >= 0.0, 1, -1)
    runs, i = [], 0
    while i < len(sign):
        j = i
        while j < len(sign) and sign[j] == sign[i]:
            j += 1
        if j - i >= min_len:
            runs.append((i, j, int(sign[i])))
        i = j
    return runs


def ripple_windows(theta, omega, e, cycle, h):
    """(cycle at the window's centre, amplitude of harmonic h) per half motor revolution.

    The client does not see every cycle (it polls): a window is kept only when no gap between its
    samples (and its edges) exceeds a quarter period of the harmonic, so that the fit is well posed.
    """
    out = []
    max_gap = TWO_PI / h / 4.0
    for i, j, sg in direction_runs(omega):
        th = sg * theta[i:j]
        # within one direction the angle is monotonic but for sensor jitter: keep it so for the interp
        th = np.maximum.accumulate(th)
        for centre, amp in windows(th, e[i:j], h, th[0]):
            lo = th[0] + (centre - 0.25) * TWO_PI
            hi = lo + 0.5 * TWO_PI
            inside = th[(th >= lo) & (th < hi)]
            if inside.size == 0 or np.max(np.diff(np.r_[lo, inside, hi])) > max_gap:
                continue
            out.append((float(np.interp(th[0] + centre * TWO_PI, th, cycle[i:j])), amp))
    return np.array(out).reshape(-1, 2)


def rms(v):
    return float(np.sqrt(np.mean(np.square(v)))) if len(v) else None


def joint_metrics(data, harmonics, resonance_hz, band, window=1000, settle=300):
    """Per-joint figures of one arm_client CSV (structured array), over the rows where the axis
    follows the client (source external or held, no fault flag)."""
    names = data.dtype.names
    rows = len(data)
    follow = np.ones(rows, bool)
    if "source" in names:
        follow &= (data["source"] == 1) | (data["source"] == 2)
    if "fault_flags" in names:
        follow &= data["fault_flags"] == 0
    data = data[follow]
    e_all = data["measured_nm"] - data["in_use_nm"]
    if len(data):
        data = data[data["cycle"] >= data["cycle"][0] + settle]
    e = data["measured_nm"] - data["in_use_nm"]
    m = {"rows": int(rows), "following_share": float(np.mean(follow)) if rows else None,
         "settle_cycles": settle, "e_rms_all_nm": rms(e_all), "e_rms_nm": rms(e), "afc_on_share": None, "crossing": {}, "ripple_median_nm": {},
         "worst_window_rms_nm": None}
    if "afc_on" in names:
        m["afc_on_share"] = float(np.mean(data["afc_on"] > 0))
    if "fault_flags" in names:
        m["fault_rows"] = int(np.count_nonzero(data["fault_flags"]))
    if len(e) >= window:
        c = np.cumsum(np.r_[0.0, np.square(e)])
        m["worst_window_rms_nm"] = float(np.sqrt(np.max(c[window:] - c[:-window]) / window))
    if "motor_speed_rad_s" not in names:
        return m
    omega, theta = data["motor_speed_rad_s"], data["motor_position_rad"]
    for h in harmonics:
        f = h * np.abs(omega) / TWO_PI
        sel = np.abs(f - resonance_hz) <= band * resonance_hz
        m["crossing"][str(h)] = {"rows": int(sel.sum()), "e_rms_nm": rms(e[sel])}
        w = ripple_windows(theta, omega, e, data["cycle"].astype(float), h)
        m["ripple_median_nm"][str(h)] = float(np.median(w[:, 1])) if len(w) else None
    m["speed_rps_max"] = float(np.max(np.abs(omega)) / TWO_PI)
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True)
    ap.add_argument("--buses", type=int, default=3)
    ap.add_argument("--compare", help="a run with the AFC off (tools/arm-demo.sh --afc-off)")
    ap.add_argument("--harmonics", default="2,4")
    ap.add_argument("--resonance-hz", type=float, default=204.6 / TWO_PI)
    ap.add_argument("--band", type=float, default=0.1)
    ap.add_argument("--settle-cycles", type=int, default=300)
    a = ap.parse_args()
    harmonics = [int(h) for h in a.harmonics.split(",") if h]
    d = a.dir
    clk = float(read(os.path.join(d, "clk_tck"), "100"))
    t0, t1 = read(os.path.join(d, "t0")), read(os.path.join(d, "t1"))
    wall = float(t1) - float(t0) if t0 and t1 else float("nan")
    rows, summary, ok = [], {"wall_s": wall, "buses": [], "joints": [], "resonance_hz": a.resonance_hz,
                             "band": a.band}, True
    for k in range(a.buses):
        inst = f"arm{k}"
        st = read(os.path.join(d, f"status-{inst}.json"))
        cycles = missed = None
        if st:
            try:
                j = json.loads(st)
                cycles, missed = j["cycle"]["cycles"], j["cycle"]["missed_tpdos"]
            except (ValueError, KeyError) as e:
                print(f"plot_arm: {inst}: status JSON not understood: {e}", file=sys.stderr)
                ok = False
        else:
            print(f"plot_arm: {inst}: no status-{inst}.json", file=sys.stderr)
            ok = False
        # Over the client's run: the daemon's cycle counter and the SYNCs on the bus, each read at
        # its start and end (before it, the loop also counts start-up cycles without a SYNC).
        def count(name):
            v = read(os.path.join(d, name))
            return int(v) if v and v.isdigit() else None
        s0, s1 = count(f"syncs0-vcan{k}"), count(f"syncs-vcan{k}")
        syncs = s1 - s0 if s0 is not None and s1 is not None else None
        st0 = read(os.path.join(d, f"status0-{inst}.json"))
        if cycles is not None and st0:
            try:
                cycles -= json.loads(st0)["cycle"]["cycles"]
            except (ValueError, KeyError):
                cycles = None
        cpu = None
        c0, c1 = read(os.path.join(d, f"cpu0-{inst}")), read(os.path.join(d, f"cpu1-{inst}"))
        if c0 and c1:
            cpu = (float(c1.split()[1]) - float(c0.split()[1])) / clk
        run_axes = {}
        sr = read(os.path.join(d, f"status-run-{inst}.json"))
        if sr:
            try:
                run_axes = {ax["name"]: ax.get("afc", {}) for ax in json.loads(sr).get("axes", [])}
            except (ValueError, KeyError, TypeError) as e:
                print(f"plot_arm: {inst}: status-run-{inst}.json not understood: {e}", file=sys.stderr)
        lat = []
        for csv in sorted(glob.glob(os.path.join(d, f"{inst}.*.csv"))):
            data = np.genfromtxt(csv, delimiter=",", names=True)
            if data.size == 0:
                continue
            data = np.atleast_1d(data)
            taken = data["latency_cycles"][data["latency_cycles"] >= 0]
            lat.extend(taken.tolist())
            jm = joint_metrics(data, harmonics, a.resonance_hz, a.band, settle=a.settle_cycles)
            jm["joint"] = os.path.basename(csv)[:-4]
            afc = run_axes.get(jm["joint"].split(".", 1)[1])
            jm["status_afc"] = f"{afc.get('kind', '?')}/{afc.get('state', '?')}" if afc else None
            summary["joints"].append(jm)
            plot(csv, data, harmonics, a.resonance_hz)
        b = {"instance": inst, "bus": f"vcan{k}", "cycles": cycles, "syncs": syncs, "missed_tpdos": missed,
             "cpu_s": cpu, "cpu_share": cpu / wall if cpu is not None and wall == wall and wall > 0 else None,
             "latency_median_cycles": statistics.median(lat) if lat else None,
             "latency_max_cycles": max(lat) if lat else None, "latency_samples": len(lat)}
        summary["buses"].append(b)
        rows.append(b)
    base = {}
    if a.compare:
        try:
            with open(os.path.join(a.compare, "summary.json")) as f:
                base = {j["joint"]: j for j in json.load(f).get("joints", [])}
        except (OSError, ValueError) as e:
            print(f"plot_arm: --compare {a.compare}: {e}", file=sys.stderr)
            ok = False
        summary["compare"] = {"dir": os.path.abspath(a.compare), "joints": base}
    with open(os.path.join(d, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)

    def fmt(v, spec="{}"):
        return "-" if v is None else spec.format(v)
    print(f"arm demo (external reference), client run {wall:.1f} s wall clock:")
    print(f"{'bus':6} {'instance':8} {'cycles':>8} {'SYNCs':>8} {'missed TPDOs':>12} {'latency med/max':>16} "
          f"{'CPU s':>7} {'CPU %':>6}")
    for b in rows:
        lat = (f"{fmt(b['latency_median_cycles'], '{:g}')}/{fmt(b['latency_max_cycles'], '{:g}')}"
               if b["latency_samples"] else "-")
        share = fmt(None if b["cpu_share"] is None else 100 * b["cpu_share"], "{:.1f}")
        print(f"{b['bus']:6} {b['instance']:8} {fmt(b['cycles']):>8} {fmt(b['syncs']):>8} {fmt(b['missed_tpdos']):>12} "
              f"{lat:>16} {fmt(b['cpu_s'], '{:.2f}'):>7} {share:>6}")
    print_joints(summary["joints"], base, harmonics, a.settle_cycles)
    print(f"plot_arm: wrote {os.path.join(d, 'summary.json')}")
    return 0 if ok else 1


def print_joints(joints, base, harmonics, settle):
    def f(v, spec="{:.3f}"):
        return "-" if v is None else spec.format(v)
    hx = " ".join(f"{'cross h' + str(h):>9}" for h in harmonics)
    hm = " ".join(f"{'h' + str(h) + ' med':>8}" for h in harmonics)
    print(f"per joint, e = y - r [Nm] while following the client, from {settle} cycles on (rms all, its ratio: "
          "from the first; cross hN: rows where harmonic N crosses the first resonance; hN med: median ripple per half "
          "revolution)" + ("; AFC off run in ()" if base else ""))
    print(f"{'joint':14} {'status AFC':>12} {'follow':>6} {'AFC on':>6} {'faults':>6} {'rms all':>13} {'ratio':>5} "
          f"{'rms':>7} {'(off)':>7} {'ratio':>6} {'worst 1k':>8} {hx} {hm}")
    for j in joints:
        b = base.get(j["joint"])
        ratio = (j["e_rms_nm"] / b["e_rms_nm"] if b and j["e_rms_nm"] is not None and b.get("e_rms_nm") else None)
        ratio_all = (j["e_rms_all_nm"] / b["e_rms_all_nm"]
                     if b and j.get("e_rms_all_nm") is not None and b.get("e_rms_all_nm") else None)
        cross = []
        for h in harmonics:
            c = j["crossing"].get(str(h), {}).get("e_rms_nm")
            cb = b["crossing"].get(str(h), {}).get("e_rms_nm") if b else None
            cross.append(f"{f(c, '{:.2f}') + ('(' + f(cb, '{:.2f}') + ')' if b else ''):>9}")
        med = " ".join(f"{f(j['ripple_median_nm'].get(str(h))):>8}" for h in harmonics)
        on = "-" if j["afc_on_share"] is None else f"{100 * j['afc_on_share']:.0f}%"
        st = j.get("status_afc") or "-"
        ra = f(j.get("e_rms_all_nm")) + (f"({f(b.get('e_rms_all_nm'))})" if b else "")
        fo = "-" if j.get("following_share") is None else f"{100 * j['following_share']:.0f}%"
        print(f"{j['joint']:14} {st:>12} {fo:>6} {on:>6} {f(j.get('fault_rows'), '{:d}'):>6} {ra:>13} {f(ratio_all, '{:.2f}'):>5} {f(j['e_rms_nm']):>7} {f(b['e_rms_nm'] if b else None):>7} "
              f"{f(ratio, '{:.2f}'):>6} {f(j['worst_window_rms_nm']):>8} {' '.join(cross)} {med}")


def plot(csv, data, harmonics=(2, 4), resonance_hz=204.6 / TWO_PI):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    has_angle = "motor_speed_rad_s" in data.dtype.names
    fig, ax = plt.subplots(3 if has_angle else 2, 1, figsize=(9, 9 if has_angle else 6), sharex=True)
    c = data["cycle"] - data["cycle"][0]
    ax[0].plot(c, data["reference_nm"], label="reference written")
    ax[0].plot(c, data["in_use_nm"], label="reference in use", alpha=0.8)
    ax[0].plot(c, data["measured_nm"], label="measured torque", alpha=0.8)
    ax[0].set_ylabel("torque [Nm]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(os.path.basename(csv)[:-4])
    if has_angle:
        e = data["measured_nm"] - data["in_use_nm"]
        ax[1].plot(c, e, lw=0.5, color="0.6", label="y - r")
        for h in harmonics:
            w = ripple_windows(data["motor_position_rad"], data["motor_speed_rad_s"], e,
                               data["cycle"].astype(float), h)
            if len(w):
                ax[1].plot(w[:, 0] - data["cycle"][0], w[:, 1], "o-", ms=2, lw=0.8,
                           label=f"harmonic {h} per half revolution")
        ax[1].set_ylabel("[Nm]")
        ax[1].legend(loc="upper left", fontsize=8)
        sp = ax[1].twinx()
        sp.plot(c, np.abs(data["motor_speed_rad_s"]) / TWO_PI, "k", lw=0.8, alpha=0.6)
        sp.set_ylabel("|motor speed| [rps]")
        for h in harmonics:
            sp.axhline(resonance_hz / h, color="r", ls="--", lw=0.6)
            sp.text(c[-1], resonance_hz / h, f" h{h}", color="r", fontsize=7, va="center")
        on = data["afc_on"] > 0 if "afc_on" in data.dtype.names else np.zeros(len(c), bool)
        ax[1].set_title(f"y - r, AFC on in {100 * np.mean(on):.0f} % of the cycles; dashed: the motor speed at "
                        "which harmonic N is at the first resonance", fontsize=9)
    known = data["latency_cycles"] >= 0  # -1: never reported taken in
    ax[-1].plot(c[known], data["latency_cycles"][known], ".", markersize=2)
    ax[-1].set_ylabel("client-to-drive latency [cycles]")
    ax[-1].set_xlabel("cycle")
    fig.tight_layout()
    out = csv[:-4] + ".png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    print(f"plot_arm: wrote {out}")


if __name__ == "__main__":
    sys.exit(main())
