"""Shared pieces of the peer benchmark: data loading, the peers' identification calls,
simulation with a least-squares initial state, fit %, pole errors.

Validation fit (the definition hankel must reproduce)
-----------------------------------------------------
Given a discrete model (A, B, C, D) and validation data u[k], y[k], k = 0..N-1 (the validation
part only, raw values, no detrending unless a case says so):

1. y0[k] = simulated output with x[0] = 0:  x[k+1] = A x[k] + B u[k],  y0[k] = C x[k] + D u[k].
2. Free-response matrix Phi (N*l x n): block row k is C A^k.
3. x0 = argmin_x || vec(y - y0) - Phi x ||_2  (ordinary least squares over ALL validation
   samples and all outputs jointly, unweighted; numpy.linalg.lstsq, SVD-based, default rcond).
4. yhat = y0 + Phi x0.
5. fit_j = 100 * (1 - ||y_j - yhat_j||_2 / ||y_j - mean(y_j)||_2) per output j, where mean is
   the mean of y_j over the validation part.

This is the same least-squares problem SLICOT's IB01CD solves for x0 when B, D are given
(COMUSE='U', JOBX0='X'); `x0_ib01cd` below is used as a cross-check.
"""

from __future__ import annotations

import math
import time

import numpy as np

# ---------------------------------------------------------------- models


def is_stable(a: np.ndarray) -> bool:
    if a.size == 0:
        return True
    return bool(np.max(np.abs(np.linalg.eigvals(a))) < 1.0)


def spectral_radius(a: np.ndarray) -> float:
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def simulate(a, b, c, d, u, x0=None):
    """Discrete simulation, u is N x m; returns N x l."""
    n = a.shape[0]
    N = u.shape[0]
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=float)
    # state sequence first (the loop), then the output in one product
    bu = u @ b.T  # N x n
    xs = np.empty((N, n))
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N):
            xs[k] = x
            x = a @ x + bu[k]
        return xs @ c.T + u @ d.T


def free_response(a, c, N):
    """Phi with block row k = C A^k, shape (N, l, n)."""
    n = a.shape[0]
    l_ = c.shape[0]
    phi = np.empty((N, l_, n))
    m = c.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N):
            phi[k] = m
            m = m @ a
    return phi


def x0_least_squares(a, b, c, d, u, y):
    """x0 minimising the simulation error over all samples (see module doc)."""
    y0 = simulate(a, b, c, d, u)
    phi = free_response(a, c, u.shape[0])
    n = a.shape[0]
    lhs = phi.reshape(-1, n)
    rhs = (y - y0).reshape(-1)
    if not (np.all(np.isfinite(lhs)) and np.all(np.isfinite(rhs))):
        return None, y0, phi
    x0, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return x0, y0, phi


def fit_percent(y, yhat):
    out = []
    for j in range(y.shape[1]):
        den = np.linalg.norm(y[:, j] - y[:, j].mean())
        num = np.linalg.norm(y[:, j] - yhat[:, j])
        f = 100.0 * (1.0 - num / den)
        out.append(float(f) if math.isfinite(f) else None)
    return out


def validation_fit(a, b, c, d, u, y):
    """Per-output fit % with the least-squares x0 (module doc). None where the simulation diverges."""
    x0, y0, phi = x0_least_squares(a, b, c, d, u, y)
    if x0 is None:
        return [None] * y.shape[1], None
    yhat = y0 + np.einsum("kln,n->kl", phi, x0)
    return fit_percent(y, yhat), x0


def x0_ib01cd(a, b, c, d, u, y):
    """SLICOT's IB01CD with the given B, D (COMUSE='U'): the x0 of the same least-squares problem."""
    import ctrlsys

    n = a.shape[0]
    m = u.shape[1]
    l_ = y.shape[1]
    x0, *_rest, iwarn, info = ctrlsys.ib01cd(
        "X", "U", "D", n, m, l_,
        np.array(a, order="F", copy=True), np.array(b, order="F", copy=True),
        np.array(c, order="F", copy=True), np.array(d, order="F", copy=True),
        np.array(u, dtype=float, order="F", copy=True), np.array(y, dtype=float, order="F", copy=True), 0.0,
    )
    return np.asarray(x0), info


def pole_errors(est, true):
    """|p_est - p_true| per pole after one-to-one matching (Hungarian on |difference|), or None."""
    from scipy.optimize import linear_sum_assignment

    est = np.asarray(est, dtype=complex)
    true = np.asarray(true, dtype=complex)
    if est.size != true.size:
        return None
    cost = np.abs(est[:, None] - true[None, :])
    r, c = linear_sum_assignment(cost)
    return cost[r, c]


