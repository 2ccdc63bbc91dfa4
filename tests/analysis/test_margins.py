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


def test_split_delay_moves_the_command_delay_into_the_delay_target():
    from cranectl.margins import TARGETS, split_delay

    cond, (g, p, d) = split_delay("noisy-delay")  # a 2-sample delay
    assert cond.drive.delay == 0 and (g, p) == TARGETS[:2] and d == 3.0
    _, (_, _, d5) = split_delay(Conditions("c", EXACT_ENCODERS, Drive(delay=5)))
    assert d5 == 6.0  # one sample over the delay
    lab, targets = split_delay("lab")  # no delay: as they are
    assert targets == TARGETS and lab.drive is None


def test_shortfalls_are_the_axes_and_lines_that_miss_the_margins():
    from cranectl.margins import TARGETS, operating_lines, shortfalls, split_delay

    p = preset("chapter")
    assert operating_lines(p) == (0.05, 0.775, 1.5)
    good = load_config(CONFIGS / "chapter-drive.toml")
    # designed for 0.15 m to 1 m of line; at the crane's shortest, 5 cm, it misses them
    assert shortfalls(good, p, 0.01, "lab", lines=(0.15, 0.6, 1.0)) == []
    assert [m.split(":")[0] for m in shortfalls(good, p, 0.01, "lab")] == ["x_w at a 0.05 m line"]
    wind = preset("workshop")
    cfg = load_config(CONFIGS / "industrial-tuned.toml")
    miss = shortfalls(cfg, wind, 0.01, "industrial")
    # checked against the margins themselves, read line by line
    cond, (g, ph, d) = split_delay("industrial", TARGETS)
    expect = []
    for R in operating_lines(wind):
        for m in margins(cfg, wind, R, 0.01, cond, n=1000):
            which = [w for w, ok in (("gain", m.gain_db >= g), ("phase", m.phase_deg >= ph),
                                     ("delay", m.delay_samples >= d)) if not ok]
            if which:
                expect.append((R, m.axis, which))
    assert expect and len(miss) == len(expect)
    for (R, axis, which), line in zip(expect, miss):
        head, _, said = line.partition(": ")
        assert head == f"{axis} at a {R:g} m line"
        assert [part.split()[0] for part in said.split(", ")] == which  # each margin missed


def _adapted(name, source, target):
    from cranectl.control.config import packaged_config
    from cranectl.control.fit import adapt_config

    return adapt_config(packaged_config(name), preset(source), preset(target))


def test_stabilise_leaves_a_stable_config_as_it_is():
    from cranectl.margins import stabilise

    cfg = _adapted("industrial-drive", "industrial", "workshop")
    new, changes = stabilise(cfg, preset("workshop"), 0.01, "industrial")
    assert changes == [] and new == cfg


def test_stabilise_lowers_only_the_unstable_loop_until_it_keeps_its_margins():
    from cranectl.control.fit import moved_masses
    from cranectl.margins import STABLE, operating_lines, split_delay, stabilise

    wp = preset("workshop")
    cfg = _adapted("industrial-tuned", "industrial", "workshop")
    cond, (g, ph, d) = split_delay("industrial", STABLE)

    def axes_read(c):
        return [margins(c, wp, R, 0.01, cond, n=1000) for R in operating_lines(wp)]

    before = axes_read(cfg)
    # y_w unstable with the conditions' 2-sample delay: no margin, or less delay margin
    assert any(ms[1].gain_db <= 0 or ms[1].phase_deg <= 0 or ms[1].delay_samples < 2
               for ms in before)
    new, changes = stabilise(cfg, wp, 0.01, "industrial")
    assert len(changes) == 1 and changes[0].startswith("y_w: unstable")
    for ms in axes_read(new):  # read again, at a finer frequency grid than the search's
        y = ms[1]
        assert y.gain_db >= g and y.phase_deg >= ph and y.delay_samples >= d
    p, q = cfg.position, new.position
    assert (q.kp[0], q.kd[0], q.kp[2], q.kd[2]) == (p.kp[0], p.kd[0], p.kp[2], p.kd[2])
    m, b = moved_masses(wp)[1], wp.friction.viscous[1]
    w0, w = math.sqrt(p.kp[1] / m), math.sqrt(q.kp[1] / m)
    zeta0, zeta = (p.kd[1] + b) / (2 * math.sqrt(p.kp[1] * m)), (q.kd[1] + b) / (
        2 * math.sqrt(q.kp[1] * m))
    assert w < w0 and zeta <= zeta0 + 1e-9
    assert f"{w0:.3g} -> {w:.3g} rad/s" in changes[0]

    # the first step that keeps them: one step up in frequency, no damping tried keeps
    # them, nor, at this frequency, a damping above the one taken
    def y_at(wy, z):
        kd = max(2 * z * m * wy - b, 2 * z * m * wy / 20)
        return replace(new, position=replace(q, kp=(q.kp[0], m * wy * wy, q.kp[2]),
                                             kd=(q.kd[0], kd, q.kd[2])))

    def y_keeps(c):
        return all(ms[1].gain_db >= g and ms[1].phase_deg >= ph and ms[1].delay_samples >= d
                   for ms in axes_read(c))

    tried = sorted({zeta0, min(zeta0, 1.0), min(zeta0, 0.7)}, reverse=True)
    assert zeta == pytest.approx(next(z for z in tried if z <= zeta + 1e-9))
    assert not any(y_keeps(y_at(w / 0.85, z)) for z in tried)
    assert not any(y_keeps(y_at(w, z)) for z in tried if z > zeta + 1e-9)


def test_the_stabilised_loop_no_longer_chatters_at_the_shortest_line():
    """What the margins predict, in the simulated crane: the adapted config's cart loop,
    unstable at a 1 m line under the industrial conditions (rates estimated over 0.1 s,
    delay, drive lag), runs into a limit cycle between the drive's limits; the stabilised
    one holds still."""
    from cranectl.control.builder import controller_for
    from cranectl.margins import stabilise
    from cranectl.tune import Manoeuvre

    wp = preset("workshop")
    cfg = _adapted("industrial-tuned", "industrial", "workshop")
    new, _ = stabilise(cfg, wp, 0.01, "industrial")
    man = Manoeuvre(kind="p2p", duration=20, hold=12, distance=10, hoist=0.0)
    spread = []
    for c in (cfg, new):
        r = simulate(CraneModel(wp), controller_for(c, wp, 0.01, seed=1, warn=False),
                     man.reference(wp, 1.0), man.length(wp, 1.0), ts=0.01,
                     conditions="industrial", seed=1)
        last = r.time > r.time[-1] - 5
        spread.append(float(np.ptp(r["F_y"][last])))
    limit = wp.limits.u_max[1]
    assert spread[0] > limit  # the force swings across more than half its range
    assert spread[1] < 0.05 * limit
