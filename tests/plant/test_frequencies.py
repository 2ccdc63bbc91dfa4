"""Small-angle swing frequencies (design/model.md section 3), friction off.

At the hanging equilibrium the line is unactuated and gravity pulls it, so it is held by
the constant force F_R = -M_c g (``hanging_force``). The frequencies are read from the
eigenvalues of a numerical Jacobian of the state derivative there (central differences),
and cross-checked on the full model against zero crossings of a simulated swing:

(a) rail and cart held still (constrained: their rows and columns removed from
    M q_dd + C q_d + G = tau):        omega   = sqrt(g/R)
(b) rail free:                        omega_x = sqrt(g/R (1 + M_c/(M_s + M_w)))   (alpha)
(c) cart free:                        omega_y = sqrt(g/R (1 + M_c/M_w))           (beta)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranectl.plant import CraneModel

from ._support import PRESET_NAMES, model

R_VALUES = (0.3, 0.8, 1.4)
#: relative tolerances. model.md asks for 0.5 %; the linearisation is exact up to the
#: finite-difference error (measured ~1e-13), so it is held to 1e-6, which a 0.1 % error
#: in one entry of M already breaks. The simulated swing is held to 0.1 % (measured 3e-5).
TOL_LINEAR = 1e-6
TOL_SIM = 1e-3


def _jacobian(f, x0, h=1e-6):
    n = x0.size
    J = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (f(x0 + e) - f(x0 - e)) / (2 * h)
    return J


def _held_derivative(m: CraneModel, u):
    """Dynamics with x_w and y_w held still: state z = [alpha, beta, R, rates]."""
    free = [2, 3, 4]

    def f(z):
        q = np.r_[0.0, 0.0, z[:3]]
        qd = np.r_[0.0, 0.0, z[3:]]
        M = m.mass_matrix(q)[np.ix_(free, free)]
        rhs = np.array([0.0, 0.0, u[2]]) - (m.coriolis_matrix(q, qd) @ qd + m.gravity(q))[free]
        return np.r_[z[3:], np.linalg.solve(M, rhs)]

    return f


def _swing_frequencies(J, angle_rows):
    """Angular frequencies of the oscillatory modes of J, keyed by the angle (state index)
    that dominates each mode's eigenvector."""
    lam, V = np.linalg.eig(J)
    out = {}
    for k in np.flatnonzero(lam.imag > 1e-6):
        comp = np.abs(V[angle_rows, k])
        out[angle_rows[int(np.argmax(comp))]] = lam[k].imag
        # a swing mode has no real part (no friction): the equilibrium is a centre
        assert abs(lam[k].real) < 1e-6 * abs(lam[k])
    return out


@pytest.mark.parametrize("R", R_VALUES)
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_swing_frequency_rail_and_cart_held(name, R):
    m = model(name, friction=False)
    P = m.params
    f = _held_derivative(m, m.hanging_force())
    z0 = np.array([0.0, 0.0, R, 0.0, 0.0, 0.0])
    assert np.abs(f(z0)).max() < 1e-12  # an equilibrium
    w = _swing_frequencies(_jacobian(f, z0), [0, 1])
    expected = math.sqrt(P.g / R)
    for k in (0, 1):
        err = w[k] / expected - 1
        print(f"{name} R={R} held, {'alpha' if k == 0 else 'beta'}: error {err:.1e}")
        assert abs(err) < TOL_LINEAR


@pytest.mark.parametrize("R", R_VALUES)
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_swing_frequencies_rail_and_cart_free(name, R):
    m = model(name, friction=False)
    P = m.params
    u = m.hanging_force()
    x0 = np.zeros(10)
    x0[4] = R
    def f(x):
        return m.derivative(0.0, x, u)

    assert np.abs(f(x0)).max() < 1e-12
    w = _swing_frequencies(_jacobian(f, x0), [2, 3])
    wx = math.sqrt(P.g / R * (1 + P.M_c / (P.M_s + P.M_w)))
    wy = math.sqrt(P.g / R * (1 + P.M_c / P.M_w))
    err_x, err_y = w[2] / wx - 1, w[3] / wy - 1
    print(f"{name} R={R}: omega_x error {err_x:.1e}, omega_y error {err_y:.1e}")
    assert abs(err_x) < TOL_LINEAR and abs(err_y) < TOL_LINEAR
    # the three predictions differ by more than the tolerance: the test tells them apart
    w0 = math.sqrt(P.g / R)
    assert min(abs(wx / w0 - 1), abs(wy / w0 - 1), abs(wy / wx - 1)) > 1e-2


def _zero_crossing_frequency(t, s):
    """Angular frequency from the mean spacing of the upward zero crossings of s(t)
    (linear interpolation)."""
    i = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    tc = t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i])
    assert tc.size >= 4
    return 2 * math.pi * (tc.size - 1) / (tc[-1] - tc[0])


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_simulated_swing_frequencies(name):
    """The same omega_x, omega_y measured from 10 s simulations (RK4, h = 1e-3 s) of a
    1e-3 rad swing in alpha, then in beta, everything else free and initially at rest.
    (The swing's mean extra tension, about M_c g theta^2 / 4, pays the held line out: at
    0.01 rad it lengthens R by 1.5 % in 10 s and lowers the frequency by 0.26 %; at 1e-3
    rad the effect is 100 times smaller.)"""
    m = model(name, friction=False)
    P = m.params
    R = 0.8
    u = m.hanging_force()
    t = np.arange(10_001) * 1e-3
    for idx, expected in ((2, math.sqrt(P.g / R * (1 + P.M_c / (P.M_s + P.M_w)))),
                          (3, math.sqrt(P.g / R * (1 + P.M_c / P.M_w)))):
        x = np.zeros(10)
        x[4] = R
        x[idx] = 1e-3
        s = np.empty(t.size)
        s[0] = x[idx]
        for k in range(1, t.size):
            x = m.step(x, u, 1e-3)
            s[k] = x[idx]
        err = _zero_crossing_frequency(t, s) / expected - 1
        print(f"{name}: simulated {'omega_x' if idx == 2 else 'omega_y'} error {err:.1e}")
        assert abs(err) < TOL_SIM
