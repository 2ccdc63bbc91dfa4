"""The one builder (cranectl.control.builder.controller_for) and the one source of the
force limits: the crane's drives. A config or a registry controller may tighten them,
never widen them, and asking for more is said."""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import numpy as np
import pytest

from cranectl.control import registry
from cranectl.control.builder import DriveLimitWarning, controller_for
from cranectl.control.config import ControllerConfig, LimitsConfig, packaged_config
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle
from cranectl.sim import simulate
from cranectl.sim.batch import RunSpec, build_run

SRC = Path(__file__).resolve().parents[2] / "src" / "cranectl"


def _built(*args, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = controller_for(*args, **kw)
    return c, [w for w in caught if issubclass(w.category, DriveLimitWarning)]


def test_a_config_for_stronger_drives_is_limited_to_the_cranes_and_says_so():
    inteco = preset("inteco")
    cfg = packaged_config("chapter-tuned")  # made for the 40 N drives of the chapter's rig
    assert max(cfg.limits.u_max) > max(inteco.limits.u_max)
    ctrl, said = _built(cfg, inteco, 0.01)
    np.testing.assert_array_equal(ctrl.u_max, inteco.limits.u_max)
    np.testing.assert_array_equal(ctrl.u_min, -np.asarray(inteco.limits.u_max))
    assert len(said) == 1 and "'inteco'" in str(said[0].message)
    assert "[-40, -40, -40]" in str(said[0].message) and "[34, 34, 34]" in str(said[0].message)
    # a batch, a campaign and the tuner build through it: the run's crane limits them
    with pytest.warns(DriveLimitWarning, match="'inteco'"):
        _, ctrl, _ = build_run(RunSpec(controller=cfg, params="inteco", duration=0.1))
    np.testing.assert_array_equal(ctrl.u_max, inteco.limits.u_max)


def test_a_config_inside_the_drives_is_kept_as_it_is_and_nothing_is_said():
    chapter = preset("chapter")
    lim = LimitsConfig(u_min=(-30.0, -20.0, -35.0), u_max=(25.0, 20.0, 10.0))
    ctrl, said = _built(ControllerConfig(limits=lim), chapter, 0.01, warn=False)
    assert said == []
    np.testing.assert_array_equal(ctrl.u_max, lim.u_max)
    np.testing.assert_array_equal(ctrl.u_min, lim.u_min)
    # an asymmetric limit over the drive on one side only is cut on that side only
    lim = LimitsConfig(u_min=(-50.0, -20.0, -35.0), u_max=(25.0, 20.0, 10.0))
    ctrl, said = _built(ControllerConfig(limits=lim), chapter, 0.01, warn=False)
    assert len(said) == 1 and " on x:" in str(said[0].message)
    np.testing.assert_array_equal(ctrl.u_min, (-40.0, -20.0, -35.0))
    np.testing.assert_array_equal(ctrl.u_max, lim.u_max)


@pytest.mark.parametrize("name", ["pd", "pd+fcmac+antiswing", "pid+antiswing"])
def test_a_registry_controller_keeps_a_limit_tighter_than_the_drive(name):
    m = CraneModel("chapter")
    ctrl = registry.build(name, ts=0.01, u_max=(3.0, 2.0, 40.0), model=m, R_d=0.6)
    res = simulate(m, ctrl, Circle(R_d=0.6), 1.0)
    F = res.inputs
    assert np.abs(F[:, 0]).max() <= 3.0 + 1e-12 and np.abs(F[:, 1]).max() <= 2.0 + 1e-12
    assert np.abs(F[:, 0]).max() > 2.9  # it did push against it: the limit acted


def test_the_builder_takes_the_drive_by_default_and_limits_a_wider_ask():
    inteco = preset("inteco")
    pid, said = _built("pid", inteco, 0.01)
    assert said == []
    np.testing.assert_array_equal(pid.u_max, inteco.limits.u_max)  # its anti-windup limit
    lqi, _ = _built("lqr+i", inteco, 0.01, R_d=0.4)
    np.testing.assert_array_equal(lqi.u_max, inteco.limits.u_max)
    pid, said = _built("pid", inteco, 0.01, u_max=(20.0, 50.0, 30.0))
    assert len(said) == 1 and "[20, 50, 30]" in str(said[0].message) and "on y" in str(
        said[0].message)
    np.testing.assert_array_equal(pid.u_max, (20.0, 34.0, 30.0))
    with pytest.raises(ValueError, match="asks for more than the drives"):
        registry.build("pd", u_max=(50.0, 40.0, 40.0), model=CraneModel("chapter"))


def test_an_unknown_name_is_refused_naming_it():
    with pytest.raises(ValueError, match="unknown controller 'magic'"):
        controller_for("magic", preset("chapter"))
    with pytest.raises(TypeError, match="own gains"):
        controller_for("chapter-tuned", preset("chapter"), kp=(1.0, 1.0, 1.0))


def _calls_outside_the_catalogue():
    """(module, what) for every call that builds a controller from the registry or a
    config without the one builder."""
    out = []
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).as_posix()
        if rel in ("control/builder.py", "control/registry.py", "control/config.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").endswith("config"):
                if any(a.name == "build_controller" for a in node.names):
                    out.append((rel, "imports config.build_controller"))
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("build", "lqi_design")
                    and isinstance(node.func.value, ast.Name)
                    and node.func.value.id == "registry"):
                out.append((rel, f"calls registry.{node.func.attr}"))
    return out


def test_every_job_builds_through_the_one_builder():
    assert _calls_outside_the_catalogue() == []
