"""`cranectl run` and `cranectl rig serve` end to end, as a user types them."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cranectl.sim import SimResult

import cranectl

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
ENV = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}


def cli(*args, timeout=120):
    p = subprocess.run([sys.executable, "-m", "cranectl", *args], capture_output=True,
                       text=True, env=ENV, timeout=timeout, check=False)
    return p.returncode, p.stdout, p.stderr


def test_run_on_the_simulated_crane_writes_the_files_and_the_timing_table(tmp_path):
    out = tmp_path / "o"
    code, stdout, err = cli("run", "--rig", "sim", "--duration", "1", "--quiet", "--no-plot",
                            "--out", str(out))
    assert code == 0, err
    assert re.search(r"lateness +[\d.]+ +[\d.]+ +[\d.]+", stdout)
    assert "missed deadlines" in stdout and "RMS tracking error" in stdout
    for f in ("run.npz", "run.csv", "run.json", "timing.json", "faults.log", "summary.json"):
        assert (out / f).exists(), f
    r = SimResult.load(out / "run.npz")
    assert r.status == "ok" and len(r) >= 90
    assert json.loads((out / "summary.json").read_text())["timing"]["cycles"] == len(r)


def test_run_from_a_controller_configuration_file(tmp_path):
    from cranectl.control.config import ControllerConfig

    cfg = tmp_path / "ctrl.toml"
    ControllerConfig(name="rig-test").save(cfg)
    code, stdout, err = cli("run", "--config", str(cfg), "--duration", "0.5", "--quiet",
                            "--no-plot", "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert SimResult.load(tmp_path / "o" / "run.npz").status == "ok"


@pytest.mark.parametrize("args, word", [
    (("--rig", "serial:/dev/ttyS0"), "--rig must be sim or tcp://HOST:PORT, got 'serial:/dev/ttyS0'"),
    (("--duration", "-1"), "--duration must be a finite number > 0, got -1.0"),
    (("--preset", "nope"), "nope"),
])
def test_run_refuses_bad_input_in_one_line(tmp_path, args, word):
    code, stdout, err = cli("run", "--quiet", "--no-plot", "--out", str(tmp_path / "o"), *args)
    assert code == 2
    assert word in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o" / "run.npz").exists()


def test_run_refuses_a_rig_server_configured_otherwise(tmp_path):
    pytest.importorskip("pymodbus")
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0",
                          "--ts", "0.002"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=ENV)
    try:
        m = re.search(r"on 127\.0\.0\.1:(\d+) ", p.stdout.readline())
        assert m, p.stderr.read()
        code, _, err = cli("run", "--rig", f"tcp://127.0.0.1:{m.group(1)}", "--duration", "1",
                           "--quiet", "--no-plot", "--out", str(tmp_path / "o"))
        assert code == 2
        assert "refusing the rig" in err and "sample time 0.002 s, the loop runs at 0.01" in err
        assert "Traceback" not in err
    finally:
        from cranectl.realtime.server import stop_server_process

        stop_server_process(p)
