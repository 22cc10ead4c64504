"""Entry point of scripts/bench-peers (see that script for usage).

Writes results/peers.json and results/peers.md (and, first, results/daisy_peers.{json,md}).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import gen_data  # noqa: E402
import hankel_cli  # noqa: E402

HERE = Path(__file__).resolve().parent.parent
FS = gen_data.FS

# Synthetic identification cases: (name, seed, n, m, l, N, noise, s, quick)
ID_CASES = [
    ("siso4_N1e4_noise0.01", 1101, 4, 1, 1, 10**4, 0.01, 10, True),
    ("siso4_N1e4", 1001, 4, 1, 1, 10**4, 0.1, 10, True),
    ("siso4_N1e5", 1001, 4, 1, 1, 10**5, 0.1, 10, False),
    ("siso4_N1e6", 1001, 4, 1, 1, 10**6, 0.1, 10, False),
    ("mimo2x2_o6_N1e4", 2002, 6, 2, 2, 10**4, 0.1, 10, True),
    ("mimo2x2_o6_N1e5", 2002, 6, 2, 2, 10**5, 0.1, 10, False),
    ("siso48_s50_N1e5", 4848, 48, 1, 1, 10**5, 0.01, 50, False),
    ("siso48_s50_N1e6", 4848, 48, 1, 1, 10**6, 0.01, 50, False),
    ("mimo20x20_o20_s21_N1e5", 1, 20, 20, 20, 10**5, 0.1, 21, False),
]
# Per-case time limits (s) below --limit: at N = 1e5, order 48, SLICOT took 25 s and SIPPY 22-27 s;
# ten times the data would take minutes per peer, so they are shown as timed out after 120 s
# rather than stretching the run by half an hour.
CASE_LIMIT_S = {"siso48_s50_N1e6": 120.0}
# Cases that run only some hankel methods and peers: at 20 inputs and 20 outputs SIPPY and nfoursid
# form the 800 x 1e5 Hankel matrix and its SVD (minutes and GB); the case measures hankel's MOESP
# against SLICOT IB01AD + IB01BD (MOESP B, D; the combined N4SID B, D; A, C only, then IB01CD
# for B, D). SLICOT needs n < s
# (IB01BD: "N must be in range (0, NOBR)"), so the horizon is 21, not hankel's default 10.
CASE_HANKEL_METHODS = {"mimo20x20_o20_s21_N1e5": ["moesp"]}
CASE_PEERS = {"mimo20x20_o20_s21_N1e5": ["slicot:moesp", "slicot:combined", "slicot:moesp_cd"]}
# the radius range of the true poles per case family
RADII = {"siso48": (0.8, 0.98)}

# peers for identification: key -> (peer, variant, hankel method it is compared with)
ID_PEERS = [
    ("slicot:combined", "slicot", "combined", "moesp"),
    ("slicot:moesp", "slicot", "moesp", "moesp"),
    ("slicot:moesp_cd", "slicot", "moesp_cd", "moesp"),
    ("sippy:MOESP", "sippy", "MOESP", "moesp"),
    ("sippy:N4SID", "sippy", "N4SID", "n4sid"),
    ("sippy:CVA", "sippy", "CVA", "cva"),
    ("nfoursid:po-moesp", "nfoursid", "po-moesp", "moesp"),
]
HANKEL_METHODS = ["moesp", "n4sid", "cva"]
# The synthetic cases also run MOESP with `--stable`: at order 48 the data show about 35 states
# above the noise floor, and the shift-invariance estimate of the extra ones can be unstable.
ID_HANKEL_METHODS = HANKEL_METHODS + ["moesp+stable"]
# On DaISy, hankel runs as many configurations as the target takes peer variants: each weighting
# (PI-MOESP too) with B, D from the states, by simulation error (`+sim`, `--bd simulation-error`) and
# by SLICOT IB01BD's N4SID least squares (`+n4bd`, `--bd n4sid`),
# and MOESP followed by `--refine` (output-error refinement; every start ends at the same minimum).
DAISY_HANKEL_METHODS = [
    f"{m}{bd}" for bd in ("", "+sim", "+n4bd") for m in ["moesp", "n4sid", "cva", "pi-moesp"]
] + ["moesp+refine"]


def repeats_for(first_s):
    if first_s < 1.0:
        return 5
    if first_s < 20.0:
        return 3
    return 1


# ------------------------------------------------------------ timed child processes


def _child(q, fn, args):
    try:
        first = True
        while True:
            out, dt = common.timed(fn, *args)
            q.put(("ok", out if first else None, dt))
            if first:
                reps = repeats_for(dt)
                first = False
                done = 1
            else:
                done += 1
            if done >= reps:
                import resource

                q.put(("done", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, None))
                return
    except MemoryError as e:
        q.put(("error", f"out of memory: {e}", None))
    except Exception as e:  # a failing peer is a result
        q.put(("error", f"{type(e).__name__}: {e}", None))


def run_timed(fn, args, limit):
    """Run fn(*args) repeatedly in a child (median of several runs); stop at `limit` seconds."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_child, args=(q, fn, args))
    p.start()
    t0 = time.time()
    times = []
    result = None
    max_rss_mb = None
    status = None
    msg = None
    while True:
        if time.time() - t0 > limit:
            break
        try:
            kind, out, dt = q.get(timeout=0.2)
        except Exception:
            if not p.is_alive() and q.empty():
                status, msg = "error", f"process died (exit code {p.exitcode}; out of memory?)"
                break
            continue
        if kind == "ok":
            times.append(dt)
            if out is not None:
                result = out
        elif kind == "done":
            status = "ok"
            max_rss_mb = out
            break
        else:
            status, msg = "error", out
            break
    if p.is_alive():
        p.kill()
    p.join()
    if status is None:
        if times:
            status = "ok"  # the first run finished, further repeats ran out of time
        else:
            return {"status": "timeout", "message": f"no result within {limit:.0f} s"}
    if status != "ok":
        return {"status": status, "message": msg}
    rec = {"status": "ok", "time_s": statistics.median(times), "runs": len(times), "result": result}
    if max_rss_mb is not None:
        # the forked child's peak, which includes what it inherited (numpy, the peers, the data)
        rec["max_rss_mb"] = max_rss_mb
        rec["parent_rss_mb"] = _rss_mb()
    return rec


