"""The committed generated code (src/cranectl/plant/_generated.py) is what
tools/derive_model.py produces now."""

from __future__ import annotations

import importlib.util
import pathlib
import re

import numpy as np
import pytest

from cranectl.plant import _generated

from ._support import random_q, random_qd

# one process for both tests: they share the regenerated code (a module fixture, 2-3 s)
pytestmark = pytest.mark.xdist_group("generated")

ROOT = pathlib.Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "derive_model.py"
#: the file in the repository (the installed module's copy if the tests run elsewhere)
COMMITTED = ROOT / "src" / "cranectl" / "plant" / "_generated.py"
if not COMMITTED.exists():  # pragma: no cover
    COMMITTED = pathlib.Path(_generated.__file__)


def _sympy():
    return pytest.importorskip(
        "sympy", reason="sympy (extra 'derive') is needed to regenerate the model code")


def _load(path: pathlib.Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory) -> tuple[str, object]:
    """(text, module) of the code generate() writes now."""
    _sympy()
    if not TOOL.exists():
        pytest.skip(f"the derivation tool is not present at {TOOL}")
    code = _load(TOOL, "_derive_model_under_test").generate()
    path = tmp_path_factory.mktemp("regenerated") / "_regenerated_model.py"
    path.write_text(code)
    return code, _load(path, "_regenerated_model")


def _header_sympy_version(code: str) -> str | None:
    m = re.search(r"^sympy (\S+?)\.? q = ", code, flags=re.MULTILINE)
    return m.group(1) if m else None


def test_generated_code_is_up_to_date(regenerated):
    """Same text when the sympy version in the committed header is the installed one;
    with another sympy (whose simplification and CSE may print differently) the
    regenerated functions must instead agree numerically with the committed ones."""
    code, mod = regenerated
    committed = COMMITTED.read_text()
    version = _header_sympy_version(committed)
    assert version is not None, "the generated file's header does not name its sympy version"
    if version == _sympy().__version__:
        assert code == committed, (
            f"{COMMITTED} is stale: run python tools/derive_model.py")
    else:
        _compare_numerically(mod)


def test_regenerated_code_agrees_numerically(regenerated):
    """Whatever the sympy version: M, C, G, bias, energy and payload of the regenerated
    code agree with the committed module to 1e-12 at random states."""
    _compare_numerically(regenerated[1])


def _compare_numerically(new):
    committed = _load(COMMITTED, "_committed_model")
    rng = np.random.default_rng(71)
    p = np.array([6.5, 0.8, 1.3, 9.81, 0.7])  # [M_s, M_w, M_c, g, J_R]
    for _ in range(200):
        q, qd = random_q(rng), random_qd(rng)
        calls = [
            ("mass_matrix_into", (q, p), (5, 5)),
            ("coriolis_matrix_into", (q, qd, p), (5, 5)),
            ("gravity_into", (q, p), (5,)),
            ("bias_into", (q, qd, p), (5,)),
            ("energy_into", (q, qd, p), (2,)),
            ("payload_into", (q, qd), (6,)),
        ]
        for fname, args, shape in calls:
            a = getattr(committed, fname)(*args, np.empty(shape))
            b = getattr(new, fname)(*args, np.empty(shape))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=fname)
