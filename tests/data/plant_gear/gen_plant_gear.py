#!/usr/bin/python3
"""Reference data for the plant's gear effects (tests/plant/plant_gear_test.cpp).

Run from the repository root:  /usr/bin/python3 tests/data/plant_gear/gen_plant_gear.py
(SciPy 1.10 and NumPy from Debian). Every file is computed here from the equations in
docs/vdrive.md ("The gear as it is"), independently of the C++ plant: linear parts exactly with
scipy.signal.cont2discrete(method='zoh'), nonlinear parts with scipy.integrate.solve_ivp (DOP853,
rtol 1e-10) over each 1 ms cycle with the command held (zero-order hold, as the bus does).

Common set-up: the nominal P(s) = 4.83e10 / (s^4 + 998.95 s^3 + 1.22e6 s^2 + 7.28e7 s + 4.84e10),
cycle T = 1 ms, no ripple harmonics, no noise, no ADC. Row k is the state at t_k = k T, before the
command u_k of that row is applied for [t_k, t_k+1).
"""
import numpy as np
from scipy import signal
from scipy.integrate import solve_ivp

NUM = [4.83e10]
DEN = [1.0, 998.95, 1.22e6, 7.28e7, 4.84e10]
T = 1e-3
OUT = "tests/data/plant_gear/"


def write(name, header_comment, cols, data):
    with open(OUT + name, "w") as f:
        for line in header_comment.strip().splitlines():
            f.write("# " + line.strip() + "\n")
        f.write(",".join(cols) + "\n")
        for row in np.column_stack(data):
            f.write(",".join("%.12e" % v for v in row) + "\n")


def step_profile(n):
    t = np.arange(n) * T
    u = np.where(np.arange(n) < n // 2, 10.0, -5.0)
    return t, u


def zoh_sim(num, den, u_fine, h):
    a, b, c, d = signal.tf2ss(num, den)
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), h, method="zoh")
    x = np.zeros(ad.shape[0])
    y = np.zeros(len(u_fine) + 1)
    for j, uj in enumerate(u_fine):
        x = ad @ x + bd[:, 0] * uj
        y[j + 1] = (cd @ x)[0] + dd[0, 0] * uj
    return y


