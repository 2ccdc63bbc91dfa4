"""The compensator's structure in a controller configuration: a tiled network per axis
and the switching ensemble, written, read back, built, conforming, run from the CLI."""

from dataclasses import replace

import numpy as np
import pytest

from cranectl.control._base import check_controller
from cranectl.control.config import (
    ConfigError,
    ControllerConfig,
    PositionConfig,
    build_controller,
    dumps,
    loads,
)
from cranectl.control.ensemble import PDSwitching
from cranectl.fcmac import FCMAC, AlbusCMAC, TiledFCMAC
from tests.in_process import cli


def _tiled_x(cfg, **kw):
    comp = cfg.compensator
    return cfg.replace(compensator=replace(comp, x=replace(comp.x, network="tiled", **kw)))


def test_tiled_network_in_a_config_round_trips_and_is_built():
    cfg = _tiled_x(ControllerConfig(), resolution=32, block=8, n_layers=4, w_init=1.5)
    back = loads(dumps(cfg))
    assert back == cfg
    ctrl = build_controller(back, ts=0.01, warn=False)
    nets = ctrl.inner.position.inner.nets
    assert isinstance(nets[0], TiledFCMAC) and isinstance(nets[1], FCMAC)
    assert nets[0].config.resolution == 32 and nets[0].config.n_layers == 4
    assert nets[0](np.zeros(5))[0] == pytest.approx(1.5)  # w_init: varphi sums to 1
    check_controller(ctrl)


def test_switching_ensemble_in_a_config_round_trips_and_conforms():
    cfg = ControllerConfig(position=PositionConfig(kind="pd+switching"))
    cfg = cfg.replace(switching=replace(cfg.switching, candidates=("dense20", "tiled16", "albus"),
                                        dwell=0.5, hysteresis=0.2))
    text = dumps(cfg)
    assert "[switching]" in text and 'candidates = ["dense20", "tiled16", "albus"]' in text
    back = loads(text)
    assert back == cfg
    ctrl = build_controller(back, ts=0.01, warn=False)
    pos = ctrl.inner.position
    assert isinstance(pos, PDSwitching)
    ens = pos.ensemble
    assert ens.names == ("dense20", "tiled16", "albus") and ens.dwell == 0.5
    assert [type(n) for n in ens.candidates["tiled16"]] == [TiledFCMAC] * 3
    assert isinstance(ens.candidates["albus"][2], AlbusCMAC)
    # the networks see the compensator's inputs: (4.12), 5 for x and y, 3 for R
    assert [n.config.n_inputs for n in ens.candidates["tiled16"]] == [5, 5, 3]
    check_controller(ctrl)


@pytest.mark.parametrize("section, text, needle", [
    ("switching", "hysteresis = 1.0", "switching.hysteresis must be a finite number in [0, 1)"),
    ("switching", 'candidates = ["dense20", "oak"]', "unknown structure 'oak'"),
    ("switching", 'initial = "albus"\ncandidates = ["dense20"]', "switching.initial"),
    ("switching", "lam = 0", "switching.lam must be a finite number > 0"),
    ("compensator.x", 'network = "tree"', "network must be one of"),
    ("compensator.x", 'network = "tiled"\nn_layers = 9', "n_layers must be <= block"),
    ("compensator.x", 'network = "tiled"\nrobust = "sigma"', "not offered by the tiled"),
])
def test_bad_structure_values_are_refused_naming_them(section, text, needle):
    with pytest.raises(ConfigError, match=needle.replace("[", r"\[").replace("(", r"\(")
                       .replace(")", r"\)")):
        loads(f"[{section}]\n{text}\n")


def test_albus_candidate_refuses_a_nonzero_initial_weight():
    cfg = ControllerConfig(position=PositionConfig(kind="pd+switching"))
    comp = cfg.compensator
    cfg = cfg.replace(compensator=replace(comp, R=replace(comp.R, w_init=-12.0)))
    with pytest.raises(ConfigError, match="albus starts at zero weights"):
        build_controller(cfg, warn=False)
    ok = cfg.replace(switching=replace(cfg.switching, candidates=("dense20", "tiled16")))
    ens = build_controller(ok, warn=False).inner.position.ensemble
    assert ens.candidates["tiled16"][2](np.array([0.6, 0.0, 0.0]))[0] == pytest.approx(-12.0)


def test_cli_simulates_the_switching_config(tmp_path):
    cfg = ControllerConfig(name="switch", position=PositionConfig(kind="pd+switching"))
    path = tmp_path / "sw.toml"
    cfg.save(path)
    code, out, err = cli("simulate", "--config", path, "--duration", "1", "--quiet",
                         "--out", tmp_path / "o")
    assert code == 0, err
    assert "switch on chapter" in out and ": ok" in out
    import csv

    with open(tmp_path / "o" / "run.csv") as fh:
        head = next(csv.reader(fh))
    assert "ctrl.driver" in head and "ctrl.J_tiled32" in head
