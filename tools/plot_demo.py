#!/usr/bin/python3
"""Summary and plots of an hdtorqued telemetry CSV (tools/demo.sh).

    plot_demo.py --telemetry out/demo/telemetry.csv --out out/demo [--harmonics 2,4] [--axis 0]

Ripple of harmonic h = amplitude of the least-squares fit of e = y - r onto cos(h theta_m), sin(h
theta_m) (and a constant) over half-revolution windows of the motor angle. "Before" is the median
over the IMC-only windows (the first revolution left out), "after" the median over the last two
revolutions with AFC. A half-revolution window of sensor noise alone has an amplitude too
(window_noise_floor_nm: the median such a window shows, from the residual's rms after the fit).
"after_coherent_nm" is one fit over the last --steady-revs revolutions with AFC,
"before_coherent_nm" the same over the IMC-only revolutions (the noise averaged over all of them),
and "reduction_coherent_db" their ratio: what the sensor shows at the harmonic; the AFC adapts
until exactly that is zero, the noise's share included, so it is not the true torque's ripple.
Convergence = revolutions from the AFC's switch-on to the start of the first half-revolution window
after which every window stays below 10 % (-20 dB) of "before"; "convergence_1rev_revolutions" the
same with every window judged by the fit over one revolution from its start (half the noise power:
for a harmonic whose -20 dB line is near the floor). Switch-on rise = the largest window that ends
after the switch-on, in dB against "before" (> 0: worse than IMC alone). "tracking": the slowly
varying part of e, its mean over the motor revolution around each half revolution (fitted beside a
slope and the harmonics), largest |.| with AFC from 2 revolutions after the switch-on
(slow_error_max_nm; nearer, the ripple's own change within a revolution moves it) and with IMC
alone from revolution 1 (slow_error_max_imc_nm), and the largest |dr/dt| in the revolutions judged
(reference_rate_max_nm_s). Writes summary.json and four PNGs, prints a table.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

TWO_PI = 2.0 * math.pi


def load(path, axis):
    d = np.genfromtxt(path, delimiter=",", names=True)
    if d.size == 0:
        sys.exit(f"plot_demo: {path} has no rows")
    if "axis" in d.dtype.names:
        d = d[d["axis"] == axis]
    if "controlling" in d.dtype.names:
        d = d[d["controlling"] == 1]
    if d.size < 100:
        sys.exit(f"plot_demo: {path}: only {d.size} rows under control")
    return d


def coherent(theta, e, h):
    """Amplitude of one fit of harmonic h (and a constant) over all of the given samples."""
    a = np.c_[np.cos(h * theta), np.sin(h * theta), np.ones(theta.size)]
    x = np.linalg.lstsq(a, e, rcond=None)[0]
    return float(math.hypot(x[0], x[1]))


def windows(theta, e, h, rev0, span=0.5):
    """(start revolution + span / 2, amplitude) per window of `span` revolutions, stepped by half a
    revolution."""
    rev = (theta - rev0) / TWO_PI
    out = []
    w = math.floor(rev[0] * 2) / 2
    while w + span <= rev[-1]:
        m = (rev >= w) & (rev < w + span)
        if m.sum() >= 8:
            out.append((w + span / 2, coherent(theta[m], e[m], h)))
        w += 0.5
    return np.array(out)


def local_fit(theta, e, rev, m, centre, harmonics):
    """Least-squares fit over the samples m onto 1, rev - centre and cos/sin of every harmonic:
    (coefficients, sum of squared residuals, samples, terms), or None with too few samples."""
    cols = [np.ones(m.sum()), rev[m] - centre]
    for h in harmonics:
        cols += [np.cos(h * theta[m]), np.sin(h * theta[m])]
    if m.sum() <= 2 * len(cols):
        return None
    a = np.column_stack(cols)
    x = np.linalg.lstsq(a, e[m], rcond=None)[0]
    return x, float(np.sum((e[m] - a @ x) ** 2)), int(m.sum()), len(cols)


def window_noise_floor(theta, e, rev, harmonics, sel):
    """The median amplitude that a half-revolution window of the noise alone shows: the noise rms s
    from the residual of per-window fits of a constant, a slope and every harmonic over the samples
    sel; a window of n samples of white noise gives a Rayleigh amplitude of scale s sqrt(2 / n),
    whose median is that times sqrt(2 ln 2)."""
    ss, dof, counts = 0.0, 0, []
    w = math.floor(rev[sel][0] * 2) / 2 if sel.any() else 0.0
    while sel.any() and w + 0.5 <= rev[sel][-1]:
        f = local_fit(theta, e, rev, sel & (rev >= w) & (rev < w + 0.5), w, harmonics)
        if f is not None:
            ss += f[1]
            dof += f[2] - f[3]
            counts.append(f[2])
        w += 0.5
    if dof <= 0:
        return None
    return math.sqrt(ss / dof) * math.sqrt(2.0 / np.mean(counts)) * math.sqrt(2.0 * math.log(2.0))


def converged_from(w, line, afc_on_rev):
    """Revolutions from afc_on_rev to the start of the first window (centre - 0.25) of those that
    start after it, from which every window is below line; None if the last one is not."""
    post = w[w[:, 0] - 0.25 >= afc_on_rev] if w.size else w
    if not post.size:
        return None
    above = np.nonzero(post[:, 1] >= line)[0]
    if above.size == 0:
        return float(post[0, 0] - 0.25 - afc_on_rev)
    if above[-1] + 1 < len(post):
        return float(post[above[-1] + 1, 0] - 0.25 - afc_on_rev)
    return None


def spectrum(theta, e, revs):
    """Amplitude spectrum of e over the motor angle, in harmonic orders, for whole revolutions."""
    if theta[-1] - theta[0] < TWO_PI * 1.0:
        return np.array([]), np.array([])
    n_rev = max(1, min(revs, int((theta[-1] - theta[0]) / TWO_PI)))
    t1 = theta[-1]
    t0 = t1 - n_rev * TWO_PI
    per_rev = 128
    grid = np.linspace(t0, t1, n_rev * per_rev, endpoint=False)
    order = np.argsort(theta)
    ei = np.interp(grid, theta[order], e[order])
    ei = ei - ei.mean()
    f = np.fft.rfft(ei) * 2.0 / len(ei)
    orders = np.arange(len(f)) / n_rev
    return orders, np.abs(f)


def stats_us(v):
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return {}
    return {"min_us": float(v.min()), "avg_us": float(v.mean()), "p99_us": float(np.percentile(v, 99)),
            "max_us": float(v.max())}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--telemetry", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--harmonics", default="2,4")
    ap.add_argument("--axis", type=int, default=0)
    ap.add_argument("--steady-revs", type=float, default=8.0,
                    help="revolutions at the end of the AFC run fitted as one window (after_coherent_nm)")
    ap.add_argument("--tail-s", type=float, default=0.3, help="seconds left out at the end (shutdown ramp)")
    ap.add_argument("--period-us", type=float, default=1000.0, help="cycle.period_us (cycle_timing.png)")
    ap.add_argument("--deadline-us", type=float, default=700.0, help="cycle.tpdo_deadline_us (cycle_timing.png)")
    args = ap.parse_args()
    harmonics = [int(h) for h in args.harmonics.split(",") if h]
    d = load(args.telemetry, args.axis)
    t = d["t_s"]
    keep = t <= t[-1] - args.tail_s
    d = d[keep]
    t, theta = d["t_s"], d["theta_m_rad"]
    e = d["y_nm"] - d["r_nm"]
    rev0 = theta[0]
    rev = (theta - rev0) / TWO_PI

    afc = d["afc_mode"] if "afc_mode" in d.dtype.names else (np.abs(d["u_ff_nm"]) > 0).astype(float)
    on = np.nonzero(afc > 0)[0]
    afc_on_s = float(t[on[0]]) if on.size else None
    afc_on_rev = float(rev[on[0]]) if on.size else None
    omega = d["omega_m_rad_s"]

    summary = {
        "telemetry": os.path.abspath(args.telemetry),
        "rows_under_control": int(d.size),
        "duration_s": float(t[-1] - t[0]),
        "revolutions": float(rev[-1]),
        "mean_speed_rps": float(np.mean(omega) / TWO_PI),
        "afc_on_s": afc_on_s,
        "afc_on_revolution": afc_on_rev,
        "harmonics": {},
        "cycle_timing": {},
    }
    per_h = {}
    steady = (rev >= rev[-1] - args.steady_revs) & (afc > 0)
    floor = window_noise_floor(theta, e, rev, harmonics, steady if steady.sum() >= 100 else rev >= 1.0)
    for h in harmonics:
        w = windows(theta, e, h, rev0)
        per_h[h] = w
        res = {"before_nm": None, "after_nm": None, "reduction_db": None, "convergence_revolutions": None,
               "convergence_1rev_revolutions": None, "switch_on_rise_db": None, "window_noise_floor_nm": floor,
               "before_coherent_nm": None, "after_coherent_nm": None, "reduction_coherent_db": None}
        if w.size and afc_on_rev is not None:
            before = w[(w[:, 0] > 1.0) & (w[:, 0] + 0.25 <= afc_on_rev), 1]
            after = w[w[:, 0] >= rev[-1] - 2.0, 1]
            if before.size and after.size:
                b, a = float(np.median(before)), float(np.median(after))
                res["before_nm"], res["after_nm"] = b, a
                res["reduction_db"] = float(20 * math.log10(max(a, 1e-9) / b))
                # The worst window that ends after the switch-on, against "before" (> 0: a rise).
                touched = w[w[:, 0] + 0.25 > afc_on_rev, 1]
                if touched.size:
                    res["switch_on_rise_db"] = float(20 * math.log10(max(float(touched.max()), 1e-9) / b))
                res["convergence_revolutions"] = converged_from(w, 0.1 * b, afc_on_rev)
                w1 = windows(theta, e, h, rev0, span=1.0)
                if w1.size:
                    w1 = w1.copy()
                    w1[:, 0] -= 0.25  # centre of the first half revolution: the same start as w
                    res["convergence_1rev_revolutions"] = converged_from(w1, 0.1 * b, afc_on_rev)
            pre_m = (rev >= 1.0) & (rev <= afc_on_rev)
            post_m = (rev >= max(afc_on_rev, rev[-1] - args.steady_revs)) & (afc > 0)
            if pre_m.sum() >= 16 and post_m.sum() >= 16:
                bc, ac = coherent(theta[pre_m], e[pre_m], h), coherent(theta[post_m], e[post_m], h)
                res["before_coherent_nm"], res["after_coherent_nm"] = bc, ac
                res["reduction_coherent_db"] = float(20 * math.log10(max(ac, 1e-9) / max(bc, 1e-9)))
        summary["harmonics"][str(h)] = res

    # The slowly varying part of e: the constant of a least-squares fit over the revolution centred
    # on each half revolution onto 1, the time across it and the harmonics (a plain mean over the
    # samples of one revolution is off by up to one sample of the ripple: 0.05 Nm for 4.3 Nm at
    # 88 samples per revolution).
    summary["tracking"] = {"slow_error_max_nm": None, "slow_error_max_imc_nm": None, "reference_rate_max_nm_s": None}
    centres = np.arange(1.5, rev[-1] - 0.5 + 1e-9, 0.5)
    slow = np.zeros(centres.size)
    for i, c in enumerate(centres):
        f = local_fit(theta, e, rev, (rev >= c - 0.5) & (rev < c + 0.5), c, harmonics)
        if f is not None:
            slow[i] = f[0][0]
    whole = np.ones(centres.size, bool)
    if afc_on_rev is None:
        with_afc, imc_only = np.zeros(centres.size, bool), whole
    else:
        with_afc = centres - 0.5 >= afc_on_rev + 1.5
        imc_only = centres + 0.5 <= afc_on_rev
    if with_afc.any():
        summary["tracking"]["slow_error_max_nm"] = float(np.max(np.abs(slow[with_afc])))
    if imc_only.any():
        summary["tracking"]["slow_error_max_imc_nm"] = float(np.max(np.abs(slow[imc_only])))
    judged_c = centres[with_afc | imc_only]
    judged = np.zeros(rev.size, bool)
    for c in judged_c:
        judged |= (rev >= c - 0.5) & (rev < c + 0.5)
    if judged[1:].any():
        dt = np.diff(t)
        rate = np.abs(np.diff(d["r_nm"])) / np.where(dt > 0, dt, np.inf)
        summary["tracking"]["reference_rate_max_nm_s"] = float(np.max(rate[judged[1:]]))
    for col in ("wakeup_late_us", "turnaround_us"):
        if col in d.dtype.names:
            summary["cycle_timing"][col] = stats_us(d[col])
    if "tpdo_missed" in d.dtype.names:
        summary["cycle_timing"]["tpdo_missed"] = int(d["tpdo_missed"].sum())

    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)

    # ---- plots ---------------------------------------------------------------------------------
    pre = afc <= 0
    post_mask = rev >= rev[-1] - 2.0
    fig, ax = plt.subplots(figsize=(9, 5))
    ax.plot(rev[pre], d["y_nm"][pre], lw=0.6, label="y, IMC only")
    ax.plot(rev[~pre], d["y_nm"][~pre], lw=0.6, label="y, with AFC")
    ax.plot(rev, d["r_nm"], "k--", lw=0.8, label="r")
    ax.set_xlabel("motor angle [revolutions]")
    ax.set_ylabel("torque [Nm]")
    if afc_on_rev is not None:
        ax.axvline(afc_on_rev, color="r", lw=0.8)
    ax.legend()
    ax.set_title("output torque vs motor angle")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "torque_vs_angle.png"), dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 5))
    for h, w in per_h.items():
        if w.size:
            ax.semilogy(w[:, 0], np.maximum(w[:, 1], 1e-4), "o-", ms=3, label=f"harmonic {h}")
    if afc_on_rev is not None:
        ax.axvline(afc_on_rev, color="r", lw=0.8, label="AFC on")
    ax.set_xlabel("motor angle [revolutions]")
    ax.set_ylabel("ripple amplitude [Nm]")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("ripple per harmonic (half-revolution windows)")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "ripple_per_harmonic.png"), dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 5))

    def db(a):  # dB re 1 Nm; a floor far below any sensor's resolution keeps log10 finite
        return 20.0 * np.log10(np.maximum(a, 1e-6))

    if afc_on_rev is not None:
        o1, a1 = spectrum(theta[pre], e[pre], 4)
        if o1.size:
            ax.plot(o1, db(a1), label="IMC only")
    o2, a2 = spectrum(theta[post_mask], e[post_mask], 2)
    if o2.size:
        ax.plot(o2, db(a2), label="with AFC (last 2 revolutions)")
    ax.set_xlim(0, 10)
    ax.set_xlabel("harmonic order (per motor revolution)")
    ax.set_ylabel("|e| [dB re 1 Nm]")
    ax.set_ylim(bottom=-80.0)  # 0.1 mNm: below any torque sensor's resolution
    ax.legend()
    ax.grid(True, alpha=0.3)
    ax.set_title("spectrum of e = y - r in harmonic orders")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "error_spectrum.png"), dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(1, 2, figsize=(10, 4.6))
    overruns = 0
    for ax, col, title, limit, limit_label in (
            (axs[0], "wakeup_late_us", "wake-up lateness", args.period_us, "period (a later wake-up overruns)"),
            (axs[1], "turnaround_us", "SYNC -> RPDO turnaround", args.deadline_us, "TPDO deadline")):
        if col in d.dtype.names:
            v = np.maximum(d[col], 0.1)
            ax.hist(v, bins=np.logspace(-1, math.log10(max(v.max(), limit * 2.0, 10.0)), 60))
            ax.axvline(limit, color="r", lw=1.0, label=f"{limit_label}: {limit:g} us")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("us")
            ax.set_ylabel("cycles")
            ax.legend(loc="upper right", fontsize=8)
            ax.set_title(title)
            if col == "wakeup_late_us":
                overruns = int(np.count_nonzero(d[col] > args.period_us))
    note = (f"{overruns} of {d.size} wake-ups later than the period. Under user-mode Linux (a 100 Hz timer) "
            "wake-ups are late by milliseconds and cycles overrun; in lockstep the plant does not see it. "
            "On a real-time kernel expect none: docs/timing.md.")
    fig.text(0.01, 0.01, note, fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(os.path.join(args.out, "cycle_timing.png"), dpi=110)
    plt.close(fig)

    # ---- table -------------------------------------------------------------------------------------
    print(f"demo summary ({summary['revolutions']:.1f} motor revolutions, {summary['duration_s']:.2f} s plant time, "
          f"{summary['mean_speed_rps']:.1f} rps)")
    if afc_on_s is not None:
        print(f"  AFC switched on at t = {afc_on_s:.3f} s (revolution {afc_on_rev:.1f})")
    def fmt(v, f):
        return f.format(v) if v is not None else "-"
    print("  per half revolution (median):")
    print("  harmonic | IMC only [Nm] | with AFC [Nm] | reduction [dB] | converged after [rev] | switch-on rise [dB]")
    for h in harmonics:
        r = summary["harmonics"][str(h)]
        print(f"  {h:8d} | {fmt(r['before_nm'], '{:13.3f}')} | {fmt(r['after_nm'], '{:13.4f}')} | "
              f"{fmt(r['reduction_db'], '{:14.1f}')} | {fmt(r['convergence_revolutions'], '{:21.1f}')} | "
              f"{fmt(r['switch_on_rise_db'], '{:+.1f}')}")
    print(f"  the noise alone reads {fmt(summary['harmonics'][str(harmonics[0])]['window_noise_floor_nm'], '{:.4f}')} Nm "
          "in a half-revolution window (median); locked to the angle, noise averaged (one fit each):")
    print(f"  harmonic | IMC only [Nm] | last {args.steady_revs:g} rev with AFC [Nm] | reduction [dB] | "
          "converged after, one-revolution fits [rev]")
    for h in harmonics:
        r = summary["harmonics"][str(h)]
        print(f"  {h:8d} | {fmt(r['before_coherent_nm'], '{:13.3f}')} | {fmt(r['after_coherent_nm'], '{:' + str(len(f'{args.steady_revs:g}') + 23) + '.4f}')} | "
              f"{fmt(r['reduction_coherent_db'], '{:14.1f}')} | {fmt(r['convergence_1rev_revolutions'], '{:.1f}')}")
    tr = summary["tracking"]
    print(f"  tracking: slowly varying part of y - r (mean over one revolution) within "
          f"{fmt(tr['slow_error_max_nm'], '{:.3f}')} Nm with AFC, {fmt(tr['slow_error_max_imc_nm'], '{:.3f}')} Nm "
          f"IMC alone, while r changes at up to {fmt(tr['reference_rate_max_nm_s'], '{:.1f}')} Nm/s")
    for col, s in summary["cycle_timing"].items():
        if isinstance(s, dict) and s:
            print(f"  {col}: min {s['min_us']:.0f}  avg {s['avg_us']:.0f}  p99 {s['p99_us']:.0f}  max {s['max_us']:.0f} us")
    print(f"  written: {args.out}/summary.json, torque_vs_angle.png, ripple_per_harmonic.png, "
          "error_spectrum.png, cycle_timing.png")


if __name__ == "__main__":
    main()
