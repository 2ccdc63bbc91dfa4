"""A compiled run compiles the stages around its position law that it uses, and only
those: the others are no-ops of the same signature."""

import pytest

from cranectl.plant import CraneModel, _kernels
from cranectl.reference import Circle
from cranectl.sim import _fast, simulate


@pytest.mark.parametrize("name, used", [
    ("pd", set()),
    ("pd+fcmac+antiswing", set()),  # the anti-swing force is part of the step itself
    ("pd+damper", {_fast.S_SHIFT}),
])
def test_a_run_takes_the_stages_it_uses_and_no_others(name, used, build, monkeypatch):
    if not _kernels.COMPILED:
        pytest.skip("Numba not active")
    monkeypatch.setattr(_fast, "_stages", {})
    r = simulate(CraneModel("chapter"), build(name), Circle(R_d=0.6), 0.1)
    assert r.meta["engine"] == "compiled"
    assert {p for p, u in _fast._stages if u} == used
    assert {p for p, _ in _fast._stages} == set(_fast.STAGES)


def test_a_sensor_and_a_drive_are_stages_of_the_runs_that_have_them(build, monkeypatch):
    if not _kernels.COMPILED:
        pytest.skip("Numba not active")
    monkeypatch.setattr(_fast, "_stages", {})
    r = simulate(CraneModel("chapter"), build("pid"), Circle(R_d=0.6), 0.1,
                 conditions="noisy-delay", seed=1)
    assert r.meta["engine"] == "compiled"
    assert {_fast.S_MEASURE, _fast.S_DRIVE} <= {p for p, u in _fast._stages if u}


def test_one_compiled_loop_serves_every_combination_of_stages(build):
    """The stages are typed by their signatures, not as the function objects: a second
    combination of stages runs the loop already compiled (and a new process finds it in
    the cache)."""
    if not _kernels.COMPILED:
        pytest.skip("Numba not active")
    m = CraneModel("chapter")
    for name in ("pd", "pd+damper", "pid+antiswing"):
        assert simulate(m, build(name), Circle(R_d=0.6), 0.1).meta["engine"] == "compiled"
    assert len(_fast.closed_loop.signatures) == 1  # compiled here or loaded from the cache
