"""Configuration validation: every bad value is refused with a message that names it."""

import math
import re

import numpy as np
import pytest

from cranectl.fcmac import (
    FCMAC,
    AlbusCMAC,
    AlbusConfig,
    FCMACConfig,
    FCMACParams,
    init_params,
    update,
)

FCMAC_BAD = [
    ("n_inputs", 0),
    ("n_inputs", 2.5),
    ("n_inputs", True),
    ("n_outputs", 0),
    ("n_rules", -3),
    ("law", "gradient"),
    ("k_w", -1),
    ("k_w", 0.0),
    ("k_w", math.inf),
    ("k_w", "10"),
    ("k_c", -0.1),
    ("k_b", math.nan),
    ("sigma_min", 0.0),
    ("robust", "leakage"),
    ("sigma_mod", -1.0),
    ("deadzone", 0),
    ("w_max", math.inf),
    ("init", "grid"),
    ("init_width", -0.3),
]


@pytest.mark.parametrize(("name", "value"), FCMAC_BAD)
def test_fcmac_config_names_the_bad_value(name, value):
    kw = {"n_inputs": 3, name: value}
    with pytest.raises(ValueError) as info:
        FCMACConfig(**kw)
    msg = str(info.value)
    assert f"FCMACConfig.{name}" in msg and repr(value) in msg
    assert "\n" not in msg


def test_example_message_from_the_brief():
    msg = "FCMACConfig.k_w must be a finite positive number, got -1"
    with pytest.raises(ValueError, match=re.escape(msg)):
        FCMACConfig(3, k_w=-1)


@pytest.mark.parametrize(
    ("lo", "hi", "pattern"),
    [
        ((0, 0, 0), (1, 1), r"FCMACConfig\.hi .* 3 finite numbers, got \(1, 1\)"),
        ((0, math.nan, 0), (1, 1, 1), r"FCMACConfig\.lo .*nan"),
        ((0, 2, 0), (1, 1, 1), r"FCMACConfig\.lo\[1\] must be < hi\[1\], got lo=2\.0, hi=1\.0"),
        ((0, 1, 0), (1, 1, 1), r"lo\[1\] must be < hi\[1\]"),
        ("abc", (1, 1, 1), r"FCMACConfig\.lo .*'abc'"),
    ],
)
def test_fcmac_range_validation(lo, hi, pattern):
    with pytest.raises(ValueError, match=pattern):
        FCMACConfig(3, lo=lo, hi=hi)


def test_range_defaults_and_broadcast():
    assert FCMACConfig(2).lo == (0.0, 0.0) and FCMACConfig(2).hi == (1.0, 1.0)
    cfg = FCMACConfig(3, lo=-2, hi=[1, 2, 3])
    assert cfg.lo == (-2.0, -2.0, -2.0) and cfg.hi == (1.0, 2.0, 3.0)
    assert cfg == FCMACConfig(3, lo=(-2, -2, -2), hi=(1, 2, 3))
    hash(cfg)


ALBUS_BAD = [
    ("n_inputs", 0),
    ("resolution", 0),
    ("n_tilings", -1),
    ("memory_size", 0),
    ("memory_size", 12.5),
    ("k_w", -2.0),
]


@pytest.mark.parametrize(("name", "value"), ALBUS_BAD)
def test_albus_config_names_the_bad_value(name, value):
    with pytest.raises(ValueError) as info:
        AlbusConfig(**{"n_inputs": 2, name: value})
    assert f"AlbusConfig.{name}" in str(info.value) and repr(value) in str(info.value)


def test_albus_refuses_an_unhashed_table_that_is_too_big():
    # 8 tilings * 7^8 cells = 46118408 weights
    with pytest.raises(ValueError, match=r"AlbusConfig\.memory_size=None .* 46118408 weights"):
        AlbusConfig(8, resolution=6, n_tilings=8)
    assert AlbusConfig(8, resolution=6, n_tilings=8, memory_size=4096).n_weights == 4096


def test_runtime_arguments_are_checked():
    cfg = FCMACConfig(3)
    p = init_params(cfg, 0)
    net = FCMAC(cfg)
    for dt in (0.0, -0.01, math.nan):
        with pytest.raises(ValueError, match=r"dt must be a finite positive number, got"):
            update(cfg, p, np.zeros(3), [1.0], dt)
        with pytest.raises(ValueError, match="dt must be"):
            net.learn(np.zeros(3), [1.0], dt)
    with pytest.raises(ValueError, match=r"r must have shape \(1,\)"):
        update(cfg, p, np.zeros(3), [1.0, 2.0], 0.01)
    with pytest.raises(ValueError, match=r"s must have shape \(3,\)"):
        update(cfg, p, np.zeros(4), [1.0], 0.01)
    with pytest.raises(ValueError, match="finite"):
        net.learn([0.0, np.nan, 0.0], [1.0], 0.01)
    with pytest.raises(ValueError, match="finite"):
        net.learn([0.0, 0.0, 0.0], [np.inf], 0.01)
    assert np.all(net.params.W == 0)  # nothing was applied
    with pytest.raises(ValueError, match=r"FCMACParams\.c must have shape \(20, 3\)"):
        net.params = FCMACParams(p.W, np.zeros((20, 4)), p.sigma)
    with pytest.raises(ValueError, match=r"FCMACParams\.sigma must be > 0"):
        net.params = FCMACParams(p.W, p.c, -p.sigma)
    with pytest.raises(TypeError):
        FCMAC(AlbusConfig(3))
    with pytest.raises(TypeError):
        AlbusCMAC(cfg)
    with pytest.raises(ValueError, match="dt must be"):
        AlbusCMAC(AlbusConfig(3)).learn([0, 0, 0], [1.0], -1.0)


@pytest.mark.parametrize("field", ["n_inputs", "n_outputs", "n_rules"])
def test_counts_must_be_at_least_one(field):
    kw = {"n_inputs": 3, field: 0}
    with pytest.raises(ValueError, match=rf"{field} must be an integer >= 1, got 0"):
        FCMACConfig(**kw)
    FCMACConfig(**{"n_inputs": 3, field: 1})


def test_a_nan_input_is_refused_naming_the_input():
    from cranectl.fcmac import FCMAC

    net = FCMAC(FCMACConfig(3, lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)))
    with pytest.raises(ValueError, match=r"got s=.*nan"):
        net([0.5, float("nan"), 0.25])
