"""The margins of a sampled loop response read in one pass over the grid
(:func:`cranectl.margins.frd_margins`) are python-control's, read from the same response
by :func:`control.stability_margins`: equal on the packaged configs' loops, and on
loops whose margins are known in closed form."""

import itertools
import math

import numpy as np
import pytest

from cranectl.control.config import packaged_config
from cranectl.margins import frd_margins, loop_responses, operating_lines, split_delay
from cranectl.plant import preset


def _python_control(resp, omega, dt=None):
    import control  # (with matplotlib, a second to import: only where it is used)

    gm, pm, _sm, wpc, wgc, _ws = control.stability_margins(control.frd(resp, omega, dt=dt))
    return tuple(float(v) for v in (gm, pm, wpc, wgc))


def _same(a, b):
    return all((math.isnan(x) and math.isnan(y)) or x == y for x, y in zip(a, b))


@pytest.mark.parametrize("name, crane, conditions", [
    ("chapter-base", "chapter", None),
    ("chapter-drive", "inteco", "noisy-delay"),
    ("chapter-tuned", "workshop", "industrial"),  # unstable there: margins below 0
    ("industrial-drive", "industrial", "industrial"),
    ("industrial-tuned-aff", "workshop", "noisy-delay"),
])
def test_the_packaged_configs_loops_have_python_controls_margins(name, crane, conditions):
    cfg, p = packaged_config(name), preset(crane)
    cond, _ = split_delay(conditions)
    for R, n in itertools.product(operating_lines(p), (300, 1000)):
        w, L = loop_responses(cfg, p, R, 0.01, cond, n=n)
        for i in range(3):
            ours, theirs = frd_margins(L[:, i], w), _python_control(L[:, i], w, dt=0.01)
            assert _same(ours, theirs), (R, n, i, ours, theirs)


def test_loops_with_known_margins():
    w = np.linspace(1e-3, 30.0, 3000)
    s = 1j * w
    # k / (s (s + 1)^2): the phase is -180 deg at w = 1, where |L| = k / 2, so GM = 2 / k;
    # |L| = 1 where w (1 + w^2) = k, and there the phase is -90 - 2 atan(w) deg
    for k in (0.5, 1.0, 1.5):
        resp = k / (s * (s + 1) ** 2)
        gm, pm, wpc, wgc = frd_margins(resp, w)
        assert gm == pytest.approx(2.0 / k, rel=1e-6) and wpc == pytest.approx(1.0, rel=1e-6)
        wc = float(np.real([r for r in np.roots([1.0, 0.0, 1.0, -k]) if abs(r.imag) < 1e-12][0]))
        assert wgc == pytest.approx(wc, rel=1e-6)
        assert pm == pytest.approx(90.0 - 2.0 * math.degrees(math.atan(wc)), abs=1e-4)
        assert _same((gm, pm, wpc, wgc), _python_control(resp, w))
    # a gain below 1 everywhere: no gain crossover, no phase margin to read
    gm, pm, wpc, wgc = frd_margins(0.5 / (s + 1), w)
    assert math.isinf(pm) and math.isnan(wgc) and math.isinf(gm) and math.isnan(wpc)
    # an integrator: phase -90 deg everywhere, PM 90 deg at w = 1, no phase crossover
    gm, pm, wpc, wgc = frd_margins(1.0 / s, w)
    assert pm == pytest.approx(90.0) and wgc == pytest.approx(1.0, rel=1e-6)
    assert math.isinf(gm) and math.isnan(wpc)
