"""The paired design: a sample is the same whatever is drawn around it, its factors lie
in their stated ranges, and the manoeuvres are continuous and end at rest."""

import math

import numpy as np
import pytest

from cranectl.campaigns.design import (MANOEUVRES, NoisySensor, Waypoints, disturbances,
                                       draw_sample, manoeuvre, sample_params, working_range)
from cranectl.plant import CHAPTER, INTECO


def test_a_sample_depends_only_on_seed_and_index():
    a = [draw_sample(7, i, CHAPTER) for i in range(5)]
    b = [draw_sample(7, i, CHAPTER) for i in reversed(range(5))][::-1]
    assert a == b
    assert draw_sample(8, 2, CHAPTER) != a[2]
    F1, n1 = disturbances(a[3], 5.0, 0.01)
    F2, n2 = disturbances(draw_sample(7, 3, CHAPTER), 5.0, 0.01)
    np.testing.assert_array_equal(F1, F2)
    np.testing.assert_array_equal(n1, n2)


@pytest.mark.parametrize("params", [CHAPTER, INTECO])
def test_factors_lie_in_their_ranges(params):
    lo, hi = working_range(params)
    S = [draw_sample(0, i, params) for i in range(400)]
    pay = np.array([s.payload_scale for s in S])
    R0 = np.array([s.R0 for s in S])
    fr = np.array([s.friction_scale for s in S])
    assert 0.5 <= pay.min() and pay.max() <= 1.5 and pay.min() < 0.55 and pay.max() > 1.45
    assert lo <= R0.min() and R0.max() <= hi
    assert 0.5 <= fr.min() and fr.max() <= 2.0
    # log-uniform: as many samples below 1 as above
    assert abs(np.mean(fr < 1.0) - 0.5) < 0.1
    p = sample_params(params, S[0])
    assert p.M_c == pytest.approx(params.M_c * S[0].payload_scale)
    assert p.friction.fv_y == pytest.approx(params.friction.fv_y * S[0].friction_scale)
    assert p.M_s == params.M_s and p.limits == params.limits


def test_disturbances_push_and_wind():
    s = draw_sample(1, 0, CHAPTER)
    F, noise = disturbances(s, 40.0, 0.01)
    assert F.shape == (4000, 3) and noise.shape == (4000, 5)
    assert np.all(F[:, 2] == 0)  # horizontal only
    k0 = int(s.push_at * 4000)
    jump = F[k0] - F[k0 - 1]
    assert np.hypot(jump[0], jump[1]) == pytest.approx(s.push_force, rel=0.05)
    wind = np.delete(F[:, :2], range(k0, k0 + 10), axis=0)
    assert wind.std() == pytest.approx(s.wind_std, rel=0.5)  # an OU process of 20 time constants
    # the wind is correlated over its time constant (2 s), the noise is not
    lag = 20
    c = np.corrcoef(wind[:-lag, 0], wind[lag:, 0])[0, 1]
    assert c > 0.8
    assert abs(np.corrcoef(noise[:-1, 0], noise[1:, 0])[0, 1]) < 0.1


def test_sensor_adds_the_drawn_noise_then_quantises():
    noise = np.zeros((3, 5))
    noise[1, 0] = 0.0012345
    sens = NoisySensor(noise)
    x = np.zeros(10)
    x[5] = 0.3  # velocities pass through
    y0, y1 = sens(x), sens(x)
    assert y0[0] == 0 and y1[0] == pytest.approx(0.00123, abs=1e-12) and y1[5] == 0.3


@pytest.mark.parametrize("name", MANOEUVRES)
def test_manoeuvres_are_continuous_start_at_rest_and_end_at_rest(name):
    R0 = 0.7
    ref, t_stop, duration = manoeuvre(name, R0)
    assert duration > t_stop > 0
    t = np.arange(0.0, duration, 0.01)
    q = np.array([ref(tt).q for tt in t])
    qd = np.array([ref(tt).qd for tt in t])
    np.testing.assert_allclose(q[0], [0, 0, 0, 0, R0], atol=1e-12)
    assert np.abs(np.diff(q, axis=0)).max() < 0.01 * 0.6  # no jump: |v| <= 0.6 m/s
    after = t >= t_stop + 1e-9
    assert np.abs(qd[after]).max() < 1e-12
    ok = np.all(np.abs(q[:, :2]) <= 0.75) and np.all(q[:, 4] >= CHAPTER.limits.R[0])
    assert ok
    if name == "hoist":
        assert q[-1, 4] == pytest.approx(R0 - 0.25)
    with pytest.raises(ValueError, match="time_scale"):
        manoeuvre(name, R0, time_scale=0.0)


def test_unknown_manoeuvre_and_bad_waypoints_are_named():
    with pytest.raises(ValueError, match="'zigzag'"):
        manoeuvre("zigzag", 0.6)
    with pytest.raises(ValueError, match="Waypoints"):
        Waypoints(((0, 0, 1),), (), ())
    assert math.isfinite(manoeuvre("circle", 0.6, 0.5)[1])
