#!/usr/bin/python3
"""plot_arm.py: summary table and per-joint plots of a tools/arm-demo.sh run.

    plot_arm.py --dir OUT [--buses 3]

Reads what the run left in OUT: status0-armK.json / status-armK.json (hdtorquectl --instance armK
status --json at the start and the end of the client's run), syncs0-vcanK / syncs-vcanK (SYNC frames
on bus K counted right after each, from the candump sync-vcanK.log), cpu0-armK / cpu1-armK ("PID TICKS":
utime + stime from /proc/PID/stat before and after the client's run), t0 / t1 (wall clock), clk_tck,
and armK.jointN.csv (hdtorque-arm-client: cycle, seq, reference_nm, in_use_nm, source, measured_nm,
latency_cycles). Prints per bus: cycles completed vs SYNCs sent over the client's run, missed TPDOs
(whole run), client-to-drive latency median / max in cycles, CPU seconds and share of one core per
instance; writes
OUT/summary.json and OUT/armK.jointN.png (reference written, reference in use, measured torque
over the cycle).
"""
import argparse
import glob
import json
import os
import statistics
import sys

import numpy as np


def read(path, default=None):
    try:
        with open(path) as f:
            return f.read().strip()
    except OSError:
        return default


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True)
    ap.add_argument("--buses", type=int, default=3)
    a = ap.parse_args()
    d = a.dir
    clk = float(read(os.path.join(d, "clk_tck"), "100"))
    t0, t1 = read(os.path.join(d, "t0")), read(os.path.join(d, "t1"))
    wall = float(t1) - float(t0) if t0 and t1 else float("nan")
    rows, summary, ok = [], {"wall_s": wall, "buses": []}, True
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
        lat = []
        for csv in sorted(glob.glob(os.path.join(d, f"{inst}.*.csv"))):
            data = np.genfromtxt(csv, delimiter=",", names=True)
            if data.size == 0:
                continue
            data = np.atleast_1d(data)
            taken = data["latency_cycles"][data["latency_cycles"] >= 0]
            lat.extend(taken.tolist())
            plot(csv, data)
        b = {"instance": inst, "bus": f"vcan{k}", "cycles": cycles, "syncs": syncs, "missed_tpdos": missed,
             "cpu_s": cpu, "cpu_share": cpu / wall if cpu is not None and wall == wall and wall > 0 else None,
             "latency_median_cycles": statistics.median(lat) if lat else None,
             "latency_max_cycles": max(lat) if lat else None, "latency_samples": len(lat)}
        summary["buses"].append(b)
        rows.append(b)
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
    print(f"plot_arm: wrote {os.path.join(d, 'summary.json')}")
    return 0 if ok else 1


def plot(csv, data):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    c = data["cycle"] - data["cycle"][0]
    ax[0].plot(c, data["reference_nm"], label="reference written")
    ax[0].plot(c, data["in_use_nm"], label="reference in use", alpha=0.8)
    ax[0].plot(c, data["measured_nm"], label="measured torque", alpha=0.8)
    ax[0].set_ylabel("torque [Nm]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(os.path.basename(csv)[:-4])
    known = data["latency_cycles"] >= 0  # -1: never reported taken in
    ax[1].plot(c[known], data["latency_cycles"][known], ".", markersize=2)
    ax[1].set_ylabel("client-to-drive latency [cycles]")
    ax[1].set_xlabel("cycle")
    fig.tight_layout()
    out = csv[:-4] + ".png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    print(f"plot_arm: wrote {out}")


if __name__ == "__main__":
    sys.exit(main())
