#!/usr/bin/env python3
"""Reference Hankel singular values of large random models, for lti's tests.

For each order N the model is the one `hankel random-model --states N --seed 1` writes (the hankel
binary makes it, so the reference is for exactly the model a user gets). Its Hankel singular values
are computed twice, by code nobody on the project wrote:

1. SLICOT AB09AD (the `slicot` package from PyPI, which is `ctrlsys`): DICO='D', JOB='B' (square-root
   balance & truncate), EQUIL='N', ORDSEL='F', NR=10, TOL=0. AB09AD computes the Cholesky factors of
   both Gramians by Hammarling's method (SB03OU) from one real Schur form and the singular values of
   their product: the same mathematics as lti, in LAPACK's and SLICOT's implementation.
2. SciPy, as an independent second check: P and Q from `scipy.linalg.solve_discrete_lyapunov`
   (bilinear transformation + Bartels-Stewart), square roots from symmetric eigendecompositions
   (negative rounding-level eigenvalues set to zero), and the singular values of Lo^T Lc. Only the
   leading values are meaningful this way (absolute accuracy ~ eps * sigma_1 * cond).

The leading LEADING values of both, and the relative difference between them, go to
data/hsv_reference/seed1_n{N}.json, with a fingerprint of the model (A[0][0], sum of A, B[0][0],
C[0][0], D[0][0]) so that a test can tell when the generator no longer makes the same model.

    python3 -m venv /tmp/hsv-venv && /tmp/hsv-venv/bin/pip install -r scripts/requirements-hsv-reference.txt
    cargo build --release -p hankel
    OPENBLAS_NUM_THREADS=1 /tmp/hsv-venv/bin/python scripts/hsv_reference.py --states 600 1000 2000
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "data" / "hsv_reference"
LEADING = 20
SEED = 1


def slicot_module():
    """The `slicot` package (renamed `ctrlsys`; either name provides the same wrappers)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            import slicot as mod
        except ImportError:
            import ctrlsys as mod
    return mod


def load_model(path):
    m = json.loads(Path(path).read_text())
    arr = lambda key: np.array(m[key], dtype=float, order="F")  # noqa: E731
    return arr("a"), arr("b"), arr("c"), arr("d"), m.get("dt")


def hsv_slicot(a, b, c):
    mod = slicot_module()
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    t = time.perf_counter()
    ar, br, cr, hsv, nr, iwarn, info = mod.ab09ad(
        "D", "B", "N", "F", n, m, p, 10,
        np.array(a, order="F", copy=True), np.array(b, order="F", copy=True),
        np.array(c, order="F", copy=True), 0.0,
    )
    wall = time.perf_counter() - t
    if info != 0:
        raise RuntimeError(f"AB09AD info={info} (iwarn={iwarn})")
    return np.asarray(hsv, dtype=float), wall


def psd_sqrt(x):
    w, v = np.linalg.eigh(0.5 * (x + x.T))
    return v * np.sqrt(np.maximum(w, 0.0))


def hsv_scipy(a, b, c):
    t = time.perf_counter()
    p = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
    q = scipy.linalg.solve_discrete_lyapunov(a.T, c.T @ c)
    s = np.linalg.svd(psd_sqrt(q).T @ psd_sqrt(p), compute_uv=False)
    return s, time.perf_counter() - t


def version(name):
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--states", type=int, nargs="+", default=[600, 1000])
    ap.add_argument("--hankel", default=os.environ.get("HANKEL_BIN", str(ROOT / "target" / "release" / "hankel")))
    ap.add_argument("--out-dir", type=Path, default=OUT)
    args = ap.parse_args()
    args.out_dir.mkdir(parents=True, exist_ok=True)
    for n in args.states:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "model.json"
            cmd = ["random-model", "--states", str(n), "--seed", str(SEED), "--out", str(path)]
            subprocess.run([args.hankel, *cmd], check=True, capture_output=True)
            a, b, c, d, dt = load_model(path)
        ref, t_slicot = hsv_slicot(a, b, c)
        chk, t_scipy = hsv_scipy(a, b, c)
        lead = ref[:LEADING]
        rel = np.abs(chk[:LEADING] - lead) / lead
        out = {
            "what": f"the leading {LEADING} Hankel singular values of `hankel random-model --states {n} "
                    f"--seed {SEED}` (radius 0.5:0.95, dt 0.001, SISO with feedthrough)",
            "made_by": "scripts/hsv_reference.py: SLICOT AB09AD (DICO='D', JOB='B', EQUIL='N', ORDSEL='F', "
                       "NR=10, TOL=0) through the `slicot` PyPI package; checked against SciPy "
                       "solve_discrete_lyapunov + eigh square roots + SVD",
            "command": "hankel " + " ".join(cmd[:-2]),
            "states": n,
            "seed": SEED,
            "fingerprint": {
                "a00": a[0, 0], "a_sum": float(a.sum()), "b00": b[0, 0], "c00": c[0, 0], "d00": d[0, 0],
                "dt": dt,
            },
            "hsv_slicot_ab09ad": lead.tolist(),
            "hsv_scipy": chk[:LEADING].tolist(),
            "max_relative_difference_scipy_vs_slicot": float(rel.max()),
            "seconds": {"slicot_ab09ad": round(t_slicot, 3), "scipy": round(t_scipy, 3)},
            "versions": {k: version(k) for k in ("slicot", "ctrlsys", "numpy", "scipy")} | {
                "python": sys.version.split()[0]},
        }
        target = args.out_dir / f"seed{SEED}_n{n}.json"
        target.write_text(json.dumps(out, indent=1) + "\n")
        print(f"n = {n}: AB09AD {t_slicot:.1f} s, SciPy {t_scipy:.1f} s, sigma_1 = {lead[0]:.12g}, "
              f"SciPy vs SLICOT (leading {LEADING}) max rel {rel.max():.2e} -> {target}", file=sys.stderr)


if __name__ == "__main__":
    main()
