#!/usr/bin/python3
"""Bode plot of an identification result: measured FRF points (with 1-sigma error bars) against the
fitted model's sampled response, and the coherence per line.

usage: plot_bode.py FRF.csv [FRF2.csv ...] OUT.png [--distortion DISTORTION.csv]

FRF.csv is the file hdtorque-ident writes beside its YAML (columns f_hz, usable, h_re, h_im, h_std,
coherence, fit_re, fit_im, ...). Unusable lines are drawn hollow in grey. Several FRF files (an
amplitude set, FILE-frf-A.csv) are drawn in one figure, one colour each, with the first resonance of
each fit (the peak of |fit|) in the title. DISTORTION.csv (columns amplitude_nm, f_hz, bin, class,
level_nm, noise_nm) adds a panel per amplitude: the output at the excited lines, the even and the
skipped odd detection lines and the noise level.
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(argv):
    args = list(argv[1:])
    dist = None
    if "--distortion" in args:
        i = args.index("--distortion")
        if i + 1 >= len(args):
            sys.stderr.write(__doc__)
            return 2
        dist = args[i + 1]
        del args[i:i + 2]
    if len(args) < 2:
        sys.stderr.write(__doc__)
        return 2
    frfs, out = args[:-1], args[-1]
    amps = []
    if dist:
        dd = np.genfromtxt(dist, delimiter=",", names=True, dtype=None, encoding="utf-8")
        dd = np.atleast_1d(dd)
        amps = sorted(set(float(a) for a in dd["amplitude_nm"]))
    rows = 3 + len(amps)
    fig, ax = plt.subplots(rows, 1, sharex=True, figsize=(8, 9 + 2.5 * len(amps)))
    peaks = []
    for n, path in enumerate(frfs):
        d = np.genfromtxt(path, delimiter=",", names=True)
        col = "C%d" % n
        label = os.path.basename(path) if len(frfs) > 1 else "measured"
        f = d["f_hz"]
        use = d["usable"] > 0.5
        h = d["h_re"] + 1j * d["h_im"]
        hf = d["fit_re"] + 1j * d["fit_im"]
        mag = np.abs(h)
        sd = d["h_std"]
        db = 20 * np.log10(np.maximum(mag, 1e-300))
        # error bars in dB: 20 log10(|H| +- sigma)
        lo = db - 20 * np.log10(np.maximum(mag - sd, mag * 1e-3))
        hi = 20 * np.log10(mag + sd) - db
        ax[0].errorbar(f[use], db[use], yerr=[lo[use], hi[use]], fmt="o", ms=2, lw=0.6, color=col, label=label)
        ax[0].plot(f[~use], db[~use], "o", ms=2, mfc="none", color="0.6", label="unusable" if n == 0 else None)
        ax[0].plot(f, 20 * np.log10(np.abs(hf)), "-", color="r" if len(frfs) == 1 else col, lw=1.2,
                   label="fit (ZOH + delay)" if n == 0 else None)
        peaks.append(f[int(np.argmax(np.abs(hf)))])
        phf = np.degrees(np.unwrap(np.angle(hf)))
        ph = phf + np.degrees(np.angle(h / hf))  # measured phase drawn on the fit's branch
        dph = np.degrees(np.arcsin(np.minimum(sd / np.maximum(mag, 1e-300), 1.0)))
        ax[1].errorbar(f[use], ph[use], yerr=dph[use], fmt="o", ms=2, lw=0.6, color=col)
        ax[1].plot(f[~use], ph[~use], "o", ms=2, mfc="none", color="0.6")
        ax[1].plot(f, phf, "-", color="r" if len(frfs) == 1 else col, lw=1.2)
        ax[2].plot(f[use], d["coherence"][use], "o", ms=2, color=col)
        ax[2].plot(f[~use], d["coherence"][~use], "o", ms=2, mfc="none", color="0.6")
    ax[0].set_ylabel("|H| [dB]")
    ax[0].legend(loc="lower left", fontsize=7)
    ax[1].set_ylabel("phase [deg]")
    ax[2].set_ylim(0, 1.05)
    ax[2].set_ylabel("coherence")
    for k, a in enumerate(amps):
        sel = dd[np.isclose(dd["amplitude_nm"].astype(float), a)]
        axk = ax[3 + k]
        for cls, style, lab in (("excited", "C0.", "output (excited lines)"), ("even", "C1o", "even detection lines"),
                                ("odd", "C3s", "skipped odd lines")):
            m = sel["class"] == cls
            axk.plot(sel["f_hz"][m], 20 * np.log10(np.maximum(sel["level_nm"][m].astype(float), 1e-12)), style, ms=3,
                     mfc="none" if cls != "excited" else None, label=lab)
        axk.plot(sel["f_hz"], 20 * np.log10(np.maximum(sel["noise_nm"].astype(float), 1e-12)), "k-", lw=0.6,
                 label="noise (std of the mean)")
        axk.set_ylabel("%g Nm: [dB Nm]" % a)
        axk.legend(loc="lower left", fontsize=7)
    ax[-1].set_xlabel("f [Hz]")
    for a in ax:
        a.set_xscale("log")
        a.grid(True, which="both", lw=0.3)
    if len(frfs) > 1:
        spread = 100.0 * (max(peaks) - min(peaks)) / np.mean(peaks)
        fig.suptitle("Identified plant over amplitude: fitted peak %.4g .. %.4g Hz (spread %.2g %%)"
                     % (min(peaks), max(peaks), spread))
    else:
        fig.suptitle("Identified plant: measured vs fitted")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
