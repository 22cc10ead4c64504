"""Running the hankel binary; every failure becomes a status, never an exception."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np


def binary():
    return os.environ.get("HANKEL_BIN", "target/release/hankel")


def run(args, limit=600.0):
    """Returns dict(status, wall_s, stdout_json, stderr, message)."""
    exe = binary()
    if not Path(exe).exists():
        return {"status": "skipped", "message": f"hankel binary not found at {exe} (set HANKEL_BIN)"}
    t = time.perf_counter()
    p = _run_measured([exe, *args], limit)
    if p is None:
        return {"status": "timeout", "message": f"no result within {limit:.0f} s"}
    wall = time.perf_counter() - t
    if p.returncode != 0:
        err = [ln.strip() for ln in p.stderr.splitlines() if ln.strip()] or [""]
        low = p.stderr.lower()
        lacks = any(w in low for w in ("unrecognized subcommand", "unexpected argument", "not yet", "unknown command",
                                       "unrecognized", "not implemented"))
        return {
            "status": "skipped" if lacks else "error",
            "message": ("hankel lacks this yet: " if lacks else f"exit {p.returncode}: ") + err[0],
            "wall_s": wall,
        }
    out = None
    if p.stdout.strip():
        try:
            out = json.loads(p.stdout)
        except json.JSONDecodeError:
            out = None
    return {"status": "ok", "wall_s": wall, "json": out, "max_rss_mb": p.max_rss_mb}


class _Finished:
    def __init__(self, returncode, stdout, stderr, max_rss_mb):
        self.returncode, self.stdout, self.stderr, self.max_rss_mb = returncode, stdout, stderr, max_rss_mb


def _run_measured(argv, limit):
    """Runs argv with its output captured; returns its exit code, output and peak RSS (MB, from
    wait4's rusage of that one process), or None after `limit` seconds (the process is killed)."""
    import threading

    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    chunks = {"out": b"", "err": b""}

    def drain(stream, key):
        chunks[key] = stream.read()

    readers = [threading.Thread(target=drain, args=(p.stdout, "out")),
               threading.Thread(target=drain, args=(p.stderr, "err"))]
    for r in readers:
        r.start()
    killed = []

    def kill():
        killed.append(True)
        p.kill()

    timer = threading.Timer(limit, kill)
    timer.start()
    _, status, usage = os.wait4(p.pid, 0)
    timer.cancel()
    for r in readers:
        r.join()
    p.returncode = os.waitstatus_to_exitcode(status)
    if killed:
        return None
    return _Finished(p.returncode, chunks["out"].decode(errors="replace"), chunks["err"].decode(errors="replace"),
                     usage.ru_maxrss / 1024.0)


def timing_seconds(js):
    """hankel's own `timing` field: a number, or a dict with a total (seconds or ms)."""
    if js is None:
        return None
    t = js.get("timing")
    if isinstance(t, (int, float)):
        return float(t)
    if isinstance(t, dict):
        for k in ("total_s", "total", "seconds", "identify_s", "wall_s"):
            if isinstance(t.get(k), (int, float)):
                return float(t[k])
        for k in ("total_ms", "ms"):
            if isinstance(t.get(k), (int, float)):
                return float(t[k]) / 1000.0
        nums = [v for k, v in t.items() if isinstance(v, (int, float)) and k.endswith("_s")]
        if nums:
            return float(sum(nums))
    return None


def load_model(path):
    m = json.loads(Path(path).read_text())
    a = np.array(m["a"], dtype=float)
    n = a.shape[0]
    b = np.array(m["b"], dtype=float).reshape(n, -1) if n else np.zeros((0, 0))
    c = np.array(m["c"], dtype=float).reshape(-1, n) if n else np.zeros((0, 0))
    d = np.array(m["d"], dtype=float).reshape(c.shape[0], b.shape[1])
    return a, b, c, d, m.get("dt")
