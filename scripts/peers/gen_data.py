"""Synthetic test data: random stable discrete systems with known poles (fixed seeds).

For each case it writes, in the data folder:
  CASE.csv          estimation record, header u1,...,um,y1,...,yl
  CASE.val.csv      validation record (same system, another input and noise realisation)
  CASE.truth.json   the true system as `hankel-model/1` plus "poles" ([re, im] pairs), seed, noise

System: A = T blockdiag(modal 2x2 blocks r[cos t, sin t; -sin t, cos t], real poles) T^-1 with a
random well-conditioned T; B, C, D standard normal. Input: standard normal white noise. Output
noise: y = y_clean + noise * std(y_clean) * e (per output), e standard normal white.
(The issue wants hankel itself to generate this data; until it has a command, this is the generator.)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FS = 1000.0


def random_poles(rng, n, rmin, rmax):
    """n poles: complex pairs (and one real pole if n is odd), radii in [rmin, rmax]."""
    poles = []
    for _ in range(n // 2):
        r = rng.uniform(rmin, rmax)
        t = rng.uniform(0.05, 0.95) * np.pi
        poles += [r * np.exp(1j * t), r * np.exp(-1j * t)]
    if n % 2:
        poles.append(complex(rng.uniform(rmin, rmax)))
    return np.array(poles)


def system_from_poles(rng, poles, m, l_):
    n = len(poles)
    am = np.zeros((n, n))
    i = 0
    k = 0
    while k < n:
        p = poles[k]
        if abs(p.imag) > 0:
            am[i : i + 2, i : i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
            i += 2
            k += 2
        else:
            am[i, i] = p.real
            i += 1
            k += 1
    # well-conditioned similarity: orthogonal times mild diagonal scaling
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    t = q @ np.diag(rng.uniform(0.5, 2.0, n))
    a = t @ am @ np.linalg.inv(t)
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((l_, n))
    d = rng.standard_normal((l_, m))
    return a, b, c, d


def simulate_fast(a, b, c, d, u):
    """x[k+1] = A x[k] + B u[k], y = C x + D u, via scipy.signal.dlsim (C loop)."""
    from scipy.signal import dlsim

    _, y, _ = dlsim((a, b, c, d, 1.0), u)
    return np.atleast_2d(y.T).T if y.ndim == 1 else y


def write_csv(path, u, y):
    m = u.shape[1]
    l_ = y.shape[1]
    header = ",".join([f"u{i + 1}" for i in range(m)] + [f"y{i + 1}" for i in range(l_)])
    np.savetxt(path, np.hstack([u, y]), delimiter=",", header=header, comments="", fmt="%.12e")


def record(rng, a, b, c, d, N, noise):
    m = b.shape[1]
    u = rng.standard_normal((N, m))
    y = simulate_fast(a, b, c, d, u)
    if noise > 0:
        y = y + noise * y.std(axis=0) * rng.standard_normal(y.shape)
    return u, y


def model_json(a, b, c, d):
    m = b.shape[1]
    l_ = c.shape[0]
    return {
        "format": "hankel-model/1",
        "dt": 1.0 / FS,
        "a": a.tolist(), "b": b.tolist(), "c": c.tolist(), "d": d.tolist(),
        "inputs": [f"u{i + 1}" for i in range(m)],
        "outputs": [f"y{i + 1}" for i in range(l_)],
    }


def generate(name, seed, n, m, l_, N, noise, out_dir, n_val=10_000, rmin=0.5, rmax=0.95):
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    truth_path = out_dir / f"{name}.truth.json"
    csv = out_dir / f"{name}.csv"
    val = out_dir / f"{name}.val.csv"
    spec = dict(seed=seed, n=n, m=m, l=l_, N=N, noise=noise, n_val=n_val, rmin=rmin, rmax=rmax)
    if truth_path.exists() and csv.exists() and val.exists():
        old = json.loads(truth_path.read_text())
        if old.get("spec") == spec:
            return csv, val, truth_path
    rng = np.random.default_rng(seed)
    poles = random_poles(rng, n, rmin, rmax)
    a, b, c, d = system_from_poles(rng, poles, m, l_)
    u, y = record(rng, a, b, c, d, N, noise)
    write_csv(csv, u, y)
    uv, yv = record(rng, a, b, c, d, n_val, noise)
    write_csv(val, uv, yv)
    truth = model_json(a, b, c, d)
    truth["poles"] = [[float(p.real), float(p.imag)] for p in poles]
    truth["spec"] = spec
    truth_path.write_text(json.dumps(truth) + "\n")
    return csv, val, truth_path


def load_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    import pandas as pd

    data = pd.read_csv(path).to_numpy(dtype=float)
    ui = [i for i, h in enumerate(header) if h.startswith("u")]
    yi = [i for i, h in enumerate(header) if h.startswith("y")]
    return np.ascontiguousarray(data[:, ui]), np.ascontiguousarray(data[:, yi])
