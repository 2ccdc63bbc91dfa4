"""The controller configuration: validation, TOML round trip, building, limits, the
FCMAC options and the inert-compensator warning."""

import math
import warnings

import numpy as np
import pytest

from cranectl.control.config import (
    AntiSwingConfig,
    CompensatorConfig,
    ConfigError,
    ControllerConfig,
    LimitsConfig,
    NetworkConfig,
    PositionConfig,
    build_controller,
    check_effect,
    dumps,
    fitted_compensator,
    load_config,
    loads,
)
from cranectl.plant import preset
from cranectl.reference import RefSample


def _ref():
    q = np.zeros(5)
    q[4] = 0.6
    return RefSample(q, np.zeros(5), np.zeros(5))


def _x(**kw):
    x = np.zeros(10)
    x[4] = 0.6
    for k, v in kw.items():
        x[["x_w", "y_w", "alpha", "beta", "R", "x_w_dot", "y_w_dot", "alpha_dot", "beta_dot",
           "R_dot"].index(k)] = v
    return x


def test_toml_round_trip_keeps_every_value(tmp_path):
    cfg = ControllerConfig(
        name="rt", position=PositionConfig(kp=(1.0, 2.0, 3.0), feedforward=(0.0, 0.0, -12.5)),
        antiswing=AntiSwingConfig(zeta=(0.5, 0.9), t_return=math.inf, composition="force"),
        limits=LimitsConfig(u_min=(-10.0, -20.0, -30.0), u_max=(5.0, 20.0, 1.0),
                            rate_max=(100.0, math.inf, 50.0)),
        compensator=CompensatorConfig(seed=3, x=NetworkConfig(inputs=("x_w", "e_x_w"),
                                                              lo=(-1, -0.1), hi=(1, 0.1), k_w=7)))
    assert loads(dumps(cfg)) == cfg
    cfg.save(tmp_path / "c.toml")
    assert load_config(tmp_path / "c.toml") == cfg


@pytest.mark.parametrize("text, word", [
    ("[position]\nkp = [1, 2]", "position.kp"),
    ("[position]\nkind = \"lqr\"", "position.kind"),
    ("[limits]\nu_min = [1, 0, 0]\nu_max = [1, 1, 1]", "u_min"),
    ("[compensator.x]\ninputs = [\"x_w\", \"speed\"]\nlo=[0,0]\nhi=[1,1]", "speed"),
    ("[antiswing]\nzeta = [0.7, -1]", "zeta"),
    ("[antiswing]\ncolour = 1", "colour"),
    ("[antiswing]\nentry_time = -2", "entry_time"),
    ("[antiswing]\nentry_time = 5\ncomposition = \"force\"", "entry_time=5.0 needs"),
    ("name = ", "TOML"),
])
def test_bad_config_errors_name_the_value(text, word):
    with pytest.raises(ConfigError, match=word):
        loads(text)


def test_missing_file_is_a_one_line_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


@pytest.mark.parametrize("content, word", [(b"", "empty"), (b"  \n\n", "empty"),
                                           (b"\xff\xfe\x00binary", "not a TOML text")])
def test_empty_or_binary_config_file_is_refused_naming_the_file(tmp_path, content, word):
    p = tmp_path / "c.toml"
    p.write_bytes(content)
    with pytest.raises(ConfigError, match=word) as e:
        load_config(p)
    assert "c.toml" in str(e.value)


def test_asymmetric_force_limits_and_rate_limits_act_and_are_logged():
    lim = LimitsConfig(u_min=(-3.0, -40.0, -40.0), u_max=(1.0, 40.0, 40.0),
                       rate_max=(math.inf, 100.0, math.inf))
    cfg = ControllerConfig(position=PositionConfig(kind="pd", kp=(400, 400, 10)),
                           antiswing=AntiSwingConfig(kind="none"), limits=lim)
    c = build_controller(cfg, ts=0.01)
    u = c(0.0, _x(x_w=-0.1, y_w=-0.1), _ref())  # PD asks +40 N on x and y
    assert u[0] == 1.0 and c.log["lim_x"] == 1.0
    assert u[1] == 40.0 and c.log["lim_y"] == 0.0
    u = c(0.0, _x(x_w=0.1, y_w=0.1), _ref())  # PD asks -40 N: y may fall 1 N per sample
    assert u[0] == -3.0 and u[1] == pytest.approx(39.0) and c.log["rate_lim_y"] == 1.0


def test_feedforward_is_added_to_the_position_law():
    cfg = ControllerConfig(position=PositionConfig(kind="pd", feedforward=(1.0, -2.0, -12.75)),
                           antiswing=AntiSwingConfig(kind="none"))
    np.testing.assert_allclose(build_controller(cfg)(0.0, _x(), _ref()), [1.0, -2.0, -12.75])


