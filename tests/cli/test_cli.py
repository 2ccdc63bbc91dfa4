"""The command line: working defaults, and one-line errors for a user's mistakes."""

import json

import numpy as np
import pytest

from cranectl.cli import main
from cranectl.sim import SimResult
from tests.in_process import cli as run


def test_help_lists_controllers_and_presets():
    code, out, _ = run("simulate", "--help")
    assert code == 0
    for name in ("pd", "pid+antiswing", "pd+fcmac+antiswing", "pd+albus+antiswing", "lqr+i",
                 "chapter", "inteco"):
        assert name in out


def test_simulate_writes_log_figure_and_summary(tmp_path, capsys):
    code = main(["simulate", "--duration", "3", "--out", str(tmp_path), "--quiet"])
    assert code == 0
    out = capsys.readouterr().out
    assert "RMS tracking error" in out and "peak swing" in out
    for f in ("run.npz", "run.csv", "run.json", "run.png", "summary.json"):
        assert (tmp_path / f).stat().st_size > 0
    r = SimResult.load(tmp_path / "run.npz")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["rms_e_x_w"] == pytest.approx(float(np.sqrt(np.mean((r["x_w"] - r["x_w_ref"]) ** 2))))


@pytest.mark.parametrize("args, needle", [
    (["--param", "M_c=-1"], "-1"),
    (["--R-d", "0"], "0.0"),
    (["--R-d", "-0.5"], "-0.5"),
    (["--h", "0.02"], "h=0.02"),
    (["--kp", "nan"], "nan"),
    (["--kd", "1,2"], "1,2"),
    (["--preset", "moon"], "moon"),
    (["--controller", "magic"], "magic"),
    (["--trajectory", "zigzag"], "zigzag"),
    (["--out", "/proc/forbidden/x"], "/proc/forbidden/x"),
    (["--duration", "-1"], "-1"),
    (["--gains", "foo"], "foo"),
    (["--seed=-1"], "--seed"),
    (["--seed", "x"], "--seed"),
    (["--duration", "abc"], "--duration"),
    (["--R-d", "1.6"], "outside the line range [0.05, 1.5]"),
    (["--trajectory", "p2p", "--R-d", "0.22", "--duration", "10"], "asks for R=0.04986 m"),
    (["--duration", "1e7"], "would need about"),
    (["--duration", "1e12"], "would need about"),
    (["--h", "1e-12"], "substeps per sample"),
    (["--ts", "1e12"], "substeps per sample"),
    (["--duration", "0.001"], "shorter than one sample"),
])
def test_bad_input_one_line_no_traceback(args, needle, tmp_path):
    """Each refused at once (a huge duration without allocating, absurd steps without
    hanging), with one line naming the bad value."""
    extra = [] if "--out" in args else ["--out", str(tmp_path / "o")]
    code, out, err = run("simulate", "--quiet", "--duration", "1", *extra, *args)
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert needle in lines[0]
    assert not (tmp_path / "o" / "run.npz").exists()


@pytest.mark.slow
def test_integrator_instability_is_reported_by_the_command(tmp_path):
    code, out, err = run("simulate", "--quiet", "--duration", "3", "--ts", "0.05", "--h", "0.05",
                         "--out", str(tmp_path))
    assert code == 1, err
    assert "integrator unstable: the RK4 step h=0.05 s is too large" in out
    assert "Traceback" not in err


def test_simulate_plans_its_run_once(tmp_path, monkeypatch):
    """The command checks the run before it builds anything, and the run takes that
    plan: plan_run is called once."""
    from cranectl.sim import checks, loop

    calls, real = [], checks.plan_run

    def counted(*a, **kw):
        calls.append(a)
        return real(*a, **kw)

    monkeypatch.setattr(checks, "plan_run", counted)
    monkeypatch.setattr(loop, "plan_run", counted)
    code, _, err = run("simulate", "--duration", "0.5", "--quiet", "--out", tmp_path / "o")
    assert code == 0, err
    assert len(calls) == 1


def test_a_plan_for_another_run_is_refused():
    from cranectl.control import registry
    from cranectl.plant import CraneModel
    from cranectl.reference import Circle
    from cranectl.sim import plan_run, simulate

    m, ctrl = CraneModel("chapter"), registry.build("pd", ts=0.01)
    for plan in (plan_run(2.0, 0.01, 1e-3), plan_run(1.0, 0.02, 1e-3)):
        with pytest.raises(ValueError, match="is not that of duration=1 s at ts=0.01 s"):
            simulate(m, ctrl, Circle(R_d=0.6), 1.0, ts=0.01, plan=plan)
    r = simulate(m, ctrl, Circle(R_d=0.6), 1.0, ts=0.01, plan=plan_run(1.0, 0.01, 1e-3))
    assert r.ok and len(r.time) == 101
