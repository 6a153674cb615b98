#!/usr/bin/python3
"""The arm demo's per-joint summary (tools/plot_arm.py) computes its figures from the joints' CSVs.

    plot_arm_summary_test.py SOURCE_DIR

Writes two synthetic runs of one bus with two joints, as hdtorque-arm-client records them: the
motor turns at 10 rps, then at 16.28 rps (harmonic 2 at the first resonance, 32.56 Hz), then at
-10 rps (the other direction); e = measured - in_use is a known sum of harmonic 2 and 4 of the
motor angle, with other amplitudes in the middle stretch; before them, 200 rows on the safe
reference (source 3) with a 5 Nm error, and 50 rows with a fault flag, which the summary leaves
out. The "AFC off" run has 4x the ripple and afc_on 0. Checks, per joint: the share of rows with the AFC on, rms of e over the run and in
the crossing rows of harmonic 2, the median ripple per half revolution of harmonics 2 and 4, the
worst 1000-cycle window, and the ratio to the comparison run in summary.json and on stdout.
"""
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

SRC = sys.argv[1]
TWO_PI = 2.0 * math.pi
N = 1000  # rows per stretch
A2, A4, B2 = 0.8, 0.3, 1.6  # ripple: harmonic 2 and 4, harmonic 2 in the crossing stretch
FAIL = []


def check(name, got, want, rel=0.02):
    ok = got is not None and abs(got - want) <= rel * abs(want)
    print(f"{'ok  ' if ok else 'FAIL'} {name}: {got} (want {want:.4g} +-{100 * rel:g} %)")
    if not ok:
        FAIL.append(name)


def write_run(d, scale, afc_on, joints):
    os.makedirs(d, exist_ok=True)
    speeds = np.r_[np.full(N, 10.0), np.full(N, 16.28), np.full(N, -10.0)] * TWO_PI  # rad/s
    theta = np.cumsum(speeds) * 1e-3 + 0.3
    a2 = np.r_[np.full(N, A2), np.full(N, B2), np.full(N, A2)]
    for j, phase in joints:
        e = scale * (a2 * np.cos(2 * theta + phase) + A4 * np.sin(4 * theta - phase))
        ref = 2.0 + np.sin(np.arange(3 * N) * 1e-3)
        with open(os.path.join(d, f"arm0.{j}.csv"), "w") as f:
            f.write("cycle,seq,reference_nm,in_use_nm,source,measured_nm,latency_cycles,motor_position_rad,"
                    "motor_speed_rad_s,afc_on,fault_flags\n")
            for k in range(250):  # not following the client: left out
                src, flags = (3, 0) if k < 200 else (1, 4)
                f.write(f"{k},{k + 1},1.0,0.0,{src},5.0,1,{theta[0] - 0.01 * (250 - k):.6f},{speeds[0]:.6f},0,"
                        f"{flags}\n")
            for k in range(3 * N):
                f.write(f"{250 + k},{251 + k},{ref[k]:.6f},{ref[k]:.6f},{1 + k % 2},{ref[k] + e[k]:.6f},1,"
                        f"{theta[k]:.6f},{speeds[k]:.6f},{afc_on},0\n")
    for name, v in (("status0-arm0.json", 10), ("status-arm0.json", 10 + 3 * N)):
        with open(os.path.join(d, name), "w") as f:
            json.dump({"cycle": {"cycles": v, "missed_tpdos": 0}}, f)


def main():
    joints = [("joint1", 0.0), ("joint2", 1.0)]
    with tempfile.TemporaryDirectory() as tmp:
        on, off = os.path.join(tmp, "on"), os.path.join(tmp, "off")
        write_run(off, 4.0, 0, joints)
        write_run(on, 1.0, 1, joints)
        plot = os.path.join(SRC, "tools", "plot_arm.py")
        r = subprocess.run(["/usr/bin/python3", plot, "--dir", off, "--buses", "1", "--settle-cycles", "0"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"plot_arm.py (off run) exited {r.returncode}:\n{r.stdout}\n{r.stderr}")
        r = subprocess.run(["/usr/bin/python3", plot, "--dir", on, "--buses", "1", "--compare", off,
                            "--settle-cycles", "0"], capture_output=True, text=True)
        print(r.stdout)
        if r.returncode != 0:
            sys.exit(f"plot_arm.py exited {r.returncode}:\n{r.stderr}")
        with open(os.path.join(on, "summary.json")) as f:
            s = json.load(f)
        got = {j["joint"]: j for j in s.get("joints", [])}
        base = s.get("compare", {}).get("joints", {})
        rms_all = math.sqrt((2 * A2 ** 2 + B2 ** 2) / 3 / 2 + A4 ** 2 / 2)
        for j, _ in joints:
            m = got.get(f"arm0.{j}")
            if m is None:
                FAIL.append(f"{j} missing")
                continue
            check(f"{j} AFC on share", m["afc_on_share"], 1.0, 0.0)
            check(f"{j} following share", m["following_share"], 3 * N / (3 * N + 250), 1e-9)
            check(f"{j} rms", m["e_rms_nm"], rms_all)
            check(f"{j} rms all", m["e_rms_all_nm"], rms_all)
            check(f"{j} crossing h2 rms", m["crossing"]["2"]["e_rms_nm"], math.sqrt(B2 ** 2 / 2 + A4 ** 2 / 2))
            check(f"{j} crossing h2 rows", m["crossing"]["2"]["rows"], N, 0.0)
            # Half-revolution windows: 2/3 of them at A2 (10 rps both ways), 1/3 at B2: median A2.
            # 10 %: a window's edge sample falls on either side with rounding (49 to 51 samples
            # of 50), which leaks a little of the other harmonic into the fit.
            check(f"{j} h2 median", m["ripple_median_nm"]["2"], A2, 0.1)
            check(f"{j} h4 median", m["ripple_median_nm"]["4"], A4, 0.1)
            check(f"{j} worst 1000 cycles", m["worst_window_rms_nm"], math.sqrt(B2 ** 2 / 2 + A4 ** 2 / 2))
            b = base.get(f"arm0.{j}")
            check(f"{j} AFC-off rms", b and b["e_rms_nm"], 4 * rms_all)
            check(f"{j} AFC-off AFC on share", b and b["afc_on_share"], 0.0, 0.0) if b else FAIL.append(j)
            line = [ln for ln in r.stdout.splitlines() if ln.startswith(f"arm0.{j} ")]
            # the whole run's ratio and the settled one (both 1/4 here)
            if not line or line[0].count(" 0.25 ") < 2 or " 100% " not in line[0]:
                FAIL.append(f"{j} table line")
                print(f"FAIL {j} table line: {line}")
    if FAIL:
        sys.exit(f"failed: {', '.join(FAIL)}")
    print("all checks passed")


if __name__ == "__main__":
    main()
