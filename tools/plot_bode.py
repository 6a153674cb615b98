#!/usr/bin/python3
"""Bode plot of an identification result: measured FRF points (with 1-sigma error bars) against the
fitted model's sampled response, and the coherence per line.

usage: plot_bode.py FRF.csv OUT.png

FRF.csv is the file hdtorque-ident writes beside its YAML (columns f_hz, usable, h_re, h_im, h_std,
coherence, fit_re, fit_im, ...). Unusable lines are drawn hollow in grey.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(argv):
    if len(argv) != 3:
        sys.stderr.write(__doc__)
        return 2
    d = np.genfromtxt(argv[1], delimiter=",", names=True)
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
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 9))
    ax[0].errorbar(f[use], db[use], yerr=[lo[use], hi[use]], fmt="o", ms=2, lw=0.6, label="measured")
    ax[0].plot(f[~use], db[~use], "o", ms=2, mfc="none", color="0.6", label="unusable")
    ax[0].plot(f, 20 * np.log10(np.abs(hf)), "r-", lw=1.2, label="fit (ZOH + delay)")
    ax[0].set_ylabel("|H| [dB]")
    ax[0].legend(loc="lower left")
    phf = np.degrees(np.unwrap(np.angle(hf)))
    ph = phf + np.degrees(np.angle(h / hf))  # measured phase drawn on the fit's branch
    dph = np.degrees(np.arcsin(np.minimum(sd / np.maximum(mag, 1e-300), 1.0)))
    ax[1].errorbar(f[use], ph[use], yerr=dph[use], fmt="o", ms=2, lw=0.6)
    ax[1].plot(f[~use], ph[~use], "o", ms=2, mfc="none", color="0.6")
    ax[1].plot(f, phf, "r-", lw=1.2)
    ax[1].set_ylabel("phase [deg]")
    ax[2].plot(f[use], d["coherence"][use], "o", ms=2)
    ax[2].plot(f[~use], d["coherence"][~use], "o", ms=2, mfc="none", color="0.6")
    ax[2].set_ylim(0, 1.05)
    ax[2].set_ylabel("coherence")
    ax[2].set_xlabel("f [Hz]")
    for a in ax:
        a.set_xscale("log")
        a.grid(True, which="both", lw=0.3)
    fig.suptitle("Identified plant: measured vs fitted")
    fig.tight_layout()
    fig.savefig(argv[2], dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