def _rss_mb():
    """This process's resident set size now, MB (Linux /proc), or None."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


# ------------------------------------------------------------ identification


def peer_identify(peer, variant, u, y, n, s):
    if peer == "slicot":
        return common.slicot_identify(u, y, n, s, variant)
    if peer == "sippy":
        return common.sippy_identify(u, y, n, s, variant)
    return common.nfoursid_identify(u, y, n, s)


def assess(a, b, c, d, uv, yv, true_poles):
    rec = {"stable": common.is_stable(a), "spectral_radius": common.spectral_radius(a)}
    if true_poles is not None:
        errs = common.pole_errors(np.linalg.eigvals(a), true_poles)
        if errs is not None:
            rec["max_pole_error"] = float(errs.max())
            rec["median_pole_error"] = float(np.median(errs))
    rec["fit"], _ = common.validation_fit(a, b, c, d, uv, yv)
    return rec


def hankel_repeated(args, limit, repeats=5):
    """Runs hankel `repeats` times (fewer if a run is slow): the median wall time of the process and
    the median of its own `timing` (the computation alone, as the peers' in-process times are)."""
    walls, timings, rss, res = [], [], [], None
    for _ in range(repeats):
        res = hankel_cli.run(args, limit)
        if res["status"] != "ok":
            return res
        walls.append(res["wall_s"])
        if res.get("max_rss_mb") is not None:
            rss.append(res["max_rss_mb"])
        t = hankel_cli.timing_seconds(res.get("json"))
        if t is not None:
            timings.append(t)
        if res["wall_s"] > 20:
            break
    return {"status": "ok", "wall_s": statistics.median(walls), "runs": len(walls),
            "time_s": statistics.median(timings) if timings else None, "json": res.get("json"),
            "max_rss_mb": max(rss) if rss else None}


def hankel_identify(csv, val_csv, m, l_, n, s, method, work, limit, true_poles, uv, yv, repeats=3):
    ins = ",".join(f"u{i + 1}" for i in range(m))
    outs = ",".join(f"y{i + 1}" for i in range(l_))
    model = work / f"{Path(csv).stem}.hankel-{method}.json"
    args = ["identify", str(csv), "--input", ins, "--output", outs, "--fs", str(FS), "--order", str(n),
            "--horizon", str(s), "--method", method.split("+")[0], "--detrend", "none", "--json", "--out", str(model)]
    options = method.split("+")[1:]
    if "sim" in options:
        args += ["--bd", "simulation-error"]
    if "n4bd" in options:
        args += ["--bd", "n4sid"]
    if "refine" in options:
        args.append("--refine")
    if "stable" in options:
        args.append("--stable")
    res = hankel_repeated(args, limit, repeats)
    if res["status"] != "ok":
        return {"status": res["status"], "message": res.get("message")}
    rec = {"status": "ok", "wall_s": res["wall_s"], "runs": res["runs"], "time_s": res["time_s"],
           "timing": (res.get("json") or {}).get("timing"), "max_rss_mb": res.get("max_rss_mb")}
    try:
        a, b, c, d, _dt = hankel_cli.load_model(model)
    except Exception as e:
        return {"status": "error", "message": f"cannot read {model}: {e}"}
    rec.update(assess(a, b, c, d, uv, yv, true_poles))
    v = hankel_cli.run(["validate", str(model), str(val_csv), "--input", ins, "--output", outs, "--fs", str(FS),
                        "--json"], limit)
    rec["hankel_validate_fit"] = validate_fits(v.get("json")) if v["status"] == "ok" else v.get("message")
    return rec


def validate_fits(js):
    """The per-output simulation fit % from `hankel validate --json` (searched by key name)."""
    found = []

    def walk(o):
        if isinstance(o, dict):
            for k, v in o.items():
                if k in ("simulation_fit", "simulation_fit_percent", "fit_percent", "sim_fit") and isinstance(v, (int, float)):
                    found.append(float(v))
                else:
                    walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)

    walk(js)
    return found or None


