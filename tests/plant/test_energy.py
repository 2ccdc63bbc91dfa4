"""Energy: conservation without friction, dissipation with it (design/model.md section 3).

The potential is zero at the suspension height (V = M_c g p_z). With no input the line is
not held and the payload falls: T + V is still conserved, but R leaves any sensible
range within a second. The cleanest honest check over a long run is the one for a
*constant* generalised force: a constant F_R on R is conservative, with potential
-F_R R, so E_mod = T + V - F_R R is a first integral. Choosing F_R to hold the line
(about -M_c g, plus the swing's mean extra tension) keeps R within range for the 10 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ._support import PRESET_NAMES, model

H = 1e-3  # s, the default step of the simulations


def _swing_state(rng):
    """A non-trivial state: rail and cart moving, both angles swinging, line at rest."""
    q = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5, 2), rng.uniform(0.5, 1.0)]
    qd = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5, 2), 0.0]
    return np.r_[q, qd]


def _swing_energy(m, x):
    """Energy above the hanging rest at the same line length: T + M_c g R (1 - cos a cos b).
    This is the energy the swing and the travel exchange, the scale of the drift."""
    P = m.params
    T, _ = m.energy(x)
    return T + P.M_c * P.g * x[4] * (1 - math.cos(x[2]) * math.cos(x[3]))


def _holding_force(m, x):
    """F_R = -(M_c g + E_s / (2 R)): gravity plus the small-swing mean of the extra tension
    m v^2 / R - m g theta^2 / 2 (E_s the payload's swing energy relative to the cart)."""
    P = m.params
    a, b, R, ad, bd = x[2], x[3], x[4], x[7], x[8]
    Es = P.M_c * (0.5 * R**2 * (ad**2 * math.cos(b) ** 2 + bd**2)
                  + P.g * R * (1 - math.cos(a) * math.cos(b)))
    return np.array([0.0, 0.0, -(P.M_c * P.g + Es / (2 * R))])


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_energy_conserved_without_friction(name):
    """No friction, a constant force F_R holding the line, F_x = F_y = 0: over 10 s of
    RK4 at h = 1e-3 s, |E_mod(t) - E_mod(0)| / E_s(0) <= 1e-7 at every 10 ms, where
    E_mod = T + V - F_R R and E_s(0) the initial swing energy (_swing_energy).
    Measured: below 1e-10."""
    m = model(name, friction=False)
    rng = np.random.default_rng(21)
    worst = 0.0
    for _ in range(3):
        x = _swing_state(rng)
        u = _holding_force(m, x)
        scale = _swing_energy(m, x)
        assert scale > 0.05  # J: a non-trivial swing

        def e_mod(z, F_R=u[2]):
            return m.total_energy(z) - F_R * z[4]

        E0 = e_mod(x)
        R = []
        drift = 0.0
        for _ in range(1000):
            x = m.step(x, u, H, 10)
            drift = max(drift, abs(e_mod(x) - E0) / scale)
            R.append(x[4])
        assert 0.2 < min(R) and max(R) < 1.5, "the line left the test's range"
        assert drift <= 1e-7, drift
        worst = max(worst, drift)
    print(f"{name}: worst relative drift of E_mod over 10 s = {worst:.2e}")


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_energy_conserved_in_free_fall_without_input(name):
    """No friction and no input at all: T + V conserved while the line pays out under
    gravity (0.4 s, R from 0.3 m to about 1.1 m), relative to the largest kinetic energy
    on the run. Measured: about 1e-12."""
    m = model(name, friction=False)
    rng = np.random.default_rng(22)
    x = _swing_state(rng)
    x[4] = 0.3
    u = np.zeros(3)
    E0 = m.total_energy(x)
    Es, Ts = [], []
    for _ in range(400):
        x = m.step(x, u, H)
        Es.append(m.total_energy(x))
        Ts.append(m.energy(x)[0])
    assert x[4] > 1.0  # it did fall
    drift = np.abs(np.array(Es) - E0).max() / max(Ts)
    print(f"{name}: free fall, relative drift of T + V over 0.4 s = {drift:.2e}")
    assert drift <= 1e-9, drift


def _run_dissipation(m, x, u, n=10_000):
    """Step by step (h = 1e-3 s), the largest increase of E_mod = T + V - u . q_act in one
    step, relative to the run's energy scale, and the total decrease."""
    def e_mod(z):
        return m.total_energy(z) - u @ z[[0, 1, 4]]

    E = np.empty(n + 1)
    E[0] = e_mod(x)
    scale = np.empty(n + 1)
    scale[0] = sum(abs(e) for e in m.energy(x))
    for k in range(n):
        x = m.step(x, u, H)
        E[k + 1] = e_mod(x)
        scale[k + 1] = sum(abs(e) for e in m.energy(x)) + abs(u @ x[[0, 1, 4]])
    rise = (np.diff(E) / scale[1:]).max()
    return rise, E[0] - E[-1], x


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_friction_never_increases_energy_without_input(name):
    """Friction on, no input (the line creeps out against its Coulomb friction): T + V
    never increases from one step to the next, to round-off (1e-13 relative to
    |T| + |V|), over 10 s from a swinging, travelling state; and it does decrease."""
    m = model(name, friction=True)
    rng = np.random.default_rng(23)
    x = _swing_state(rng)
    x[5:7] = [0.5, -0.4]  # rail and cart moving: friction has work to do
    rise, drop, _ = _run_dissipation(m, x, np.zeros(3))
    assert rise <= 1e-13, rise
    assert drop > 0.1  # J
    print(f"{name}: largest one-step rise of E = {rise:.1e} (relative), total drop {drop:.3f} J")


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_friction_never_increases_modified_energy_with_constant_force(name):
    """Friction on, constant forces u on (x_w, y_w, R): the modified energy
    E_mod = T + V - F_x x_w - F_y y_w - F_R R has dE_mod/dt = -qd . F(qd) <= 0, so it
    never increases from one step to the next (to round-off), over 10 s."""
    m = model(name, friction=True)
    rng = np.random.default_rng(24)
    x = _swing_state(rng)
    P = m.params
    u = np.array([8.0, -10.0, -1.05 * P.M_c * P.g])  # past the Coulomb levels on x and y
    rise, drop, xe = _run_dissipation(m, x, u)
    assert rise <= 1e-13, rise
    assert drop > 0.1
    assert abs(xe[5]) > 0.01 and abs(xe[6]) > 0.01  # the forces did drive the rail and cart
    print(f"{name}: largest one-step rise of E_mod = {rise:.1e} (relative)")
