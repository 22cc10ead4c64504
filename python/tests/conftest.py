"""Shared fixtures: the repository's data folder and the `hankel` command-line binary."""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data"


@pytest.fixture(scope="session")
def data_dir():
    return DATA


@pytest.fixture(scope="session")
def dryer():
    """DaISy's dryer record (Ljung): u, y, 1000 samples; sample time 0.08 s by convention."""
    d = np.loadtxt(DATA / "daisy" / "dryer.dat")
    return d[:, 0].copy(), d[:, 1].copy()


def _hankel_bin():
    given = os.environ.get("HANKEL_BIN")
    if given:
        if not Path(given).is_file():
            raise RuntimeError(f"HANKEL_BIN={given} is not a file")
        return given
    for candidate in (ROOT / "target" / "release" / "hankel", shutil.which("hankel")):
        if candidate and Path(candidate).is_file():
            return str(candidate)
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the hankel binary (HANKEL_BIN, else target/release/hankel, else the PATH's);
    skips the test when there is none and HANKEL_BIN is unset."""
    exe = _hankel_bin()
    if exe is None:
        pytest.skip("no hankel binary (set HANKEL_BIN or build with cargo build --release -p hankel)")

    def run(*args, cwd=None):
        proc = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, cwd=cwd)
        if proc.returncode != 0:
            raise AssertionError(f"hankel {' '.join(map(str, args))} failed: {proc.stderr}")
        return proc

    return run
