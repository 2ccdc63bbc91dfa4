"""Fixtures the test files share: the chapter's crane, its circle, the registry's
controllers built for them (as the experiments build them), and the chapter's quick job
run once."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from cranectl.control import registry
from cranectl.plant import CraneModel
from cranectl.reference import Circle


@pytest.fixture
def chapter_crane() -> CraneModel:
    """The ``chapter`` preset's crane model (a new one per test)."""
    return CraneModel("chapter")


@pytest.fixture
def chapter_circle() -> Circle:
    """The chapter's circle at the line length R_d = 0.6 m."""
    return Circle(R_d=0.6)


@pytest.fixture
def build(chapter_crane):
    """``build(name, **options)``: the registry's controller ``name`` at ts = 10 ms for the
    chapter's crane (its force limits; a model-based one designed on it at R_d = 0.6 m)."""

    def make(name, **kw):
        return registry.build(name, ts=0.01, u_max=chapter_crane.params.limits.u_max,
                              model=chapter_crane, R_d=0.6, **kw)

    return make


@pytest.fixture(scope="session")
def quick_job(tmp_path_factory):
    """``cranectl chapter --quick`` run once: its folder (``out``) and the results object
    the report was written from (``results``). The test files that read it are marked
    ``xdist_group("chapter-quick")``: pytest-xdist runs them in one process (the root
    conftest.py schedules by those groups), so the job runs once."""
    from cranectl.cli import main
    from cranectl.report import chapter_report as cr

    out = tmp_path_factory.mktemp("job") / "chapter"
    seen = {}
    real = cr.write

    def spy(dest, results, **kw):
        seen["results"] = results
        return real(dest, results, **kw)

    cr.write = spy
    try:
        code = main(["chapter", "--quick", "--out", str(out), "--quiet"])
    finally:
        cr.write = real
    assert code == 0
    return SimpleNamespace(out=out, results=seen["results"])
