"""The flapper's nonlinear equation of motion in Python, integrated with SciPy's solve_ivp, beside
`hankel simulate`.

Equation (DESIGN.md, physics notes), one degree of freedom x (actuator tip), wing angle phi = g(x):

    (m_a + J g'(x)^2) x'' + J g'(x) g''(x) x'^2 + k_a x + k_t g(x) g'(x) + g'(x) r_cp F_D = F_a(t)
    F_D = 1/2 rho beta C_D(alpha) phidot |phidot|,   phidot = g'(x) x'
    C_D(alpha) = 1.92 - 1.55 cos(2.04 alpha - 9.82 deg)   (alpha in degrees; Dickinson et al. 1999)
    F_a(t) = F_b V(t) / V_b                                (blocked force F_b at V_b volts)

g is the fourbar of eq. 2 written with atan2 (L_y - x changes sign inside the stroke), shifted so
g(0) = 0 (eq. 2 as printed gives g(0) = 3e-4 rad for the stated geometry); g', g'' by central
differences. alpha is held at the operating value alpha_0 (no pitch dynamics here). Parameters
from data/hmf-2011.json (Table I and the stated fourbar; T is not used by the nonlinear model).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def load_params(path=None):
    path = Path(path or ROOT / "data" / "hmf-2011.json")
    p = json.loads(path.read_text())["physical"]
    return {k: v["value"] for k, v in p.items()}


def fourbar(p):
    l1, l2, l3, l4 = p["fourbar_l1"], p["fourbar_l2"], p["fourbar_l3"], p["fourbar_l4"]
    ly = l1 + l2 - l4
    c1 = l3**2 + (l2 - l4) ** 2 - l1**2 + l3**2  # eq. 4 as printed
    c2 = 2.0 * math.sqrt(l3**2 + (l2 - l4) ** 2)
    off = math.atan2(l2 - l4, l3) - math.pi / 2

    def raw(x):
        w = ly - x
        arg = (w * w + c1) / (c2 * math.sqrt(l3 * l3 + w * w))
        arg = min(1.0, max(-1.0, arg))
        return math.acos(arg) + math.atan2(l3, w) + off

    g0 = raw(0.0)
    return lambda x: raw(x) - g0


def drag_coefficient(alpha_rad):
    a = math.degrees(alpha_rad)
    return 1.92 - 1.55 * math.cos(math.radians(2.04 * a - 9.82))


def make_rhs(p, voltage):
    g = fourbar(p)
    ma, ka, jw, kt, rcp = p["actuator_mass"], p["actuator_stiffness"], p["wing_inertia"], p["flexure_stiffness"], p["r_cp"]
    rho, beta = p["air_density"], p["wing_coefficient"]
    cd = drag_coefficient(p["operating_alpha"])
    fb_per_v = p["blocked_force"] / p["blocked_force_voltage"]
    h1 = 1e-8
    h2 = 1e-6

    def rhs(t, s):
        x, v = s
        gx = g(x)
        g1 = (g(x + h1) - g(x - h1)) / (2 * h1)
        g2 = (g(x + h2) - 2 * gx + g(x - h2)) / (h2 * h2)
        phidot = g1 * v
        fd = 0.5 * rho * beta * cd * phidot * abs(phidot)
        f = fb_per_v * voltage(t)
        acc = (f - jw * g1 * g2 * v * v - ka * x - kt * gx * g1 - g1 * rcp * fd) / (ma + jw * g1 * g1)
        return [v, acc]

    return rhs, g


def simulate(p, freq_hz=100.0, amplitude_v=100.0, duration_s=0.5, fs=10_000.0, method="DOP853", rtol=1e-9,
             initial=(0.0, 0.0), voltage=None):
    """Integrate from `initial` (x, x'); the drive is a sine of `amplitude_v` volts at the actuator,
    or `voltage(t)` if given."""
    from scipy.integrate import solve_ivp

    if voltage is None:
        def voltage(t):
            return amplitude_v * math.sin(2 * math.pi * freq_hz * t)

    rhs, g = make_rhs(p, voltage)
    t_eval = np.arange(int(round(duration_s * fs)) + 1) / fs
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), list(initial), method=method, t_eval=t_eval, rtol=rtol, atol=1e-12)
    phi = np.array([g(x) for x in sol.y[0]])
    return t_eval, sol.y[0], phi, sol.nfev


def bench(work, limit, quick=False):
    """Time SciPy's solve_ivp on the flapper equations beside `hankel simulate`.

    hankel simulate runs first (preset hmf-2011, its default sine, 1 V at the D/A); when it works,
    the SciPy model is driven by the actuator voltage hankel logged (column `voltage`, linear
    interpolation), so both integrate the same drive; x_true of the log is compared with SciPy's x.
    hankel's plant also has the compliant mount, the amplifier and the quasi-static wing pitch, so
    a difference measures the models' difference, not only integration error. Otherwise: a 100 Hz,
    100 V sine at the actuator."""
    import hankel_cli

    p = load_params()
    cfg = dict(freq_hz=100.0, amplitude_v=100.0, duration_s=0.2 if quick else 1.0, fs=10_000.0,
               hankel_da_amplitude_v=1.0)
    entry = {"case": "flapper", "settings": cfg, "peers": {}}
    log_csv = Path(work) / "flapper_hankel.csv"
    args = ["simulate", "--preset", "hmf-2011", "--excitation", "sine", "--amplitude", str(cfg["hankel_da_amplitude_v"]),
            "--duration", str(cfg["duration_s"]), "--fs", str(cfg["fs"]), "--seed", "1", "--out", str(log_csv),
            "--json"]
    walls = []
    h = None
    for _ in range(3):
        h = hankel_cli.run(args, limit)
        if h["status"] != "ok":
            break
        walls.append(h["wall_s"])
    drive = None
    x_hankel = None
    if h["status"] == "ok":
        entry["hankel"] = {"status": "ok", "wall_s": float(np.median(walls)), "runs": len(walls),
                           "time_s": hankel_cli.timing_seconds(h.get("json"))}
        try:
            import pandas as pd

            df = pd.read_csv(log_csv)
            tl = df["t"].to_numpy(float)
            vl = df["voltage"].to_numpy(float)
            x_hankel = df["x_true"].to_numpy(float)
            entry["hankel"]["x_peak_um_last_10pct"] = float(1e6 * np.max(np.abs(x_hankel[-len(x_hankel) // 10:])))
            entry["hankel"]["phi_peak_deg_last_10pct"] = float(
                np.degrees(np.max(np.abs(df["phi_true"].to_numpy(float)[-len(x_hankel) // 10:]))))

            from scipy.interpolate import CubicSpline

            # a smooth interpolant: a piecewise-linear drive has a kink at every sample, which makes
            # the adaptive integrators reject steps
            spline = CubicSpline(tl, vl)

            def drive(t, spline=spline):
                return float(spline(t))

            entry["drive"] = "the actuator voltage logged by hankel simulate (cubic spline)"
        except Exception as e:
            entry["hankel"]["message"] = f"cannot read {log_csv}: {e}"
    else:
        entry["hankel"] = {"status": h["status"], "message": h.get("message")}
    if drive is None:
        entry["drive"] = f"sine {cfg['freq_hz']} Hz, {cfg['amplitude_v']} V at the actuator"
    ref = None
    for method, rtol in (("DOP853", 1e-10), ("RK45", 1e-6), ("LSODA", 1e-6)):
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            t, x, phi, nfev = simulate(p, method=method, rtol=rtol, voltage=drive,
                                       **{k: cfg[k] for k in ("freq_hz", "amplitude_v", "duration_s", "fs")})
            times.append(time.perf_counter() - t0)
        if ref is None:
            ref = (t, x, phi)
        tail = max(1, len(x) // 10)
        rec = {"status": "ok", "time_s": float(np.median(times)), "runs": 3, "nfev": int(nfev), "rtol": rtol,
               "x_peak_um_last_10pct": float(1e6 * np.max(np.abs(x[-tail:]))),
               "phi_peak_deg_last_10pct": float(np.degrees(np.max(np.abs(phi[-tail:])))),
               "max_abs_x_diff_vs_DOP853_um": float(1e6 * np.max(np.abs(x - ref[1])))}
        if x_hankel is not None:
            k = min(len(x), len(x_hankel))
            rec["max_abs_x_diff_vs_hankel_um"] = float(1e6 * np.max(np.abs(x[:k] - x_hankel[:k])))
        ht = entry["hankel"].get("time_s") or entry["hankel"].get("wall_s")
        if ht:
            rec["ratio_to_hankel"] = rec["time_s"] / ht
        entry["peers"][f"scipy:solve_ivp({method})"] = rec
    entry["summary_md"] = summary_md(entry)
    return entry


def summary_md(entry):
    def f(v):
        return "—" if v is None else f"{v:.4g}"

    rows = ["| who | t s | wall s | ratio | x peak µm (last 10 %) | φ peak ° | max abs x diff vs hankel µm | note |",
            "|---|---:|---:|---:|---:|---:|---:|---|"]
    for who, r in [("hankel simulate", entry["hankel"])] + list(entry["peers"].items()):
        if r["status"] != "ok":
            rows.append(f"| {who} | {r['status']} ({str(r.get('message')).replace('|', '/')}) | | | | | | |")
            continue
        note = f"nfev {r['nfev']}, rtol {r['rtol']}" if "nfev" in r else ""
        rows.append(f"| {who} | {f(r.get('time_s'))} | {f(r.get('wall_s'))} | {f(r.get('ratio_to_hankel'))} | "
                    f"{f(r.get('x_peak_um_last_10pct'))} | {f(r.get('phi_peak_deg_last_10pct'))} | "
                    f"{f(r.get('max_abs_x_diff_vs_hankel_um'))} | {note} |")
    st = entry["settings"]
    return (f"Drive: {entry.get('drive')}; {st['duration_s']} s, output at {st['fs']:.0f} Hz, from rest. SciPy "
            "side: the DESIGN.md equation of motion (fourbar, quadratic drag at alpha_0, no mount, no amplifier), "
            "parameters data/hmf-2011.json.\n\n" + "\n".join(rows))


if __name__ == "__main__":
    p = load_params()
    g = fourbar(p)
    for xu in (-250, -100, 0, 100, 250):
        print(f"x = {xu:5d} um  phi = {math.degrees(g(xu * 1e-6)):8.3f} deg")
    t0 = time.perf_counter()
    t, x, phi, nfev = simulate(p, duration_s=0.2)
    print(f"0.2 s in {time.perf_counter() - t0:.2f} s, nfev {nfev}, x peak {1e6 * np.abs(x[-100:]).max():.1f} um, "
          f"phi peak {np.degrees(np.abs(phi[-100:]).max()):.2f} deg")
