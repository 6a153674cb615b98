#!/usr/bin/python3
"""Plots for docs/results.md from hdtorque-sim runs (see tools/results.sh).

usage: plot_results.py RESULTS_DIR IMG_DIR
Reads RESULTS_DIR/<run>.csv and .json, writes IMG_DIR/*.png and prints a markdown table of the
summaries. Ripple windows: least squares of e = y - r onto 1, cos(h theta_m), sin(h theta_m) per
half motor revolution (the same metric as daemon/design/ripple_metrics.h).
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

RES, IMG = sys.argv[1], sys.argv[2]
DPI = 80


def load(name):
    return np.genfromtxt(os.path.join(RES, name + ".csv"), delimiter=",", names=True)


def summary(name):
    with open(os.path.join(RES, name + ".json")) as f:
        return json.load(f)


def rev(d):
    return np.abs(d["theta_m_rad"] - d["theta_m_rad"][0]) / (2 * np.pi)


def windows(d, h, col="y_nm"):
    th = d["theta_m_rad"]
    e = d[col] - d["r_nm"]
    idx = np.floor(np.abs(th - th[0]) / np.pi).astype(int)
    amp, start = [], []
    for k in range(idx.max()):
        m = idx == k
        if m.sum() < 8:
            continue
        a = np.c_[np.ones(m.sum()), np.cos(h * th[m]), np.sin(h * th[m])]
        c = np.linalg.lstsq(a, e[m], rcond=None)[0]
        amp.append(np.hypot(c[1], c[2]))
        start.append(k * 0.5)
    return np.array(start), np.array(amp)


def save(fig, name):
    fig.tight_layout()
    fig.savefig(os.path.join(IMG, name), dpi=DPI)
    plt.close(fig)


# Fig. 6: step response, locked output.
ol, imc = load("fig6_open_loop"), load("fig6_imc")
fig, ax = plt.subplots(figsize=(7, 3.6))
ax.plot(ol["t_s"] * 1e3, ol["y_true_nm"], label="open loop (u = r)")
ax.plot(imc["t_s"] * 1e3, imc["y_true_nm"], label="IMC, wc = 200 rad/s")
ax.plot(imc["t_s"] * 1e3, imc["r_nm"], "k--", lw=0.8, label="r")
ax.set_xlabel("t [ms]")
ax.set_ylabel("output torque y [Nm]")
ax.set_title("Fig. 6 (ours): 1 Nm step, locked output, T = 1 ms, 1-cycle bus delay")
ax.legend()
ax.grid(alpha=0.3)
save(fig, "fig6_step.png")

# Fig. 9: IMC alone at two bandwidths.
fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
for ax, name, lab in zip(axs, ["fig9_imc_wc200", "fig9_imc_wc600"], ["wc = 200 rad/s", "wc = 600 rad/s"]):
    d = load(name)
    ax.plot(d["t_s"], d["y_nm"], lw=0.6, label="y (sensor)")
    ax.plot(d["t_s"], d["r_nm"], "k", lw=0.8, label="r = -35.4 sin(theta_m/50)")
    ax.set_ylabel("torque [Nm]")
    ax.set_title("Fig. 9 (ours): IMC only, " + lab)
    ax.grid(alpha=0.3)
    ax.set_xlim(0, 1.5)
axs[0].legend(loc="lower left")
axs[1].set_xlabel("t [s]")
save(fig, "fig9_imc.png")


def error_panels(names, labels, title, fname):
    fig, axs = plt.subplots(len(names), 1, figsize=(8, 1.9 * len(names) + 0.6), sharex=True)
    base = load("fig9_imc_wc200")
    for ax, name, lab in zip(axs, names, labels):
        d = load(name)
        ax.plot(rev(base), base["y_nm"] - base["r_nm"], color="0.75", lw=0.5, label="IMC only")
        ax.plot(rev(d), d["y_nm"] - d["r_nm"], lw=0.6, label=lab)
        ax.set_ylabel("y - r [Nm]")
        ax.set_ylim(-8, 8)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axs[0].set_title(title)
    axs[-1].set_xlabel("motor revolutions")
    axs[-1].set_xlim(0, 12)
    save(fig, fname)


error_panels(["fig10_conv_g3p5", "fig10_conv_g6p5"], ["conventional AFC g2 = 3.5", "conventional AFC g2 = 6.5 (guard off)"],
             "Fig. 10 (ours): conventional AFC, harmonics 2 and 4, T = 1 ms", "fig10_conventional.png")
error_panels(["fig11_dob_g100", "ours_dob_inputdist"],
             ["DOB-AFC g = 100 (paper's IMC)", "DOB-AFC g = 100, IMC for input disturbances (wc = 300)"],
             "Fig. 11 (ours): DOB-AFC, harmonics 2 and 4, T = 1 ms", "fig11_dob_afc.png")

# Convergence: ripple per half revolution.
fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
runs = [("fig9_imc_wc200", "IMC only"), ("fig10_conv_g3p5", "conventional g = 3.5"), ("fig11_dob_g100", "DOB-AFC g = 100"),
        ("ours_dob_inputdist", "DOB-AFC + input-disturbance IMC")]
for ax, h in zip(axs, [2, 4]):
    for name, lab in runs:
        s, a = windows(load(name), h, "y_true_nm")
        ax.semilogy(s, a, lw=1.0, label=lab)
    s, a = windows(load("fig9_imc_wc200"), h, "y_true_nm")
    ax.axhline(0.1 * np.mean(a[len(a) // 2:]), color="k", ls=":", lw=0.8, label="-20 dB of IMC only")
    ax.set_xlim(0, 12)
    ax.set_xlabel("motor revolutions")
    ax.set_ylabel("ripple amplitude [Nm]")
    ax.set_title("harmonic %d (true torque)" % h)
    ax.grid(alpha=0.3, which="both")
axs[0].legend(fontsize=7)
save(fig, "convergence.png")

# Fig. 12: eq. 14.
fig, axs = plt.subplots(2, 1, figsize=(8, 5.4))
a, d = load("fig12_imc"), load("fig12_dob")
axs[0].plot(a["t_s"], a["y_nm"] - a["r_nm"], color="0.6", lw=0.5, label="IMC only")
axs[0].plot(d["t_s"], d["y_nm"] - d["r_nm"], lw=0.6, label="DOB-AFC g = 100, harmonics 2 and 4")
ax2 = axs[0].twinx()
ax2.plot(d["t_s"], d["omega_m_rad_s"] / (2 * np.pi), "k--", lw=0.8)
ax2.set_ylabel("motor speed [rps] (dashed)")
axs[0].set_xlabel("t [s]")
axs[0].set_ylabel("y - r [Nm]")
axs[0].legend(loc="lower left", fontsize=8)
axs[0].set_title("Fig. 12 (ours): eq. 14 reference, variable speed, T = 1 ms")
for dd, lab, col in [(a, "IMC only", "0.5"), (d, "DOB-AFC", "C1")]:
    # Resample e uniformly in motor angle and take the spectrum in cycles per motor revolution.
    th = np.abs(dd["theta_m_rad"] - dd["theta_m_rad"][0])
    e = dd["y_nm"] - dd["r_nm"]
    grid = np.arange(0, th[-1], 2 * np.pi / 256)
    eg = np.interp(grid, th, e)
    eg = eg - eg.mean()
    spec = np.abs(np.fft.rfft(eg * np.hanning(len(eg)))) * 4 / len(eg)
    order = np.fft.rfftfreq(len(eg), d=1 / 256)
    axs[1].plot(order, spec, color=col, lw=0.8, label=lab)
axs[1].set_xlim(0, 10)
axs[1].set_xlabel("order (cycles per motor revolution)")
axs[1].set_ylabel("|E| [Nm]")
axs[1].legend()
axs[1].grid(alpha=0.3)
save(fig, "fig12_variable_speed.png")

# Claim 3: reference steps.
fig, ax = plt.subplots(figsize=(8, 3.4))
for m, lab in [("dob_afc", "DOB-AFC"), ("conventional_afc", "conventional AFC g = 3.5")]:
    w, s = load("steps_%s_without" % m), load("steps_%s_with" % m)
    ax.plot(s["t_s"], s["afc_h2_nm"] - w["afc_h2_nm"], lw=0.9, label=lab)
ax.axvspan(1.0, 1.77, color="0.9")
ax.set_xlabel("t [s] (grey: +-1.2 Nm aperiodic reference steps)")
ax.set_ylabel("change of |X_2| [Nm]")
ax.set_title("Claim 3 (ours): effect of reference steps on the 2nd-harmonic estimate")
ax.legend()
ax.grid(alpha=0.3)
ax.set_xlim(0.8, 2.0)
save(fig, "reference_steps.png")

# Speed range.
speeds = [0.5, 2, 5, 11.4, 20, 30, 40]
fig, ax = plt.subplots(figsize=(7, 3.4))
for pa, ls in [("on", "-o"), ("off", "--s")]:
    for hi, h in enumerate([2, 4]):
        red = [summary("speed_%s_pa_%s" % (v if v != 11.4 else "11.4", pa))["harmonics"][hi]["reduction_db"] for v in speeds]
        ax.plot(speeds, red, ls, label="h%d, phase advance %s" % (h, pa))
ax.axhline(0, color="k", lw=0.6)
ax.axhline(-20, color="k", ls=":", lw=0.6)
ax.set_xscale("log")
ax.set_xlabel("motor speed [rps]")
ax.set_ylabel("ripple vs IMC only [dB]")
ax.set_title("DOB-AFC g = 100 over speed (T = 1 ms, 1-cycle delay)")
ax.legend(fontsize=7)
ax.grid(alpha=0.3, which="both")
save(fig, "speed_range.png")

# Table.
print("| run | h | before [Nm] | after [Nm] | dB | converged [rev] | true-torque rev | max abs u [Nm] | guard |")
print("|---|---|---|---|---|---|---|---|---|")
for f in sorted(os.listdir(RES)):
    if not f.endswith(".json"):
        continue
    s = summary(f[:-5])
    for h in s["harmonics"]:
        def fmt(v, p=2):
            return "-" if v is None else ("%." + str(p) + "f") % v
        print("| %s | %d | %s | %s | %s | %s | %s | %.1f | %d |" % (
            f[:-5], h["order"], fmt(h["ripple_before_nm"], 3), fmt(h["ripple_after_nm"], 3), fmt(h["reduction_db"], 1),
            fmt(h["convergence_rev"], 1), fmt(h.get("convergence_rev_true_torque"), 1), s["run"]["max_abs_u_nm"],
            s["run"]["guard_events"]))