def id_case(case, data_dir, work, limit, run_peers=True):
    name, seed, n, m, l_, N, noise, s, _quick = case
    rmin, rmax = RADII.get(name.split("_")[0], (0.5, 0.95))
    csv, val, truth_path = gen_data.generate(name, seed, n, m, l_, N, noise, data_dir, rmin=rmin, rmax=rmax)
    truth = json.loads(Path(truth_path).read_text())
    true_poles = [complex(*p) for p in truth["poles"]]
    u, y = gen_data.load_csv(csv)
    uv, yv = gen_data.load_csv(val)
    entry = {"case": name, "n": n, "m": m, "l": l_, "N": N, "noise": noise, "s": s, "seed": seed,
             "data": str(csv.relative_to(HERE.parent)) if csv.is_relative_to(HERE.parent) else str(csv),
             "true_spectral_radius": max(abs(p) for p in true_poles), "hankel": {}, "peers": {},
             "load_average_before": list(os.getloadavg())}
    for method in CASE_HANKEL_METHODS.get(name, ID_HANKEL_METHODS):
        r = hankel_identify(csv, val, m, l_, n, s, method, work, limit, true_poles, uv, yv)
        entry["hankel"][method] = r
        log(name, f"hankel:{method}", r)
    if run_peers:
        for key, peer, variant, hmethod in ID_PEERS:
            if key not in CASE_PEERS.get(name, [k for k, *_ in ID_PEERS if k != "slicot:moesp"]):
                continue
            r = run_timed(peer_identify, (peer, variant, u, y, n, s), limit)
            if r["status"] == "ok":
                a, b, c, d, _sv = r.pop("result")
                r.update(assess(a, b, c, d, uv, yv, true_poles))
            r["compare_with"] = hmethod
            h = entry["hankel"].get(hmethod, {})
            ht = h.get("time_s") or h.get("wall_s")
            if r["status"] == "ok" and h.get("status") == "ok" and ht:
                r["ratio_to_hankel"] = r["time_s"] / ht
            entry["peers"][key] = r
            log(name, key, r)
    entry["load_average_after"] = list(os.getloadavg())
    return entry


def log(case, who, r):
    if r["status"] == "ok":
        t = r.get("time_s")
        t = r.get("wall_s") if t is None else t
        extra = f" t={t:.4g}s" if t is not None else ""
        if r.get("max_pole_error") is not None:
            extra += f" pole_err={r['max_pole_error']:.3g}"
        if r.get("fit"):
            extra += " fit=" + ",".join("div" if f is None else f"{f:.2f}" for f in r["fit"])
        print(f"{case:24s} {who:20s} ok{extra}", file=sys.stderr, flush=True)
    else:
        print(f"{case:24s} {who:20s} {r['status']}: {r.get('message')}", file=sys.stderr, flush=True)