# ---- current loop: lag 300 Hz after a 0.2 ms dead time; output locked ----
def current_loop():
    n = 60
    t, u = step_profile(n)
    wc = 2 * np.pi * 300.0
    h = 1e-4
    sub = 10
    u_fine = np.zeros(n * sub)
    for j in range(n * sub):
        u_fine[j] = u[(j - 2) // sub] if j >= 2 else 0.0
    y = zoh_sim([NUM[0] * wc], np.polymul(DEN, [1.0, wc]), u_fine, h)[::sub][:n]
    write("current_loop.csv", """
        current loop: bandwidth_hz 300, delay_s 2e-4 (two 0.1 ms sub-steps); load locked.
        y = P(s) wc/(s + wc) applied to u delayed by 0.2 ms; exact ZOH on a 0.1 ms grid.""",
          ["t_s", "u_nm", "y_nm"], [t, u, y])


# ---- sensor: first-order low-pass 100 Hz, offset and gain drift ----
def sensor():
    n = 100
    t, u = step_profile(n)
    ws = 2 * np.pi * 100.0
    lp = zoh_sim([NUM[0] * ws], np.polymul(DEN, [1.0, ws]), u, T)[:n]
    y = zoh_sim(NUM, DEN, u, T)[:n]
    tau = 0.05
    g = 0.02 * (1 - np.exp(-t / tau))
    o = 0.5 + 1.0 * (1 - np.exp(-t / tau))
    ys = (1 + g) * lp + o
    write("sensor.csv", """
        sensor: lowpass_hz 100, offset_nm 0.5, offset_drift_nm 1.0, gain_drift 0.02, drift_time_s 0.05;
        load locked. y_sensor = (1 + g(t)) LPF(P u) + o(t), exact ZOH at 1 ms.""",
          ["t_s", "u_nm", "y_nm", "y_sensor_nm"], [t, u, y, ys])


def split_mode():
    """P = P_r * wn1^2/(s^2 + 2 z1 wn1 s + wn1^2): the lowest complex pole pair split off."""
    r = np.roots(DEN)
    cpl = [p for p in r if p.imag > 1e-9]
    p0 = min(cpl, key=abs)
    wn1 = abs(p0)
    z1 = -p0.real / wn1
    rest = [p for p in r if abs(p - p0) > 1e-6 and abs(p - np.conj(p0)) > 1e-6]
    den_r = np.real(np.poly(rest)) * DEN[0] * wn1 ** 2
    a, b, c, d = signal.tf2ss(NUM, den_r)
    return wn1, z1, a, b[:, 0], c[0], d[0, 0]


def spring_table(K, Tb, kref):
    th1 = Tb[0] / K[0]
    th2 = th1 + (Tb[1] - Tb[0]) / K[1]
    big = 10.0
    tw = np.array([-th2 - big, -th2, -th1, 0.0, th1, th2, th2 + big])
    tq = np.array([-Tb[1] - K[2] * big, -Tb[1], -Tb[0], 0.0, Tb[0], Tb[1], Tb[1] + K[2] * big])
    # phi = kref * twist
    return lambda phi: np.interp(phi / kref, tw, tq)


def compliance_run(hyst, hyst_twist, name, comment):
    K = [3.1e4, 5.0e4, 5.7e4]
    Tb = [7.0, 25.0]
    kref = K[2]
    kappa = spring_table(K, Tb, kref)
    wn1, z1, a, b, c, d = split_mode()
    nr = a.shape[0]
    n = 300
    t = np.arange(n) * T
    u = 20.0 * np.sin(2 * np.pi * 5.0 * t) + np.where(t >= 0.1, 15.0, 0.0)
    rate = hyst / (hyst_twist * kref) if hyst > 0 else 0.0

    def f(_, s, uk):
        xr = s[:nr]
        phi, dphi, th = s[nr], s[nr + 1], s[nr + 2]
        v = c @ xr + d * uk
        ts = kappa(phi) + th
        dth = rate * (dphi - abs(dphi) * th / hyst) if hyst > 0 else 0.0
        return np.concatenate([a @ xr + b * uk, [dphi, wn1 ** 2 * (v - ts) - 2 * z1 * wn1 * dphi, dth]])

    s = np.zeros(nr + 3)
    y = np.zeros(n)
    phi = np.zeros(n)
    for k in range(n):
        y[k] = kappa(s[nr]) + s[nr + 2]
        phi[k] = s[nr]
        sol = solve_ivp(f, (0, T), s, args=(u[k],), method="DOP853", rtol=1e-10, atol=1e-12)
        s = sol.y[:, -1]
    write(name, comment, ["t_s", "u_nm", "y_nm", "phi_nm"], [t, u, y, phi])


def compliance():
    compliance_run(0.0, 1e-4, "compliance.csv", """
        compliance: stiffness_nm_per_rad [3.1e4, 5.0e4, 5.7e4], torque_breaks_nm [7, 25] (K_ref = K3);
        load locked; u = 20 sin(2 pi 5 t) + 15 (t >= 0.1 s). P_r(s) (the second pole pair) and the
        torsional mode phi'' = wn1^2 (v - kappa(phi)) - 2 z1 wn1 phi', kappa by np.interp on the
        torque-twist table; solve_ivp DOP853 per cycle.""")


def hysteresis():
    compliance_run(1.5, 1e-4, "hysteresis.csv", """
        compliance as compliance.csv plus hysteresis_nm 1.5, hysteresis_twist_rad 1e-4 (Dahl:
        th' = (H / (twist K_ref)) (phi' - |phi'| th / H)); same input; solve_ivp DOP853 per cycle.""")


# ---- motor friction (LuGre), free load ----
def friction():
    N = 50.0
    J = 1.0
    Fc, Fs, ws, bm, s0, s1 = 0.8, 1.2, 2 * np.pi * 0.3, 0.001, 20.0, 0.5
    a, b, c, d = signal.tf2ss(NUM, DEN)
    b = b[:, 0]
    c = c[0]
    nx = a.shape[0]
    n = 3000
    t = np.arange(n) * T
    u = 3.0 * np.sin(2 * np.pi * 0.5 * t)

    def f(_, s, uk):
        x = s[:nx]
        wl, z = s[nx + 1], s[nx + 2]
        wm = N * wl
        g = Fc + (Fs - Fc) * np.exp(-(wm / ws) ** 2)
        zd = wm - s0 * abs(wm) * z / g
        F = s0 * z + s1 * zd + bm * wm
        w = uk - F
        y = c @ x
        return np.concatenate([a @ x + b * w, [wl, y / J, zd]])

    s = np.zeros(nx + 3)
    y = np.zeros(n)
    wl = np.zeros(n)
    for k in range(n):
        y[k] = c @ s[:nx]
        wl[k] = s[nx + 1]
        sol = solve_ivp(f, (0, T), s, args=(u[k],), method="DOP853", rtol=1e-10, atol=1e-13)
        s = sol.y[:, -1]
    write("friction.csv", """
        friction: coulomb_nm 0.8, static_nm 1.2, stribeck_speed_rps 0.3, viscous_nm_s_per_rad 0.001,
        bristle_stiffness_nm_per_rad 20, bristle_damping_nm_s_per_rad 0.5 (LuGre on the motor speed
        N w_load); load free: inertia 1, gear 50, no gravity, initial speed 0; u = 3 sin(2 pi 0.5 t).
        w = u - F into P(s); J w_load' = y. solve_ivp DOP853 per cycle.""",
          ["t_s", "u_nm", "y_nm", "omega_load_rad_s"], [t, u, y, wl])


# ---- transmission-error ripple growing with torque, free load ----
def transmission_error():
    N = 50.0
    J = 100.0
    tref, p = 35.0, 1.5
    hs = [(2, 0.1, 0.4, 0.3), (4, 0.05, 0.15, -0.7)]
    a, b, c, d = signal.tf2ss(NUM, DEN)
    b = b[:, 0]
    c = c[0]
    nx = a.shape[0]
    n = 500
    t = np.arange(n) * T
    u = 20.0 + 10.0 * np.sin(2 * np.pi * 2.0 * t)

    def dte(theta_m, y):
        load = (abs(y) / tref) ** p
        return sum((a0 + c0 * load) * np.cos(h * theta_m + ph) for h, a0, c0, ph in hs)

    def f(_, s, uk):
        x = s[:nx]
        thl, wl = s[nx], s[nx + 1]
        y = c @ x
        w = uk + dte(N * thl, y)
        return np.concatenate([a @ x + b * w, [wl, y / J]])

    s = np.zeros(nx + 2)
    s[nx + 1] = 5.0 * 2 * np.pi / N
    y = np.zeros(n)
    th = np.zeros(n)
    for k in range(n):
        y[k] = c @ s[:nx]
        th[k] = N * s[nx]
        sol = solve_ivp(f, (0, T), s, args=(u[k],), method="DOP853", rtol=1e-10, atol=1e-12)
        s = sol.y[:, -1]
    write("transmission_error.csv", """
        transmission_error: torque_ref_nm 35, exponent 1.5, harmonics (order, amplitude_nm, torque_gain,
        phase_rad) (2, 0.1, 0.4, 0.3), (4, 0.05, 0.15, -0.7); load free: inertia 100, gear 50, no gravity,
        initial speed 5 rps; u = 20 + 10 sin(2 pi 2 t). w = u + d_te(theta_m, |y|). solve_ivp per cycle.""",
          ["t_s", "u_nm", "y_nm", "theta_m_rad"], [t, u, y, th])


if __name__ == "__main__":
    current_loop()
    sensor()
    compliance()
    hysteresis()
    friction()
    transmission_error()