def test_initial_weights_set_the_compensators_output():
    comp = CompensatorConfig(R=NetworkConfig(inputs=("R", "R_dot", "e_R"), lo=(0, -1, -1),
                                             hi=(2, 1, 1), w_init=12.75))
    cfg = ControllerConfig(compensator=comp, antiswing=AntiSwingConfig(kind="none"))
    c = build_controller(cfg)
    c.learning = False
    u = c(0.0, _x(), _ref())
    assert u[2] == pytest.approx(-12.75) and u[0] == 0.0


def test_inputs_left_out_of_a_network_do_not_reach_it():
    """With the angles out of the X network its output cannot depend on alpha."""
    ins = ("x_w", "x_w_dot", "e_x_w")
    comp = CompensatorConfig(x=NetworkConfig(inputs=ins, lo=(-1, -1, -1), hi=(1, 1, 1)))
    with_angles = CompensatorConfig()
    outs = {}
    for key, cp in (("without", comp), ("with", with_angles)):
        cfg = ControllerConfig(compensator=cp, antiswing=AntiSwingConfig(kind="none"))
        c = build_controller(cfg)
        for _ in range(50):  # learn something non-zero
            c(0.0, _x(x_w=0.05, alpha=0.02), _ref())
        c.learning = False
        outs[key] = [c(0.0, _x(x_w=0.05, alpha=a), _ref())[0] for a in (-0.04, 0.0, 0.04)]
    assert np.ptp(outs["without"]) == 0.0
    assert np.ptp(outs["with"]) > 1e-6


def test_per_axis_gains_reach_their_networks():
    comp = fitted_compensator(LimitsConfig(), k_w=3.0)
    comp = comp.__class__(seed=0, x=comp.x, y=NetworkConfig(**{**comp.y.__dict__, "k_w": 9.0}),
                          R=comp.R)
    c = build_controller(ControllerConfig(compensator=comp, antiswing=AntiSwingConfig(kind="none")))
    nets = [s.net for s in c.inner.position.selectors] if hasattr(c.inner, "position") else \
        [s.net for s in c.inner.selectors]
    assert [n.config.k_w for n in nets] == [3.0, 9.0, 3.0]


def test_inert_compensator_is_warned_about_with_the_reason():
    big = preset("industrial")
    lim = LimitsConfig.of_crane(big, v_max=(1.0, 0.6, 0.15))
    cfg = ControllerConfig(limits=lim)  # the lab's ranges and gains on a 30 m crane
    reasons = check_effect(cfg)
    assert any("k_w" in r and "PD alone" in r for r in reasons)
    assert any("input x_w" in r for r in reasons)
    with pytest.warns(UserWarning, match="compensator"):
        build_controller(cfg)
    fitted = cfg.replace(compensator=fitted_compensator(lim, k_w=2e5))
    assert not any("input" in r for r in check_effect(fitted))
    assert not any("k_w" in r for r in check_effect(fitted))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lab = LimitsConfig.of_crane(preset("chapter"))
        build_controller(ControllerConfig(limits=lab, compensator=fitted_compensator(lab)))


@pytest.mark.parametrize("kind", ["pd", "pid", "pd+fcmac"])
@pytest.mark.parametrize("antiswing", ["none", "chapter", "damper"])
def test_built_controllers_keep_the_controller_contract(kind, antiswing):
    from cranectl.control._base import check_controller

    lim = LimitsConfig(rate_max=(2000.0, 2000.0, math.inf), u_min=(-30.0, -40.0, -40.0))
    cfg = ControllerConfig(position=PositionConfig(kind=kind, ki=(1.0, 1.0, 1.0)),
                           antiswing=AntiSwingConfig(kind=antiswing), limits=lim)
    check_controller(build_controller(cfg, ts=0.01))


def test_record_logs_the_weights_and_firing_strengths():
    from cranectl.control.config import ControllerConfig, build_controller
    from cranectl.reference import Circle

    c = build_controller(ControllerConfig(), ts=0.01, warn=False, record=True)
    x = np.zeros(10)
    x[4] = 0.6
    c.reset()
    c(0.0, x, Circle(R_d=0.6)(0.0))
    n = ControllerConfig().compensator.x.n_rules
    phi = [c.log[f"phi_x_{i}"] for i in range(n)]
    assert len([k for k in c.log if k.startswith("W_R_")]) == n
    assert sum(phi) == pytest.approx(1.0)  # normalised firing strengths