# ------------------------------------------------------------ DaISy with hankel


def daisy_hankel(work, limit):
    """hankel on the DaISy sets (same split as results/daisy_peers.json), against the peers' target."""
    import daisy

    peers = json.loads((HERE / "results" / "daisy_peers.json").read_text())
    out = {}
    for name, cfg in daisy.DAISY.items():
        (ue, ye), (uv, yv) = daisy.load(name)
        est_csv = work / f"{name}.est.csv"
        val_csv = work / f"{name}.val.csv"
        gen_data.write_csv(est_csv, ue, ye)
        gen_data.write_csv(val_csv, uv, yv)
        target = peers["sets"][name]["best"]["target"]
        entry = {"target": target}
        for method in DAISY_HANKEL_METHODS:
            r = hankel_identify(est_csv, val_csv, ue.shape[1], ye.shape[1], cfg["n"], cfg["s"], method, work,
                                limit, None, uv, yv, repeats=1)
            if r["status"] == "ok":
                r["meets_target"] = all(
                    t is None or (f is not None and f >= t - 1e-9) for f, t in zip(r["fit"], target)
                )
            entry[method] = r
            log(name, f"hankel:{method}", r)
        out[name] = entry
    return out


# ------------------------------------------------------------ reduction and Bode


def order48_model(data_dir, work):
    """The true order-48 system of the siso48 case as a clean hankel-model/1 file."""
    name, seed, n, m, l_, N, noise, s, _q = [c for c in ID_CASES if c[0].startswith("siso48")][0]
    rmin, rmax = RADII["siso48"]
    _csv, _val, truth_path = gen_data.generate(name, seed, n, m, l_, N, noise, data_dir, rmin=rmin, rmax=rmax)
    truth = json.loads(Path(truth_path).read_text())
    model = {k: truth[k] for k in ("format", "dt", "a", "b", "c", "d", "inputs", "outputs")}
    path = work / "order48.json"
    path.write_text(json.dumps(model) + "\n")
    return path


def freq_grid(dt, points):
    nyq = 0.5 / dt
    return np.logspace(np.log10(nyq * 1e-4), np.log10(nyq * 0.999), points)


def freqresp(a, b, c, d, dt, f_hz):
    """G(e^{jωdt}) for SISO, by solving (zI - A) x = B at each point."""
    z = np.exp(1j * 2 * np.pi * f_hz * dt)
    n = a.shape[0]
    g = np.empty(len(z), dtype=complex)
    for k, zk in enumerate(z):
        g[k] = (c @ np.linalg.solve(zk * np.eye(n) - a, b))[0, 0] + d[0, 0]
    return g


def control_balred(a, b, c, d, dt, r):
    import control

    sys_ = control.ss(a, b, c, d, dt)
    red = control.balred(sys_, r, method="truncate")
    return np.array(red.A), np.array(red.B), np.array(red.C), np.array(red.D)


def slycot_ab09ad(a, b, c, d, dt, r):
    """slycot's AB09AD with DICO='D' called directly (python-control 0.10.2's balred hard-codes DICO='C')."""
    from slycot import ab09ad

    n = a.shape[0]
    nr, ar, br, cr, hsv = ab09ad("D", "B", "N", n, b.shape[1], c.shape[0], a.copy(), b.copy(), c.copy(), nr=r, tol=0.0)
    return np.array(ar)[:nr, :nr], np.array(br)[:nr], np.array(cr)[:, :nr], d.copy(), np.asarray(hsv)


def ctrlsys_ab09ad(a, b, c, d, dt, r):
    import ctrlsys

    n = a.shape[0]
    ar, br, cr, hsv, nr, iwarn, info = ctrlsys.ab09ad(
        "D", "B", "N", "F", n, b.shape[1], c.shape[0], r,
        np.array(a, order="F", copy=True), np.array(b, order="F", copy=True),
        np.array(c, order="F", copy=True), 0.0,
    )
    if info != 0:
        raise RuntimeError(f"AB09AD info={info}")
    return np.array(ar)[:nr, :nr], np.array(br)[:nr], np.array(cr)[:, :nr], d.copy(), np.asarray(hsv)


