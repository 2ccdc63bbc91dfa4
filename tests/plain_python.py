"""Run a script twice, compiled and as plain Python (``CRANECTL_NO_NUMBA=1``), each in
its own process, and compare what it printed (JSON)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import cranectl


def run_script(script: str, no_numba: bool) -> dict:
    src = str(Path(cranectl.__file__).resolve().parent.parent)
    env = {k: v for k, v in os.environ.items() if k != "CRANECTL_NO_NUMBA"}
    env["PYTHONPATH"] = src
    if no_numba:
        env["CRANECTL_NO_NUMBA"] = "1"
    p = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def assert_close(a, b, path=""):
    """Nested dicts and lists of numbers agree to 1e-9 relative."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            assert_close(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, list) and a and isinstance(a[0], (list, dict)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_close(x, y, f"{path}[{i}]")
    else:
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=path)


def compiled_and_plain(script: str) -> tuple[dict, dict]:
    return run_script(script, False), run_script(script, True)
