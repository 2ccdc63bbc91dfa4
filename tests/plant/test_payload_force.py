"""A world force on the payload: its Jacobian against finite differences, the work it
does against the energy it puts in, and the loop's handling of it."""

from __future__ import annotations

import numpy as np
import pytest

from cranectl.control import PD
from cranectl.plant import CraneModel, preset
from cranectl.reference import Circle
from cranectl.sim import simulate

from ._support import random_q


def test_payload_jacobian_matches_finite_differences():
    m = CraneModel("chapter")
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = random_q(rng)
        J = m.payload_jacobian(q)
        fd = np.empty((3, 5))
        for j in range(5):
            d = np.zeros(5)
            d[j] = 1e-6
            p1 = m.payload(np.r_[q + d, np.zeros(5)])[0]
            p0 = m.payload(np.r_[q - d, np.zeros(5)])[0]
            fd[:, j] = (p1 - p0) / 2e-6
        np.testing.assert_allclose(J, fd, rtol=1e-7, atol=1e-8)
        # the velocity of the payload is J q_dot
        qd = rng.normal(0, 0.3, 5)
        np.testing.assert_allclose(m.payload(np.r_[q, qd])[1], J @ qd, atol=1e-12)


@pytest.mark.parametrize("fp", [(3.0, -1.0, 2.0), (0.0, 4.0, 0.0), (-2.0, 0.0, -5.0)])
def test_energy_gained_is_the_work_done(fp):
    """Without friction and with constant forces, the change of total energy equals the
    work of the actuators (u . dq_act) plus that of the payload force (F . dp), up to
    the integrator's error, which falls as h^4."""
    m = CraneModel(preset("chapter").without_friction())
    x0 = np.array([0.1, -0.2, 0.05, -0.03, 0.7, 0.0, 0.1, 0.0, 0.2, 0.0])
    u = np.array([1.5, -2.0, -1.3 * 9.81 + 0.4])
    fp = np.array(fp)

    def imbalance(h):
        x1 = m.step(x0, u, h, round(1.5 / h), payload_force=fp)
        work = u @ (x1[[0, 1, 4]] - x0[[0, 1, 4]]) + fp @ (m.payload(x1)[0] - m.payload(x0)[0])
        return abs(m.total_energy(x1) - m.total_energy(x0) - work), x1

    e1, x1 = imbalance(1e-3)
    e2, _ = imbalance(5e-4)
    assert e2 < 1e-6 and (e2 < 1e-12 or e1 / e2 > 10), (e1, e2)
    # and the force does act: without it the energy balance is off by its work
    x1_free = m.step(x0, u, 1e-3, 1500)
    assert not np.allclose(x1_free, x1)


def test_loop_takes_a_callable_or_an_array_held_per_sample():
    m, ref = CraneModel("chapter"), Circle(R_d=0.6)

    def push(t):
        return np.array([2.0 * (t >= 0.5), 0.0, -1.0])

    a = simulate(m, PD(), ref, 1.0, payload_force=push, engine="python")
    F = np.array([push(k * 0.01) for k in range(100)])
    b = simulate(m, PD(), ref, 1.0, payload_force=F, engine="python")
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a["Fp_X"][:100], F[:, 0])
    assert a.units["Fp_Z"] == "N"
    none = simulate(m, PD(), ref, 1.0, engine="python")
    zero = simulate(m, PD(), ref, 1.0, payload_force=np.zeros((100, 3)), engine="python")
    np.testing.assert_array_equal(none.states, zero.states)
    assert not np.allclose(a.states, none.states)
    assert (a["alpha"][-1] - none["alpha"][-1]) > 0  # pushed in +X, the payload swings ahead


@pytest.mark.parametrize("bad, msg", [
    (np.zeros((99, 3)), r"shape \(100, 3\)"),
    (np.full((100, 3), np.nan), "finite"),
    (lambda t: (1.0, 2.0), "three finite forces"),
])
def test_bad_payload_force_is_refused_in_one_line(bad, msg):
    with pytest.raises(ValueError, match=msg) as e:
        simulate(CraneModel("chapter"), PD(), Circle(), 1.0, payload_force=bad)
    assert "\n" not in str(e.value)
