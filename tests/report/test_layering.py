"""The layering: the report takes results and imports nothing from the experiment; the
simulator does not import the report; the experiment builds controllers from the one
registry."""

import subprocess
import sys

import numpy as np
import pytest

from cranectl.control import registry
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle


def _loaded_after(module: str) -> list[str]:
    code = (f"import sys, {module}; print(' '.join(m for m in sys.modules "
            f"if m.startswith('cranectl.')))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return p.stdout.split()


def test_report_imports_nothing_from_the_experiment():
    mods = _loaded_after("cranectl.report.chapter_report")
    assert not [m for m in mods if m.startswith("cranectl.experiments")]


def test_result_and_loop_do_not_import_the_report():
    mods = _loaded_after("cranectl.sim")
    assert not [m for m in mods if m.startswith("cranectl.report")]


@pytest.mark.parametrize("name", registry.names())
def test_every_registry_entry_builds_and_runs_a_sample(name):
    model = CraneModel(preset("chapter"))
    c = registry.build(name, ts=0.01, u_max=model.params.limits.u_max, model=model, R_d=0.6)
    x = np.zeros(10)
    x[4] = 0.6
    x[2] = 0.01
    ref = Circle(R_d=0.6)(0.0)
    c.reset()
    u = np.asarray(c(0.0, x, ref), float)
    assert u.shape == (3,) and np.all(np.isfinite(u))
    assert all(isinstance(float(v), float) for v in c.log.values())


def test_model_based_entry_needs_the_model():
    with pytest.raises(ValueError, match="lqr\\+i"):
        registry.build("lqr+i")


def test_experiment_runs_use_registry_names():
    from cranectl.experiments.chapter import ChapterSetup, run_specs

    from cranectl.control.config import ControllerConfig

    specs = run_specs(ChapterSetup())
    for spec in specs:  # a registry name, or (the tuned reading) a controller config
        assert spec.controller in registry.REGISTRY or (
            spec.controller == "config" and isinstance(spec.config, ControllerConfig))
    assert any(s.config is not None for s in specs) and any(s.config is None for s in specs)
