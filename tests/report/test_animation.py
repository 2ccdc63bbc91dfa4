"""The animation redraws only what moves when that gives the image a full redraw gives."""

import numpy as np

from cranectl._layout import STATE_NAMES
from cranectl.plant import CraneModel, preset
from cranectl.report.chapter_report import animate
from cranectl.sim.result import SimResult


def _sweep():
    """A crane run (states only) that crosses the rail's whole travel and past its left
    end, swinging: some frames have the payload well inside the axes, some at their edge."""
    lim = preset("chapter").limits
    t = np.linspace(0.0, 20.0, 2001)
    x = np.full((t.size, 10), 0.0)
    x[:, 0] = np.interp(t, [0, 10, 20], [0.0, lim.x[0] - 0.04, 0.3])
    x[:, 1] = 0.5 * np.sin(0.3 * t)
    x[:, 2] = 0.05 * np.sin(2.0 * t)
    x[:, 3] = 0.03 * np.cos(1.5 * t)
    x[:, 4] = 0.6 + 0.2 * np.sin(0.2 * t)
    ch = {n: x[:, i] for i, n in enumerate(STATE_NAMES)}
    ch.update(x_w_ref=x[:, 0].copy(), y_w_ref=x[:, 1].copy())
    return SimResult(t, ch, {}, {"preset": "chapter"}, "ok")


def test_frames_drawn_in_part_are_the_full_redraw(tmp_path):
    res = _sweep()
    full = animate(res, tmp_path / "full.gif", frames=16, title="t", full=True)
    part = animate(res, tmp_path / "part.gif", frames=16, title="t")
    assert full == 16 and 0 < part < 16  # both ways taken
    assert (tmp_path / "part.gif").read_bytes() == (tmp_path / "full.gif").read_bytes()
    # the payload path handed in is the one computed from the states
    model = CraneModel(preset("chapter"))
    pts = np.array([model.payload(res.states[k])[0] for k in range(len(res))])
    animate(res, tmp_path / "given.gif", frames=16, title="t", payload=pts)
    assert (tmp_path / "given.gif").read_bytes() == (tmp_path / "full.gif").read_bytes()
