"""DaISy validation fits of the peers (SLICOT via ctrlsys, SIPPY, nfoursid) at the literature
orders and splits. Writes results/daisy_peers.json and results/daisy_peers.md.

Settings per set (1-based, inclusive sample ranges; raw data, no detrending):
see DAISY below; order / horizon / split from each folder's README.txt.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

# the repository's copies (data/daisy, identical to shared/data/daisy_*); HANKEL_DAISY_DIR overrides
DATA = Path(os.environ.get("HANKEL_DAISY_DIR", Path(__file__).resolve().parents[2] / "data" / "daisy"))

# name: file, input columns, output columns (1-based), order, horizon, est range, val range
DAISY = {
    "daisy_dryer": dict(
        file="dryer.dat", u=[1], y=[2], n=4, s=15, est=(1, 1000), val=(1, 1000),
        note="whole record for estimation and validation (SLICOT IB01AD example: NOBR=15, n=4)",
    ),
    "daisy_cd_player_arm": dict(
        file="CD_player_arm.dat", u=[1, 2], y=[3, 4], n=8, s=15,
        est=(1, 1024), val=(1025, 2048), note="Van Overschee & De Moor appl8",
    ),
    "daisy_glassfurnace": dict(
        file="glassfurnace.dat", u=[2, 3, 4], y=[5, 6, 7, 8, 9, 10], n=5, s=10,
        est=(1, 900), val=(901, 1247), note="column 1 is an index; Van Overschee & De Moor appl3",
    ),
    "daisy_evaporator": dict(
        file="evaporator.dat", u=[1, 2, 3], y=[4, 5, 6], n=4, s=10,
        est=(1, 3300), val=(3301, 6305), note="Van Overschee & De Moor appl6",
    ),
    "daisy_robot_arm": dict(
        file="robot_arm.dat", u=[1], y=[2], n=4, s=20, est=(1, 800), val=(801, 1024),
        note="Van Overschee & De Moor appl5 (order 4, i = 20, est 1:800 / val 801:1024)",
    ),
}

PEERS = [
    ("slicot", "moesp"),
    ("slicot", "combined"),
    ("slicot", "n4sid"),
    ("slicot", "moesp_cd"),
    ("sippy", "N4SID"),
    ("sippy", "MOESP"),
    ("sippy", "CVA"),
    ("nfoursid", "po-moesp"),
]


def load(name):
    cfg = DAISY[name]
    d = np.loadtxt(DATA / cfg["file"])
    u = d[:, [c - 1 for c in cfg["u"]]]
    y = d[:, [c - 1 for c in cfg["y"]]]
    e0, e1 = cfg["est"]
    v0, v1 = cfg["val"]
    return (u[e0 - 1 : e1], y[e0 - 1 : e1]), (u[v0 - 1 : v1], y[v0 - 1 : v1])


def identify(peer, variant, u, y, n, s):
    if peer == "slicot":
        return common.slicot_identify(u, y, n, s, variant)
    if peer == "sippy":
        return common.sippy_identify(u, y, n, s, variant)
    if peer == "nfoursid":
        return common.nfoursid_identify(u, y, n, s)
    raise ValueError(peer)


def _worker(q, peer, variant, u, y, n, s):
    try:
        (a, b, c, d, sv), dt = common.timed(identify, peer, variant, u, y, n, s)
        q.put(("ok", (a, b, c, d, sv), dt))
    except Exception as e:  # a peer failing is a result, not a crash
        q.put(("error", f"{type(e).__name__}: {e}", None))


def run_limited(peer, variant, u, y, n, s, limit):
    """Run one identification in a child process with a time limit."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_worker, args=(q, peer, variant, u, y, n, s))
    p.start()
    t0 = time.time()
    res = None
    while time.time() - t0 < limit:
        try:
            res = q.get(timeout=0.2)
            break
        except Exception:
            if not p.is_alive() and q.empty():
                res = ("error", f"process died (exit code {p.exitcode}, likely out of memory)", None)
                break
    if res is None:
        p.kill()
        p.join()
        return ("timeout", f"no result within {limit:.0f} s", None)
    p.join()
    return res