def reduce_case(model_path, work, limit, r=4):
    a, b, c, d, dt = hankel_cli.load_model(model_path)
    f = freq_grid(dt, 2000)
    g = freqresp(a, b, c, d, dt, f)
    entry = {"case": f"balred_48_to_{r}", "from_order": a.shape[0], "to_order": r, "peers": {}}

    def err(ar, br, cr, dr):
        return float(np.max(np.abs(g - freqresp(ar, br, cr, dr, dt, f))))

    out = work / f"order48_red{r}.json"
    h = hankel_repeated(["reduce", str(model_path), "--order", str(r), "--json", "--out", str(out)], limit)
    if h["status"] == "ok":
        rec = {"status": "ok", "wall_s": h["wall_s"], "time_s": h["time_s"], "runs": h["runs"],
               "report": h.get("json")}
        try:
            ar, br, cr, dr, _ = hankel_cli.load_model(out)
            rec["max_abs_error_on_grid"] = err(ar, br, cr, dr)
        except Exception as e:
            rec["message"] = f"cannot read {out}: {e}"
        entry["hankel"] = rec
    else:
        entry["hankel"] = {"status": h["status"], "message": h.get("message")}
    log(entry["case"], "hankel", entry["hankel"])
    for key, fn in (("python-control:balred", control_balred), ("slycot:ab09ad(D)", slycot_ab09ad),
                    ("slicot:AB09AD", ctrlsys_ab09ad)):
        res = run_timed(fn, (a, b, c, d, dt, r), limit)
        if res["status"] == "ok":
            out_ = res.pop("result")
            res["max_abs_error_on_grid"] = err(*out_[:4])
            res["reduced_order"] = int(out_[0].shape[0])
            if key.startswith("python-control"):
                res["note"] = ("python-control 0.10.2 balred calls AB09AD with DICO='C' even for a discrete "
                               "model: it reduces the wrong (continuous) problem")
            if key.startswith(("slicot", "slycot")):
                hsv = out_[4]
                res["hankel_singular_values_first8"] = [float(v) for v in hsv[:8]]
                res["error_bound_2_sum_tail_hsv"] = float(2 * np.sum(hsv[r:]))
        entry["peers"][key] = res
        log(entry["case"], key, res)
    ht = entry["hankel"].get("time_s") or entry["hankel"].get("wall_s")
    hsv_ref = entry["peers"].get("slicot:AB09AD", {}).get("hankel_singular_values_first8")
    rep = entry["hankel"].get("report") or {}
    hsv_h = rep.get("hankel_singular_values") if isinstance(rep, dict) else None
    if hsv_ref and hsv_h:
        k = min(len(hsv_ref), len(hsv_h))
        entry["hankel"]["max_rel_hsv_diff_vs_slicot"] = float(
            max(abs(hsv_h[i] - hsv_ref[i]) / hsv_ref[i] for i in range(k)))
    for res in entry["peers"].values():
        if res["status"] == "ok" and ht:
            res["ratio_to_hankel"] = res["time_s"] / ht
    return entry


def control_freqresp(a, b, c, d, dt, f_hz):
    import control

    sys_ = control.ss(a, b, c, d, dt)
    resp = control.frequency_response(sys_, 2 * np.pi * f_hz)
    return np.asarray(resp.magnitude).reshape(-1), np.asarray(resp.phase).reshape(-1)


def read_bode_csv(path):
    import pandas as pd

    df = pd.read_csv(path)
    cols = {c.lower(): c for c in df.columns}
    fcol = next((cols[k] for k in cols if k.startswith("f") or "hz" in k), df.columns[0])
    mcol = next((cols[k] for k in cols if "mag" in k or "db" in k or "gain" in k), None)
    f = df[fcol].to_numpy(float)
    mag = df[mcol].to_numpy(float) if mcol else None
    if mcol and "db" in mcol.lower():
        mag = 10 ** (mag / 20)
    return f, mag


