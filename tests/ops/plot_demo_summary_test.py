#!/usr/bin/python3
"""The demo's summary (tools/plot_demo.py) computes its figures from the telemetry.

    plot_demo_summary_test.py SOURCE_DIR

Writes a synthetic hdtorqued telemetry CSV: 10 rps at 1 kHz (100 rows per motor revolution), the
AFC on from revolution 8.0; e = y - r is a known 2nd and 4th harmonic of the motor angle, a slow
drift and white noise of 0.01 Nm rms. The 2nd harmonic drops from 4 to 0.02 Nm at revolution
8.75, the 4th from 0.5 to 0.01 Nm at 9.3, and comes back at 0.07 Nm (above its -20 dB line) for
the half revolution 20.0-20.5. Checks in summary.json: the levels before and after, convergence
per half revolution (the start of the first window of those that stay below -20 dB: 1.0 and 12.5
revolutions) and judged on one-revolution fits (1.0 and 1.5: the burst is half of each such
window), the coherent fits over the last revolutions and their reduction, the noise floor of a
half-revolution window (0.01 sqrt(2/50) sqrt(2 ln 2) Nm), and the tracking figures: the drift
0.05 sin(2 pi t / 4 s) is the slowly varying part of e (its largest value in the IMC-only rows
judged, revolutions 1.5-7.5, is 0.05 sin(2 pi 0.75 / 4); with AFC, from revolution 10, 0.05), and
r = -20 sin(theta_m / 50) changes at up to 25.1 Nm/s (at revolution 25).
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
FAIL = []


def check(name, got, want, tol):
    ok = got is not None and abs(got - want) <= tol
    print(f"{'ok  ' if ok else 'FAIL'} {name}: {got} (want {want:.4g} +-{tol:g})")
    if not ok:
        FAIL.append(name)


def main():
    rng = np.random.default_rng(5)
    n = 4300  # 43 revolutions; plot_demo leaves the last 0.3 s (3 revolutions) out
    k = np.arange(n)
    t = k * 1e-3
    rev = k / 100.0
    theta = TWO_PI * rev + 0.7
    a2 = np.where(rev < 8.75, 4.0, 0.02)
    a4 = np.where(rev < 9.3, 0.5, np.where((rev >= 20.0) & (rev < 20.5), 0.07, 0.01))
    e = (a2 * np.cos(2 * (theta - 0.7) + 0.4) + a4 * np.sin(4 * (theta - 0.7) - 0.2)
         + 0.05 * np.sin(TWO_PI * t / 4.0) + rng.normal(0.0, 0.01, n))
    r = -20.0 * np.sin((theta - 0.7) / 50.0)
    afc = (rev >= 8.0).astype(int) * 2
    with tempfile.TemporaryDirectory() as d:
        csv = os.path.join(d, "telemetry.csv")
        with open(csv, "w") as f:
            f.write("t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,axis,controlling,afc_mode\n")
            for i in range(n):
                f.write(f"{t[i]:.6f},{theta[i]:.9f},{TWO_PI * 10.0:.6f},{r[i]:.9f},{r[i] + e[i]:.9f},0,1,{afc[i]}\n")
        out = os.path.join(d, "out")
        p = subprocess.run(["/usr/bin/python3", os.path.join(SRC, "tools", "plot_demo.py"), "--telemetry", csv,
                            "--out", out], capture_output=True, text=True)
        print(p.stdout, p.stderr)
        if p.returncode != 0:
            sys.exit(f"plot_demo.py exited {p.returncode}")
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
    h2, h4 = s["harmonics"]["2"], s["harmonics"]["4"]
    check("AFC on at revolution", s["afc_on_revolution"], 8.0, 1e-6)
    check("h2 before", h2["before_nm"], 4.0, 0.02)
    check("h4 before", h4["before_nm"], 0.5, 0.01)
    check("h2 converged (half revolutions)", h2["convergence_revolutions"], 1.0, 1e-6)
    check("h4 converged (half revolutions)", h4["convergence_revolutions"], 12.5, 1e-6)
    check("h2 converged (one-revolution fits)", h2["convergence_1rev_revolutions"], 1.0, 1e-6)
    check("h4 converged (one-revolution fits)", h4["convergence_1rev_revolutions"], 1.5, 1e-6)
    check("h2 before, coherent", h2["before_coherent_nm"], 4.0, 0.01)
    check("h2 after, coherent", h2["after_coherent_nm"], 0.02, 0.002)
    check("h4 after, coherent", h4["after_coherent_nm"], 0.01, 0.002)
    check("h2 reduction, coherent [dB]", h2["reduction_coherent_db"], 20 * math.log10(0.02 / 4.0), 1.0)
    floor = 0.01 * math.sqrt(2.0 / 50.0) * math.sqrt(2.0 * math.log(2.0))
    check("noise floor of a half-revolution window", h2["window_noise_floor_nm"], floor, 0.1 * floor)
    check("the same floor for every harmonic", h4["window_noise_floor_nm"], h2["window_noise_floor_nm"], 1e-12)
    tr = s["tracking"]
    check("slow part of e, IMC alone", tr["slow_error_max_imc_nm"], 0.05 * math.sin(TWO_PI * 0.75 / 4.0), 0.003)
    check("slow part of e, with AFC", tr["slow_error_max_nm"], 0.05, 0.003)
    check("reference rate", tr["reference_rate_max_nm_s"], 20.0 * TWO_PI * 10.0 / 50.0, 0.3)
    if FAIL:
        sys.exit(f"{len(FAIL)} checks failed: {', '.join(FAIL)}")
    print("all checks passed")


if __name__ == "__main__":
    main()
