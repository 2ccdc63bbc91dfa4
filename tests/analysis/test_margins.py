"""Stability margins: the linearised loop's delay margin is where the crane, simulated
with a delay in its drive, stops settling; the CLI prints them."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cranectl.control.config import AdaptiveFFConfig, build_controller, load_config
from cranectl.margins import margins, meets
from cranectl.plant import CraneModel, preset
from cranectl.reference import PointToPoint
from cranectl.sim.conditions import Conditions, Drive, Sensing
from cranectl.sim.loop import simulate
from tests.in_process import cli

CONFIGS = Path(__file__).resolve().parents[2] / "src" / "cranectl" / "configs"
EXACT_ENCODERS = Sensing(position_step=0.0, angle_step=0.0)  # estimated rates, no rounding


def _linear_config():
    """chapter-drive's linear part, with the stiffer x gains of its first design (K_p
    1000, K_d 30: x then has the least margin, a few samples): PD + the lean-estimating
    damper (no learning)."""
    cfg = load_config(CONFIGS / "chapter-drive.toml")
    return replace(cfg, position=replace(cfg.position, kind="pd", feedforward=(0, 0, -12.753),
                                         kp=(1000.0, 500.0, 800.0), kd=(30.0, 25.0, 30.0)),
                   antiswing=replace(cfg.antiswing, entry_time=0.0),
                   adaptive_ff=AdaptiveFFConfig())


def _settles(cfg, params, delay: int) -> bool:
    ref = PointToPoint((0.0, 0.0, 0.6), (0.01, 0.01, 0.6), t0=0.5, duration=0.5)
    res = simulate(CraneModel(params), build_controller(cfg, warn=False), ref, 20.0,
                   conditions=Conditions("c", EXACT_ENCODERS, Drive(delay=delay)))
    t = res.time
    e = np.abs(res["x_w"] - res["x_w_ref"])
    return bool(e[t > 15].max() < 0.1 * e[(t > 5) & (t < 10)].max())


def test_the_delay_margin_is_where_the_simulated_crane_stops_settling():
    cfg, p = _linear_config(), preset("chapter").viscous_only()  # the linearised plant's
    m = margins(cfg, p, 0.6, 0.01, Conditions("c", EXACT_ENCODERS))
    dm = m[0].delay_samples  # x_w has the least
    assert dm == min(x.delay_samples for x in m)
    assert 2 < dm < 10 and dm != math.floor(dm)
    assert _settles(cfg, p, math.floor(dm))
    assert not _settles(cfg, p, math.ceil(dm))


def test_the_gain_margin_is_where_the_simulated_crane_stops_settling():
    cfg, p = _linear_config(), preset("chapter").viscous_only()
    cond = Conditions("c", EXACT_ENCODERS, Drive(delay=3))
    gm = margins(cfg, p, 0.6, 0.01, cond)[0].gain_db
    assert math.isfinite(gm) and gm > 0

    def scaled(f):
        return replace(cfg, position=replace(cfg.position, kp=tuple(f * np.array(cfg.position.kp)),
                                             kd=tuple(f * np.array(cfg.position.kd))),
                       antiswing=cfg.antiswing)

    # the rail's loop gain scales with the PD's gains (the damper's terms scale with them)
    k = 10 ** (gm / 20)
    ref = PointToPoint((0.0, 0.0, 0.6), (0.01, 0.0, 0.6), t0=0.5, duration=0.5)

    def grows(f):
        res = simulate(CraneModel(p), build_controller(scaled(f), warn=False), ref, 20.0,
                       conditions=cond)
        t, e = res.time, np.abs(res["x_w"] - res["x_w_ref"])
        return not res.ok or e[t > 15].max() > 0.5 * e[(t > 5) & (t < 10)].max()

    assert not grows(0.8 * k)
    assert grows(1.25 * k)


def test_packaged_drive_config_meets_the_margins_and_the_stiff_one_does_not():
    p = preset("chapter")
    assert meets(margins(load_config(CONFIGS / "chapter-drive.toml"), p, 0.6, 0.01, "lab"))
    # the packaged tuned config, tuned with the margins in its cost, meets them too
    assert meets(margins(load_config(CONFIGS / "chapter-tuned.toml"), p, 0.6, 0.01, "lab"))
    stiff = load_config(CONFIGS / "chapter-drive.toml")  # with the exact-state tuning's gains
    stiff = replace(stiff, position=replace(stiff.position, kp=(16783.0, 19580.0, 3014.0),
                                            kd=(422.0, 16.8, 43.6)))
    assert not meets(margins(stiff, p, 0.6, 0.01, "lab"))


def test_cli_prints_the_margins_and_refuses_bad_values(tmp_path):
    code, out, err = cli("margins", "--config", CONFIGS / "chapter-drive.toml")
    assert code == 0, err
    assert "delay margin [samples]" in out and "x_w" in out
    assert "line 0.775 m" in out  # the middle of the chapter crane's 0.05-1.5 m
    code, out, err = cli("margins", "--config", CONFIGS / "industrial-drive.toml",
                         "--plant", "industrial")
    assert code == 0 and "line 7 m" in out, err
    for bad in (["--R-d", "-1"], ["--conditions", "windy"], ["--R-d", "1.6"]):
        code, _, err = cli("margins", "--config", CONFIGS / "chapter-drive.toml", *bad)
        assert code == 2 and "Traceback" not in err
        assert bad[0] in err


@pytest.mark.parametrize("kind", ["chapter", "force"])
def test_other_antiswing_laws_are_in_the_loop(kind):
    cfg = load_config(CONFIGS / "chapter-base.toml")
    a = replace(cfg.antiswing, kind="chapter") if kind == "chapter" else \
        replace(cfg.antiswing, kind="damper", composition="force", entry_time=0.0)
    none = replace(cfg, antiswing=replace(cfg.antiswing, kind="none"))
    m = margins(replace(cfg, antiswing=a), preset("chapter"), 0.6, 0.01, "ideal")
    m0 = margins(none, preset("chapter"), 0.6, 0.01, "ideal")
    assert abs(m[0].phase_deg - m0[0].phase_deg) > 0.5  # the swing terms change x_w's loop
    assert m[2] == m0[2]  # and not the line's