def bode_case(model_path, work, limit, points=2000):
    a, b, c, d, dt = hankel_cli.load_model(model_path)
    entry = {"case": f"bode_order48_{points}pts", "points": points, "peers": {}}
    csv = work / "order48_bode.csv"
    h = hankel_repeated(["bode", str(model_path), "--points", str(points), "--csv", str(csv), "--json"], limit)
    f = freq_grid(dt, points)
    if h["status"] == "ok":
        rec = {"status": "ok", "wall_s": h["wall_s"], "time_s": h["time_s"], "runs": h["runs"]}
        try:
            f, mag = read_bode_csv(csv)
            if mag is not None:
                ref = np.abs(freqresp(a, b, c, d, dt, f))
                rec["max_rel_mag_error_vs_direct_solve"] = float(np.max(np.abs(mag - ref) / ref))
        except Exception as e:
            rec["message"] = f"cannot read {csv}: {e}"
        entry["hankel"] = rec
    else:
        entry["hankel"] = {"status": h["status"], "message": h.get("message")}
    log(entry["case"], "hankel", entry["hankel"])
    res = run_timed(control_freqresp, (a, b, c, d, dt, f), limit)
    if res["status"] == "ok":
        mag, _ph = res.pop("result")
        ref = np.abs(freqresp(a, b, c, d, dt, f))
        res["max_rel_mag_error_vs_direct_solve"] = float(np.max(np.abs(mag - ref) / ref))
        ht = entry["hankel"].get("time_s") or entry["hankel"].get("wall_s")
        if ht:
            res["ratio_to_hankel"] = res["time_s"] / ht
    entry["peers"]["python-control:frequency_response"] = res
    log(entry["case"], "python-control", res)
    return entry


# ------------------------------------------------------------ output


def fnum(v, digits=4):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def fits(r):
    if r.get("status") != "ok" or not r.get("fit"):
        return "—"
    return " / ".join("div" if f is None else f"{f:.2f}" for f in r["fit"])


def status_cell(r):
    msg = str(r.get("message") or "").replace("|", "/")
    return r["status"] + (f" ({msg})" if msg else "")


