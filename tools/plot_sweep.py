#!/usr/bin/python3
"""plot_sweep.py: ripple per harmonic through a speed sweep, AFC against IMC alone (hdtorque-sim).

    plot_sweep.py --afc AFC.csv --imc IMC.csv --out DIR [--harmonics 2,4] [--resonance-hz F]
                  [--band 0.25] [--skip-rev 1] [--png FILE]

AFC.csv and IMC.csv: hdtorque-sim --out of the same scenario (config/scenarios/speed_sweep.yaml)
with --controller dob_afc and --controller imc. Ripple of harmonic h per half motor revolution:
tools/plot_demo.py's windows() on e = y - r, on the sensor torque and (the "true" figures) on
the plant's noise-free output y_true: the 4th harmonic's -20 dB line is below the sensor's noise
floor in that harmonic (docs/results.md). Windows are paired by their index
(same scenario, same seed: the speed profile is the reference's, the same within a fraction of a
percent in both runs). Per harmonic: the largest ratio AFC / IMC over every window after the first
--skip-rev revolutions, and over the windows outside the crossing band, those whose h f_m lies
within --band (relative) of the first resonance (--resonance-hz, default 32.56 Hz = 204.6 rad/s);
rms of e over the run and in the crossing band of harmonic 2 and 4, both runs. Writes
DIR/sweep_summary.json and DIR/sweep.png (or --png FILE), prints a table.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_demo import windows  # noqa: E402  the single-axis demo's ripple metric

TWO_PI = 2.0 * math.pi


def load(path):
    d = np.genfromtxt(path, delimiter=",", names=True)
    if d.size < 100:
        sys.exit(f"plot_sweep: {path}: {d.size} rows")
    return d


def per_window(d, h, col="y_nm"):
    """(centre revolution, amplitude, mean harmonic frequency in Hz, centre time) per half revolution."""
    theta = d["theta_m_rad"]
    e = d[col] - d["r_nm"]
    w = windows(theta, e, h, theta[0])
    rev = (theta - theta[0]) / TWO_PI
    f = h * np.interp(w[:, 0], rev, np.abs(d["omega_m_rad_s"])) / TWO_PI
    t = np.interp(w[:, 0], rev, d["t_s"])
    return np.c_[w, f, t]


def rms(v):
    return float(np.sqrt(np.mean(np.square(v)))) if len(v) else None


def summarise(afc, imc, harmonics, f_res, band, skip_rev, col="y_nm"):
    s = {"resonance_hz": f_res, "band": band, "skip_rev": skip_rev, "signal": col, "harmonics": {}, "rms": {}}
    for name, d in (("afc", afc), ("imc", imc)):
        e = d[col] - d["r_nm"]
        r = {"all_nm": rms(e)}
        for h in harmonics:
            sel = np.abs(h * np.abs(d["omega_m_rad_s"]) / TWO_PI - f_res) <= band * f_res
            r[f"crossing_h{h}_nm"] = rms(e[sel])
        s["rms"][name] = r
    per = {}
    for h in harmonics:
        wa, wi = per_window(afc, h, col), per_window(imc, h, col)
        n = min(len(wa), len(wi))
        wa, wi = wa[:n], wi[:n]
        keep = wa[:, 0] >= skip_rev
        ratio = wa[:, 1] / np.maximum(wi[:, 1], 1e-9)
        inband = np.abs(wa[:, 2] - f_res) <= band * f_res
        out = keep & ~inband
        db = 20 * np.log10(np.maximum(ratio, 1e-9))
        worst = int(np.argmax(np.where(keep, db, -np.inf)))
        worst_out = int(np.argmax(np.where(out, db, -np.inf))) if out.any() else None
        s["harmonics"][str(h)] = {
            "windows": int(keep.sum()),
            "max_ratio_db": float(db[worst]),
            "max_ratio_at_s": float(wa[worst, 3]), "max_ratio_at_hz": float(wa[worst, 2]),
            "max_ratio_outside_band_db": float(db[worst_out]) if worst_out is not None else None,
            "max_ratio_outside_band_at_s": float(wa[worst_out, 3]) if worst_out is not None else None,
            "windows_above_imc": int(np.count_nonzero(keep & (ratio >= 1.0))),
            "windows_outside_band_above_minus_20db": int(np.count_nonzero(out & (db > -20.0))),
            "median_afc_nm": float(np.median(wa[keep, 1])), "median_imc_nm": float(np.median(wi[keep, 1])),
        }
        per[h] = (wa, wi, db)
    return s, per


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--afc", required=True)
    ap.add_argument("--imc", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--harmonics", default="2,4")
    ap.add_argument("--resonance-hz", type=float, default=204.6 / TWO_PI)
    ap.add_argument("--band", type=float, default=0.25)
    ap.add_argument("--skip-rev", type=float, default=1.0)
    ap.add_argument("--png", help="the plot (default DIR/sweep.png)")
    a = ap.parse_args()
    harmonics = [int(h) for h in a.harmonics.split(",") if h]
    afc, imc = load(a.afc), load(a.imc)
    s, per = summarise(afc, imc, harmonics, a.resonance_hz, a.band, a.skip_rev)
    s_true, _ = summarise(afc, imc, harmonics, a.resonance_hz, a.band, a.skip_rev, "y_true_nm")
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "sweep_summary.json"), "w") as f:
        json.dump({"sensor": s, "true_torque": s_true}, f, indent=2)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(len(harmonics), 1, figsize=(9, 3.2 * len(harmonics)), sharex=True, squeeze=False)
    for k, h in enumerate(harmonics):
        wa, wi, _ = per[h]
        x = ax[k, 0]
        x.semilogy(wi[:, 3], np.maximum(wi[:, 1], 1e-4), "o-", ms=2, lw=0.8, label="IMC only")
        x.semilogy(wa[:, 3], np.maximum(wa[:, 1], 1e-4), "o-", ms=2, lw=0.8, label="with AFC")
        x.semilogy(wi[:, 3], np.maximum(wi[:, 1], 1e-4) * 0.1, "k:", lw=0.8, label="-20 dB of IMC only")
        inb = np.abs(wa[:, 2] - a.resonance_hz) <= a.band * a.resonance_hz
        for t in wa[inb, 3]:
            x.axvspan(t - 0.01, t + 0.01, color="r", alpha=0.08, lw=0)
        x.set_ylabel(f"harmonic {h} [Nm]")
        x.grid(True, which="both", alpha=0.3)
        x.legend(loc="lower left", fontsize=8)
        sp = x.twinx()
        sp.plot(afc["t_s"], np.abs(afc["omega_m_rad_s"]) / TWO_PI, "k", lw=0.8, alpha=0.5)
        sp.set_ylabel("motor speed [rps]")
        x.set_title(f"harmonic {h}: shaded where {h} f_m is within {100 * a.band:.0f} % of the first resonance")
    ax[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    png = a.png or os.path.join(a.out, "sweep.png")
    fig.savefig(png, dpi=100)
    plt.close(fig)

    print(f"speed sweep: first resonance {a.resonance_hz:.2f} Hz, crossing band +-{100 * a.band:.0f} %")
    print(f"  y - r rms [Nm]: {'':10} {'whole run':>10} " + " ".join(f"{'crossing h' + str(h):>12}" for h in harmonics))
    for name in ("imc", "afc"):
        r = s["rms"][name]
        print(f"  {'IMC only' if name == 'imc' else 'with AFC':24} {r['all_nm']:10.3f} "
              + " ".join(f"{r[f'crossing_h{h}_nm']:12.3f}" for h in harmonics))
    print("  harmonic | signal | max AFC/IMC [dB] (at s, Hz)   | outside band [dB] | windows >= IMC | "
          "outside band > -20 dB")
    for h in harmonics:
        for name, ss in (("sensor", s), ("true", s_true)):
            r = ss["harmonics"][str(h)]
            ob = "-" if r["max_ratio_outside_band_db"] is None else f"{r['max_ratio_outside_band_db']:.1f}"
            at = f"{r['max_ratio_db']:6.1f} ({r['max_ratio_at_s']:.2f} s, {r['max_ratio_at_hz']:.1f} Hz)"
            print(f"  {h:8d} | {name:6} | {at:29} | {ob:>17} | {r['windows_above_imc']:14d} | "
                  f"{r['windows_outside_band_above_minus_20db']:d} of {r['windows']}")
    print(f"  written: {a.out}/sweep_summary.json, {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