def self_check(peer, variant):
    """Fit % of the peer on noise-free data of a known 4th-order SISO system (validation on a second
    input realisation). A correct implementation gives ~100 %; a peer path below 99.9 % is reported
    but left out of the target."""
    rng = np.random.default_rng(20240601)
    a = np.diag([0.9, 0.5, -0.3, 0.7])
    b = np.ones((4, 1))
    c = np.array([[1.0, 0.5, 0.3, -1.0]])
    d = np.array([[0.2]])
    u = rng.standard_normal((2000, 1))
    y = common.simulate(a, b, c, d, u)
    uv = rng.standard_normal((1000, 1))
    yv = common.simulate(a, b, c, d, uv)
    try:
        ai, bi, ci, di, _ = identify(peer, variant, u, y, 4, 10)
        return common.validation_fit(ai, bi, ci, di, uv, yv)[0][0]
    except Exception:
        return None


def run(limit=300.0, out_dir=None):
    out_dir = Path(out_dir or Path(__file__).resolve().parent.parent / "results")
    out_dir.mkdir(parents=True, exist_ok=True)
    results = {
        "machine": common.machine_info(),
        "versions": common.peer_versions(),
        "fit_definition": (
            "fit_j = 100*(1 - ||y_j - yhat_j|| / ||y_j - mean(y_j)||) on the validation part, raw data "
            "(no detrending); yhat = simulated output of (A,B,C,D) from x0, x0 = least-squares solution of "
            "min ||vec(y - y_zero) - Phi x0||_2 over all validation samples and outputs jointly, "
            "Phi block row k = C A^k, y_zero = simulation from x = 0 (numpy lstsq). Cross-checked "
            "against SLICOT IB01CD (COMUSE='U', JOBX0='X') x0."
        ),
        "sets": {},
        "self_check": {},
    }
    for peer, variant in PEERS:
        f = self_check(peer, variant)
        results["self_check"][f"{peer}:{variant}"] = f
        print(f"self-check {peer}:{variant}: noise-free fit {f}", file=sys.stderr, flush=True)
    for name, cfg in DAISY.items():
        (ue, ye), (uv, yv) = load(name)
        entry = {k: cfg[k] for k in ("file", "u", "y", "n", "s", "est", "val", "note")}
        entry["peers"] = {}
        for peer, variant in PEERS:
            key = f"{peer}:{variant}"
            status, payload, dt = run_limited(peer, variant, ue, ye, cfg["n"], cfg["s"], limit)
            rec = {"status": status, "time_s": dt}
            if status == "ok":
                a, b, c, d, sv = payload
                fit, x0 = common.validation_fit(a, b, c, d, uv, yv)
                rec["fit"] = fit
                rec["stable"] = common.is_stable(a)
                rec["spectral_radius"] = common.spectral_radius(a)
                rec["poles"] = [[float(p.real), float(p.imag)] for p in np.linalg.eigvals(a)]
                if peer == "slicot" and x0 is not None:
                    x0s, info = common.x0_ib01cd(a, b, c, d, uv, yv)
                    if info == 0:
                        rec["x0_vs_ib01cd_max_abs_diff"] = float(np.max(np.abs(x0s - x0)))
                if sv is not None:
                    rec["singular_values"] = [float(v) for v in sv]
            else:
                rec["message"] = payload
            entry["peers"][key] = rec
            print(f"{name:22s} {key:20s} {status:7s} "
                  + (" ".join(f"{f:7.2f}" if f is not None else "   diverge" for f in rec.get("fit", []))
                     if status == "ok" else payload)
                  + (f"  stable={rec['stable']}" if status == "ok" else ""),
                  file=sys.stderr, flush=True)
        entry["best"] = best_per_output(entry, len(cfg["y"]), results)
        results["sets"][name] = entry
    (out_dir / "daisy_peers.json").write_text(json.dumps(results, indent=1) + "\n")
    (out_dir / "daisy_peers.md").write_text(markdown(results))
    return results