def markdown(res):
    m = res["machine"]
    L = [
        "# hankel beside its peers",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores; {m['date']}; Python {m['python']}; "
        + ", ".join(f"{k} {v}" for k, v in res["versions"].items() if v)
        + f"; hankel: `{res['hankel_bin']}`" + (" (quick mode)" if res["quick"] else ""),
        "",
        f"BLAS threads: OPENBLAS_NUM_THREADS={res.get('blas_threads', 'not recorded')} (hankel computes on one "
        "thread). "
        "Times: median of several runs (5 if a run takes < 1 s, 3 if < 20 s, else 1); for peers only the "
        "identification / reduction / response call, in-process; for hankel its own `timing` JSON (t hankel) and "
        "the wall time of the whole process (wall). ratio = peer time / hankel time (`timing` if given, else wall). "
        "Peak RSS: hankel's process (from wait4), a peer's forked child (which includes what it inherits: "
        "Python, NumPy, the peers and the data). "
        "Pole error = largest |p − p_true| after one-to-one matching. Fit % on a separate validation record "
        "(results/daisy_peers.md states the fit and its least-squares x0). No detrending. "
        f"Time limit {res['limit_s']:.0f} s per peer and case.",
        "",
        "## Identification (synthetic, true poles known)",
        "",
        "| case | who | t s | wall s | ratio | peak RSS MB | max pole error | median pole error | fit % | stable |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for e in res["identification"]:
        label = f"{e['case']} (n={e['n']}, s={e['s']}, N={e['N']}, noise {e['noise']}"
        if e.get("load_average_before"):
            label += ("; load " + " / ".join(f"{x:.1f}" for x in e["load_average_before"][:1] + e.get("load_average_after", [])[:1]))
        label += ")"
        rows = [(f"hankel {k}", r) for k, r in e["hankel"].items()] + list(e["peers"].items())
        for who, r in rows:
            if r["status"] == "ok":
                L.append(
                    f"| {label} | {who} | {fnum(r.get('time_s'))} | {fnum(r.get('wall_s'))} | "
                    f"{fnum(r.get('ratio_to_hankel'), 3)} | {fnum(r.get('max_rss_mb'), 4)} | "
                    f"{fnum(r.get('max_pole_error'), 3)} | "
                    f"{fnum(r.get('median_pole_error'), 3)} | {fits(r)} | "
                    f"{'yes' if r.get('stable') else 'NO'} |"
                )
            else:
                L.append(f"| {label} | {who} | {status_cell(r)} | | | | | | | |")
            label = ""
    if res.get("daisy_hankel"):
        L += ["", "## DaISy: hankel against the better of SLICOT and SIPPY (per output)", "",
              "Per output: the target (the best of the trusted SLICOT and SIPPY variants, and which one), one "
              "hankel configuration (`moesp+refine`), and the best of hankel's stable models over its configurations "
              "(and which one), the same kind of maximum the target takes.", "",
              "| set | output | target | by | hankel moesp+refine | best hankel | by |",
              "|---|---|---:|---|---:|---:|---|"]
        peers_best = {}
        try:
            peers_best = {k: v["best"] for k, v in
                          json.loads((HERE / "results" / "daisy_peers.json").read_text())["sets"].items()}
        except Exception:
            pass
        for name, e in res["daisy_hankel"].items():
            best = peers_best.get(name, {})
            for j, t in enumerate(e["target"]):
                who = max((v[j] for v in (best.get("slicot"), best.get("sippy")) if v and v[j]),
                          key=lambda v: v["fit"], default={}).get("by", "")
                # Only stable models count: the data come from stable plants.
                ok = {m: r for m in DAISY_HANKEL_METHODS
                      if (r := e.get(m, {})).get("status") == "ok" and r.get("stable")}
                ref = ok.get("moesp+refine")
                ref_fit = ref["fit"][j] if ref else None
                top = max(ok.items(), key=lambda kv: kv[1]["fit"][j], default=(None, None))
                top_fit = top[1]["fit"][j] if top[1] else None
                mark = lambda f: "" if f is None or t is None else (" ✓" if f >= t - 1e-9 else " ✗")
                L.append(f"| {name if j == 0 else ''} | y{j + 1} | {fnum(t, 4)} | {who} | "
                         f"{fnum(ref_fit, 4)}{mark(ref_fit)} | {fnum(top_fit, 4)}{mark(top_fit)} | {top[0] or ''} |")
        L += ["", "Every configuration, all outputs:", "",
              "| set | target fit % | " + " | ".join(f"hankel {m}" for m in DAISY_HANKEL_METHODS) + " |",
              "|---|---|" + "---|" * len(DAISY_HANKEL_METHODS)]
        for name, e in res["daisy_hankel"].items():
            cells = []
            for meth in DAISY_HANKEL_METHODS:
                r = e.get(meth, {"status": "not run"})
                if r["status"] == "ok":
                    cells.append(fits(r) + (" ✓" if r.get("meets_target") else " ✗")
                                 + ("" if r.get("stable") else " (unstable)"))
                else:
                    cells.append(r["status"])
            L.append(f"| {name} | " + " / ".join(fnum(t, 4) for t in e["target"]) + " | " + " | ".join(cells) + " |")
        L += ["", "✓ = at least the target (on every output, in the second table); target = per output the best "
              "trusted SLICOT or SIPPY variant. `+sim` = `--bd simulation-error`, `+n4bd` = `--bd n4sid`. Peer details: "
              "results/daisy_peers.md."]
    for sec, key, errkey in (("Balanced truncation", "reduction", "max_abs_error_on_grid"),
                             ("Frequency response", "bode", "max_rel_mag_error_vs_direct_solve")):
        e = res.get(key)
        if not e:
            continue
        L += ["", f"## {sec}: {e['case']}", "", f"| who | t s | wall s | ratio | {errkey} | note |",
              "|---|---:|---:|---:|---:|---|"]
        for who, r in [("hankel", e["hankel"])] + list(e["peers"].items()):
            if r["status"] == "ok":
                L.append(f"| {who} | {fnum(r.get('time_s'))} | {fnum(r.get('wall_s'))} | "
                         f"{fnum(r.get('ratio_to_hankel'), 3)} | {fnum(r.get(errkey), 3)} | {r.get('note', '')} |")
            else:
                L.append(f"| {who} | {status_cell(r)} | | | | |")
        if key == "reduction":
            L.append("")
            L.append("Error = max |G48 − G4| over 2000 log-spaced frequencies up to Nyquist; SLICOT's bound "
                     f"2·Σ tail HSV = {fnum(e['peers'].get('slicot:AB09AD', {}).get('error_bound_2_sum_tail_hsv'))}; "
                     "hankel's first 8 Hankel singular values against SLICOT AB09AD's: largest relative difference "
                     f"{fnum(e['hankel'].get('max_rel_hsv_diff_vs_slicot'), 3)}.")
    fl = res.get("flapper")
    if fl:
        if "peers" in fl:
            import flapper

            fl["summary_md"] = flapper.summary_md(fl)
        L += ["", "## Flapper simulation", "", fl.get("summary_md", "")]
    return "\n".join(L) + "\n"


def preload():
    """Import the peers before the timed children fork, so no import lands inside a timing."""
    import control  # noqa: F401
    import ctrlsys  # noqa: F401
    import nfoursid.nfoursid  # noqa: F401
    import pandas  # noqa: F401
    import scipy.integrate  # noqa: F401
    import scipy.signal  # noqa: F401
    import slycot  # noqa: F401
    import sippy_unipi  # noqa: F401
    import sippy_unipi.OLSims_methods  # noqa: F401


def main():
    preload()
    ap = argparse.ArgumentParser(prog="bench-peers")
    ap.add_argument("--quick", action="store_true", help="small cases only")
    ap.add_argument("--daisy", action="store_true", help="only the DaISy peer fits (results/daisy_peers.*)")
    ap.add_argument("--skip-daisy-peers", action="store_true", help="reuse results/daisy_peers.json")
    ap.add_argument("--only", default=None,
                    help="comma list of identification case names: run just those (no DaISy, reduction, bode or "
                         "flapper) and write results/peers_<names>.{json,md}")
    ap.add_argument("--limit", type=float, default=300.0, help="time limit per peer and case, s")
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--render", action="store_true", help="only rewrite the .md files from the .json files")
    args = ap.parse_args()
    out_dir = Path(args.out_dir)
    if args.render:
        import daisy

        for name in ("peers", "peers_quick"):
            if (out_dir / f"{name}.json").exists():
                (out_dir / f"{name}.md").write_text(markdown(json.loads((out_dir / f"{name}.json").read_text())))
        if (out_dir / "daisy_peers.json").exists():
            (out_dir / "daisy_peers.md").write_text(daisy.markdown(json.loads((out_dir / "daisy_peers.json").read_text())))
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    data_dir = HERE / "data"
    work = HERE / "work"
    work.mkdir(parents=True, exist_ok=True)
    import daisy

    only = set(args.only.split(",")) if args.only else None
    if only:
        unknown = only - {c[0] for c in ID_CASES}
        if unknown:
            raise SystemExit(f"bench-peers: --only: no case named {', '.join(sorted(unknown))}")
    elif not args.skip_daisy_peers or not (out_dir / "daisy_peers.json").exists():
        daisy.run(args.limit, out_dir)
    if args.daisy:
        return
    res = {"machine": common.machine_info(), "versions": common.peer_versions(), "quick": args.quick,
           "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
           "hankel_bin": hankel_cli.binary(), "limit_s": args.limit, "identification": []}
    if only:
        res["only"] = sorted(only)
    for case in ID_CASES:
        if args.quick and not case[8]:
            continue
        if only and case[0] not in only:
            continue
        limit = min(args.limit, CASE_LIMIT_S.get(case[0], args.limit))
        res["identification"].append(id_case(case, data_dir, work, limit))
        write(res, out_dir)
    if only:
        return
    res["daisy_hankel"] = daisy_hankel(work, args.limit)
    write(res, out_dir)
    m48 = order48_model(data_dir, work)
    res["reduction"] = reduce_case(m48, work, args.limit)
    res["bode"] = bode_case(m48, work, args.limit)
    write(res, out_dir)
    try:
        import flapper

        res["flapper"] = flapper.bench(work, args.limit, quick=args.quick)
    except Exception as e:  # e.g. the preset file changed shape: report, keep the rest
        res["flapper"] = {"status": "error", "message": f"{type(e).__name__}: {e}",
                          "summary_md": f"flapper case failed: {type(e).__name__}: {e}"}
    write(res, out_dir)


def write(res, out_dir):
    if res.get("only"):
        name = "peers_" + "+".join(res["only"])
    else:
        name = "peers_quick" if res["quick"] else "peers"
    (out_dir / f"{name}.json").write_text(json.dumps(res, indent=1, default=str) + "\n")
    (out_dir / f"{name}.md").write_text(markdown(res))


if __name__ == "__main__":
    main()
