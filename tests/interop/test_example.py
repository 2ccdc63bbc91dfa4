"""The learning example runs end to end on a tiny budget, and its policy is the same on a
batch as on each observation."""

import re

import numpy as np
import pytest

from tests.interop.examples import load_example

pytest.importorskip("gymnasium")
pytest.importorskip("cma")



def _example():
    return load_example("learn_policy")


@pytest.fixture
def registry_kept():
    """The registry as it was: the example registers its policy in this process."""
    from cranectl.control import registry

    before = dict(registry.REGISTRY)
    yield
    registry.REGISTRY.clear()
    registry.REGISTRY.update(before)


def test_the_example_trains_prints_the_comparison_and_runs_the_campaign(capsys, tmp_path,
                                                                       registry_kept):
    ex = _example()
    out_dir = tmp_path / "campaign"
    assert ex.main(["--generations", "1", "--popsize", "2", "--train", "2", "--test", "1",
                    "--campaign", "1", "--workers", "1", "--out", str(out_dir)]) == 0
    out = capsys.readouterr().out
    summary = (out_dir / "summary.md").read_text()
    assert "| learned-linear | model-free | 1 |" in summary and "| tuned |" in summary
    assert summary in out
    out = out[:out.index("# Campaign summary")]
    rows = re.findall(r"^\| (.+?) \| (\S+) \| (\S+) \| (\S+) \|$", out, re.M)
    names = [r[0] for r in rows if r[0] not in ("controller", "---")]
    assert names == ["learned linear policy (CMA-ES)", "chapter-tuned (PD + FCMAC)",
                     "pid+antiswing (the chapter's)"]
    for r in rows[2:]:
        assert all(np.isfinite(float(v)) for v in r[1:])


def test_the_linear_policy_is_the_same_on_a_batch():
    ex = _example()
    rng = np.random.default_rng(0)
    pol = ex.LinearPolicy(rng.normal(size=11) * ex.SCALE)
    O = rng.normal(size=(6, 19))
    B = pol(O)
    assert B.shape == (6, 3)
    for o, b in zip(O, B):
        np.testing.assert_array_equal(pol(o), b)
    # the hold force is the last weight, on F_R alone
    z = np.zeros(19)
    np.testing.assert_array_equal(ex.LinearPolicy(np.r_[np.zeros(10), 12.0])(z), [0, 0, -12.0])


def test_bad_budgets_and_an_existing_campaign_directory_are_refused(tmp_path):
    ex = _example()
    for argv in (["--generations", "0"], ["--campaign", "-1"], ["--out", str(tmp_path)]):
        with pytest.raises(SystemExit) as e:
            ex.main(argv)
        assert e.value.code == 2
