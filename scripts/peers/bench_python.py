"""What a Python call of hankel costs beyond the library's own work, with SIPPY and python-control
beside it in the same process (scripts/bench-peers --python; results/python_overhead.{json,md}).

The job: the virtual flapper's Fig. 5 record (noise drive, 10 s at 10 kHz: N = 10^5 samples),
identified at order 4 (MOESP, horizon 10). The library's own time is what `hankel identify --json`
reports as timing.identify_s for the same data and settings (the identification alone, without
reading the CSV); the Python time is the wall time of `hankel.identify(u, y, dt, ...)`, which
includes checking and copying the arrays and building the result, and Model.compute_seconds is
the part spent in the library with the GIL released; overhead = wall - compute_seconds, per call
(a fresh CLI process is slower than a warm Python one, so the CLI's figure is shown beside, not
subtracted). The models must agree to 1e-12 (the same code on the same
numbers), else the comparison is void and the script says so.
"""

import argparse
import contextlib
import io
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import hankel

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"


def median_time(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--no-peers", action="store_true", help="skip SIPPY and python-control")
    args = ap.parse_args()
    exe = os.environ.get("HANKEL_BIN", str(HERE.parents[1] / "target" / "release" / "hankel"))

    log = hankel.simulate_flapper("hmf-2011", excitation="noise", duration=10.0, fs=10000, seed=1)
    u, y, dt = log["u"], log["y"], 1e-4
    n_samples = len(u)
    settings = dict(order=4, method="moesp", horizon=10)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "fly.csv"
        np.savetxt(csv, np.c_[u, y], delimiter=",", header="u,y", comments="", fmt="%.17g")
        out = Path(tmp) / "m.json"

        def cli():
            proc = subprocess.run(
                [exe, "identify", str(csv), "--input", "u", "--output", "y", "--fs", "10000", "--order", "4",
                 "--method", "moesp", "--horizon", "10", "--out", str(out), "--json"],
                capture_output=True, text=True, check=True)
            return json.loads(proc.stdout)["timing"]["identify_s"]

        lib_times = [cli() for _ in range(args.repeat)]
        lib_s = statistics.median(lib_times)
        theirs = hankel.load(out)
    calls = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        ours = hankel.identify(u, y, dt, **settings)
        calls.append((time.perf_counter() - t, ours.compute_seconds))
    py_s = statistics.median(w for w, _ in calls)
    inside_s = statistics.median(c for _, c in calls)
    layer_s = statistics.median(w - c for w, c in calls)
    agree = all(np.abs(getattr(ours, k) - getattr(theirs, k)).max() <= 1e-12 * max(1.0, np.abs(getattr(theirs, k)).max())
                for k in ("a", "b", "c", "d"))
    rows.append(("hankel.identify (Python)", py_s, "the whole call: arrays checked and copied, GIL released, model built"))
    rows.append(("  of which the library (Model.compute_seconds)", inside_s, "the same call, timed inside, GIL released"))
    rows.append(("  of which the Python layer (wall - compute_seconds)", layer_s, "median over the calls"))
    rows.append(("hankel identify (CLI's timing.identify_s)", lib_s, "the same identification in a fresh process"))

    f = np.linspace(1.0, 4999.0, 1000)
    fr_s, _ = median_time(lambda: ours.freqresp(f), args.repeat)
    sim_s, _ = median_time(lambda: ours.simulate(u), args.repeat)
    rows.append(("Model.freqresp, 1000 frequencies", fr_s, ""))
    rows.append(("Model.simulate, N = 1e5", sim_s, ""))

    peers = {}
    if not args.no_peers:
        try:
            import control

            sys = ours.to_control()
            w = 2 * np.pi * f
            t_fr, _ = median_time(lambda: control.frequency_response(sys, w), args.repeat)
            t_sim, _ = median_time(lambda: control.forced_response(sys, U=u), 3)
            rows.append((f"python-control {control.__version__} frequency_response, 1000 frequencies", t_fr, ""))
            rows.append((f"python-control {control.__version__} forced_response, N = 1e5", t_sim, ""))
        except ImportError:
            peers["control"] = "not installed"
        try:
            from sippy_unipi import system_identification

            def sippy():
                with contextlib.redirect_stdout(io.StringIO()):
                    return system_identification(y[None, :], u[None, :], "MOESP", SS_fixed_order=4, SS_f=10, SS_p=10,
                                                 SS_D_required=True, centering="None")

            t_sippy, _ = median_time(sippy, 3)
            rows.append(("SIPPY (sippy-unipi) MOESP, order 4, f = p = 10", t_sippy, "median of 3"))
        except ImportError:
            peers["sippy"] = "not installed"

    result = {
        "samples": n_samples,
        "settings": settings,
        "python_s": py_s,
        "library_s": lib_s,
        "library_in_process_s": inside_s,
        "overhead_s": layer_s,
        "models_agree_to_1e-12": bool(agree),
        "rows": [{"what": w, "seconds": s, "note": n} for w, s, n in rows],
        "peers_missing": peers,
        "hankel_bin": exe,
        "repeat": args.repeat,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average": os.getloadavg(),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "python_overhead.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [
        "# hankel from Python: the cost of the call",
        "",
        f"{result['date']}, load average {result['load_average'][0]:.1f} (2 cores); median of {args.repeat} runs "
        f"unless noted. The flapper's Fig. 5 record, N = {n_samples}, order 4, MOESP, horizon 10.",
        "",
        "| what | seconds | note |",
        "|---|---:|---|",
        *[f"| {w} | {s:.6f} | {n} |" for w, s, n in rows],
        "",
        f"Overhead of the Python call (wall - compute_seconds, median): {1e3 * layer_s:.3f} ms "
        f"(models agree to 1e-12: {'yes' if agree else 'NO - the comparison is void'}).",
        "",
    ]
    (RESULTS / "python_overhead.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