def max_pole_error(est, true):
    """Largest |p_est - p_true| after matching the poles one-to-one (Hungarian on |difference|)."""
    from scipy.optimize import linear_sum_assignment

    est = np.asarray(est, dtype=complex)
    true = np.asarray(true, dtype=complex)
    if est.size != true.size:
        return None
    cost = np.abs(est[:, None] - true[None, :])
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


# ---------------------------------------------------------------- peers
# Each returns (A, B, C, D) and is the identification call only (what gets timed).


def slicot_identify(u, y, n, s, variant="moesp"):
    """SLICOT via ctrlsys.

    variant:
      moesp    IB01AD(METH='M', ALG='C', JOBD='M') + IB01BD(METH='M', JOB='A')
      combined IB01AD(METH='M', ALG='C', JOBD='N') + IB01BD(METH='C')  (A,C by MOESP, B,D by N4SID;
               SLICOT's own IB01BD example)
      n4sid    IB01AD(METH='N', ALG='C') + IB01BD(METH='N')
      moesp_cd IB01AD(METH='M') + IB01BD(JOB='C') for A,C, then IB01CD(COMUSE='C', JOB='D') for B, D
               by least squares on the simulation error (x0 estimated jointly)
    """
    import ctrlsys

    # fresh copies: ctrlsys' IB01CD overwrites its U argument in place
    uf = np.array(u, dtype=float, order="F", copy=True)
    yf = np.array(y, dtype=float, order="F", copy=True)
    m = u.shape[1]
    l_ = y.shape[1]
    N = u.shape[0]
    meth_ad = "N" if variant == "n4sid" else "M"
    jobd = "M" if variant == "moesp" else "N"
    nest, r, sv, iwarn, info = ctrlsys.ib01ad(
        meth_ad, "C", jobd, "O", "N", "N", s, m, l_, uf, yf, 0.0, -1.0
    )
    if info != 0:
        raise RuntimeError(f"IB01AD info={info}")
    meth_bd = {"moesp": "M", "combined": "C", "n4sid": "N", "moesp_cd": "M"}[variant]
    job = "C" if variant == "moesp_cd" else "A"
    out = ctrlsys.ib01bd(meth_bd, job, "N", s, n, m, l_, N, r, 0.0)
    a, c, b, d = out[0], out[1], out[2], out[3]
    info = out[-1]
    if info != 0:
        raise RuntimeError(f"IB01BD info={info}")
    a = np.array(a)
    c = np.array(c)
    if variant == "moesp_cd":
        bz = np.zeros((n, m), order="F")
        dz = np.zeros((l_, m), order="F")
        x0, b, d, _v, _rc, iw, info = ctrlsys.ib01cd(
            "X", "C", "D", n, m, l_, np.array(a, order="F", copy=True), bz,
            np.array(c, order="F", copy=True), dz, uf, yf, 0.0,
        )
        if info != 0:
            raise RuntimeError(f"IB01CD info={info}")
    return a, np.array(b).reshape(n, m), c, np.array(d).reshape(l_, m), np.asarray(sv)


def sippy_identify(u, y, n, s, method="N4SID"):
    """SIPPY's OLSims (N4SID / MOESP / CVA), future = past horizon f = s, fixed order n, D estimated
    (SS_D_required=True, since SIPPY's default forces D = 0), no centering."""
    import contextlib
    import io

    from sippy_unipi import system_identification

    with contextlib.redirect_stdout(io.StringIO()):
        mod = system_identification(
            y.T, u.T, method, SS_fixed_order=n, SS_f=s, SS_p=s, SS_D_required=True, centering="None"
        )
    return np.array(mod.A), np.array(mod.B), np.array(mod.C), np.array(mod.D), None


def nfoursid_identify(u, y, n, s):
    """nfoursid (PO-MOESP by QR of the Hankel matrix), num_block_rows = s."""
    import pandas as pd
    from nfoursid.nfoursid import NFourSID

    m = u.shape[1]
    l_ = y.shape[1]
    cols_u = [f"u{i + 1}" for i in range(m)]
    cols_y = [f"y{i + 1}" for i in range(l_)]
    df = pd.DataFrame(np.hstack([u, y]), columns=cols_u + cols_y)
    nf = NFourSID(df, output_columns=cols_y, input_columns=cols_u, num_block_rows=s)
    nf.subspace_identification()
    ss, _cov = nf.system_identification(rank=n)
    return np.array(ss.a), np.array(ss.b), np.array(ss.c), np.array(ss.d), None


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t


def machine_info():
    import datetime
    import os
    import platform
    import subprocess

    model = "unknown"
    try:
        txt = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in txt.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "python": platform.python_version(),
    }


def peer_versions():
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for p in ["ctrlsys", "slicot", "sippy_unipi", "nfoursid", "control", "slycot", "scipy", "numpy"]:
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = None
    return out