def trusted(results, key):
    f = results["self_check"].get(key)
    return f is not None and f > 99.9


def best_per_output(entry, ny, results):
    """Per output, the best fit among SLICOT variants, among SIPPY variants, and the target
    (max of the two) that hankel must reach."""
    out = {}
    for peer in ("slicot", "sippy", "nfoursid"):
        best = []
        for j in range(ny):
            vals = [
                (r["fit"][j], k) for k, r in entry["peers"].items()
                if k.startswith(peer + ":") and r["status"] == "ok" and r["fit"][j] is not None
                and trusted(results, k)
            ]
            best.append(max(vals) if vals else (None, None))
        out[peer] = [{"fit": f, "by": k} for f, k in best]
    out["target"] = [
        max([v for v in (out["slicot"][j]["fit"], out["sippy"][j]["fit"]) if v is not None], default=None)
        for j in range(ny)
    ]
    return out


def fmt(v):
    if v is None:
        return "diverges"
    return f"{v:.2f}" if abs(v) < 1e4 else f"{v:.2g}"


def markdown(results):
    m = results["machine"]
    lines = [
        "# DaISy validation fit of the peers",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores; {m['date']}; Python {m['python']}; "
        + ", ".join(f"{k} {v}" for k, v in results["versions"].items() if v),
        "",
        "Fit % per output: " + results["fit_definition"],
        "",
        "Order n and horizon s (block rows, past = future) are the literature values; the peers get identical "
        "data and settings. SLICOT variants: `moesp` = IB01AD/IB01BD METH=M; `combined` = A,C by MOESP, B,D by "
        "N4SID (IB01BD METH=C); `n4sid` = METH=N; `moesp_cd` = A,C by MOESP, B,D by IB01CD least squares. SIPPY: "
        "OLSims with f = p = s, D estimated. Time = the identification call alone.",
        "",
        "Self-check (noise-free 4th-order SISO system, 2000 samples, s = 10; fit % on fresh data; a path "
        "below 99.9 % is shown but excluded from the target): "
        + ", ".join(f"`{k}` {fmt(v)}" for k, v in results["self_check"].items()),
        "",
    ]
    for name, e in results["sets"].items():
        ny = len(e["y"])
        lines += [
            f"## {name}",
            "",
            f"n = {e['n']}, s = {e['s']}, estimation {e['est'][0]}:{e['est'][1]}, validation "
            f"{e['val'][0]}:{e['val'][1]} ({e['note']})",
            "",
            "| peer | " + " | ".join(f"fit y{j + 1} %" for j in range(ny)) + " | stable | max abs pole | time s |",
            "|---|" + "---:|" * ny + "---|---:|---:|",
        ]
        for k, r in e["peers"].items():
            if r["status"] == "ok":
                mark = "" if trusted(results, k) else " (fails self-check)"
                lines.append(
                    f"| {k}{mark} | " + " | ".join(fmt(f) for f in r["fit"])
                    + f" | {'yes' if r['stable'] else 'NO'} | {r['spectral_radius']:.4f} | {r['time_s']:.3f} |"
                )
            else:
                lines.append(f"| {k} | " + " | ".join("—" for _ in range(ny)) + f" | {r['status']}: {r['message']} | | |")
        t = e["best"]["target"]
        lines.append("| **target (best of SLICOT, SIPPY)** | " + " | ".join(f"**{fmt(v)}**" for v in t) + " | | | |")
        lines.append("")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=float, default=300.0)
    ap.add_argument("--out-dir", default=None)
    args = ap.parse_args()
    run(args.limit, args.out_dir)
