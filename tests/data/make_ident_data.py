#!/usr/bin/python3
"""Reference sampled frequency responses for the identification fit tests (tests/ident).

For each plant below, the exact ZOH discretisation at T = 1 ms (scipy.signal.cont2discrete,
method='zoh', on a state-space realisation) is evaluated at the default multisine lines
(f_k = k / (N T), N = 2000, k = 4 .. 500, i.e. 2 .. 250 Hz) and multiplied by z^-1 (the CAN loop's
one-cycle latch delay). Two files are written:
  ident-frf.csv    plant,noise,bin,f_hz,h_re,h_im,h_std   (noise = 0: exact; 1: seeded complex noise,
                   std 0.005|H| + 2e-4 per line, h_std = that std)
  ident-truth.csv  plant,wn1_rad_s,zeta1,wn2_rad_s,zeta2,dc_gain
Run from the repository root: /usr/bin/python3 tests/data/make_ident_data.py
"""
import numpy as np
import scipy
from scipy import signal

T = 1e-3
N = 2000
BINS = np.arange(4, 501)
NUM0 = np.array([4.83e10])
DEN0 = np.array([1.0, 998.95, 1.22e6, 7.28e7, 4.84e10])


def pairs(den):
    p = np.roots(den)
    up = sorted([x for x in p if x.imag > 0], key=abs)
    return [(abs(x), -x.real / abs(x)) for x in up]


def scaled(wn1_scale=1.0, zeta1_scale=1.0, gain_scale=1.0):
    (w1, z1), (w2, z2) = pairs(DEN0)
    w1 *= wn1_scale
    z1 *= zeta1_scale
    den = np.real(np.polymul([1.0, 2 * z1 * w1, w1 * w1], [1.0, 2 * z2 * w2, w2 * w2]))
    num = NUM0 * den[-1] / DEN0[-1] * gain_scale  # DC gain kept (times gain_scale)
    return num, den


PLANTS = {
    "nominal": scaled(),
    "resonance_x0.7": scaled(wn1_scale=0.7),
    "resonance_x1.3": scaled(wn1_scale=1.3),
    "damping_x0.5": scaled(zeta1_scale=0.5),
    "damping_x2": scaled(zeta1_scale=2.0),
    "dc_gain_x0.8": scaled(gain_scale=0.8),
}


def sampled(num, den):
    a, b, c, d = signal.tf2ss(num, den)
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), T, method="zoh")
    f = BINS / (N * T)
    z = np.exp(1j * 2 * np.pi * f * T)
    h = np.array([(cd @ np.linalg.solve(zz * np.eye(len(ad)) - ad, bd))[0, 0] + dd[0, 0] for zz in z])
    return f, h / z  # one-cycle delay


def main():
    rng = np.random.default_rng(20261218)
    with open("tests/data/ident-frf.csv", "w") as fo:
        fo.write("# ZOH (scipy %s cont2discrete) x z^-1 at T = 1 ms, see make_ident_data.py\n" % scipy.__version__)
        fo.write("plant,noise,bin,f_hz,h_re,h_im,h_std\n")
        for name, (num, den) in PLANTS.items():
            f, h = sampled(num, den)
            for noisy in (0, 1):
                if noisy:
                    sd = 0.005 * np.abs(h) + 2e-4
                    hn = h + sd * (rng.standard_normal(len(h)) + 1j * rng.standard_normal(len(h))) / np.sqrt(2)
                else:
                    sd = np.zeros(len(h))
                    hn = h
                for k, fk, hk, sk in zip(BINS, f, hn, sd):
                    fo.write("%s,%d,%d,%.17g,%.17g,%.17g,%.17g\n" % (name, noisy, k, fk, hk.real, hk.imag, sk))
    with open("tests/data/ident-truth.csv", "w") as fo:
        fo.write("plant,wn1_rad_s,zeta1,wn2_rad_s,zeta2,dc_gain\n")
        for name, (num, den) in PLANTS.items():
            (w1, z1), (w2, z2) = pairs(den)
            fo.write("%s,%.17g,%.17g,%.17g,%.17g,%.17g\n" % (name, w1, z1, w2, z2, num[-1] / den[-1]))


if __name__ == "__main__":
    main()
