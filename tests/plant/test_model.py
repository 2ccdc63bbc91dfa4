"""Structure of the model (eq. 4.1, 4.2) and its agreement with an independent oracle,
the InTeCo manual's state equations (design/model.md section 3).

All checks run at many seeded random states: |alpha|, |beta| < 1 rad, R in [0.2, 1.5] m,
rates of order 1 (a fifth of them of order 0.01, inside the smoothed Coulomb width),
forces within +-40 N, for both presets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranectl.plant import CraneModel, preset, to_manual_force, to_manual_state

from ._support import PRESET_NAMES, model, random_forces, random_q, random_qd, random_states

N_STATES = 300


# ---------------------------------------------------------------------------------------
# finite differences (5-point central stencil: truncation O(h^4), round-off O(eps / h))
# ---------------------------------------------------------------------------------------

def _d5(f, q, i, h=1e-3):
    """d f / d q_i at q by the 5-point central stencil."""
    e = np.zeros_like(q)
    e[i] = h
    return (-f(q + 2 * e) + 8 * f(q + e) - 8 * f(q - e) + f(q - 2 * e)) / (12 * h)


def _m_dot(m: CraneModel, q, qd):
    """M_dot = sum_i dM/dq_i qd_i, by finite differences of the model's M(q)."""
    return sum(_d5(m.mass_matrix, q, i) * qd[i] for i in range(5))


def _payload_position(q):
    """Payload position in the chapter's convention (model.md section 1), written out here
    independently of the generated code."""
    x, y, a, b, R = q
    return np.array([x + R * math.cos(b) * math.sin(a), y + R * math.sin(b),
                     -R * math.cos(b) * math.cos(a)])


# ---------------------------------------------------------------------------------------
# 1. M(q) symmetric positive definite, and equal to the point masses' kinetic energy
# ---------------------------------------------------------------------------------------

_angle = st.floats(-1.0, 1.0, allow_nan=False)


@pytest.mark.parametrize("name", PRESET_NAMES)
@settings(max_examples=300, deadline=None)
@given(x=st.floats(-0.7, 0.7), y=st.floats(-0.7, 0.7), a=_angle, b=_angle,
       R=st.floats(0.2, 1.5))
def test_mass_matrix_symmetric_positive_definite(name, x, y, a, b, R):
    M = model(name).mass_matrix([x, y, a, b, R])
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
    eig = np.linalg.eigvalsh(M)
    # the smallest eigenvalue is of order M_c R^2 cos(beta)^2 / (1 + ...): bounded away from 0
    assert eig.min() > 1e-3 * eig.max(), eig
    np.linalg.cholesky(M)  # raises if not positive definite


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_mass_matrix_is_the_point_masses_kinetic_energy(name):
    """M = diag(M_s + M_w, M_w, 0, 0, 0) + M_c J^T J, with J = dp/dq of the payload
    position (model.md section 1) taken by finite differences: an independent route to M
    (T = 1/2 (M_s + M_w) x_w_dot^2 + 1/2 M_w y_w_dot^2 + 1/2 M_c |p_dot|^2)."""
    m = model(name)
    P = m.params
    rng = np.random.default_rng(11)
    for _ in range(N_STATES):
        q = random_q(rng)
        J = np.column_stack([_d5(_payload_position, q, i) for i in range(5)])
        M_ref = P.M_c * J.T @ J
        M_ref[0, 0] += P.M_s + P.M_w
        M_ref[1, 1] += P.M_w
        np.testing.assert_allclose(m.mass_matrix(q), M_ref, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------
# 2. M_dot - 2C skew-symmetric (eq. 4.2); C q_dot and G as Lagrange's equations give them
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", PRESET_NAMES)
def test_mdot_minus_2c_is_skew_symmetric(name):
    """S = M_dot - 2C with M_dot = sum_i dM/dq_i qd_i by 5-point central differences
    (h = 1e-3: error ~1e-12 relative). Checked: S + S^T = 0 and x^T S x = 0 for random x,
    both to 1e-8 relative to |M_dot| + 2|C| (measured: about 1e-12)."""
    m = model(name)
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(N_STATES):
        q, qd = random_q(rng), random_qd(rng)
        C = m.coriolis_matrix(q, qd)
        Md = _m_dot(m, q, qd)
        S = Md - 2 * C
        scale = np.abs(Md).max() + 2 * np.abs(C).max()
        err = np.abs(S + S.T).max() / scale
        worst = max(worst, err)
        assert err < 1e-8, (q, qd, S + S.T)
        for _ in range(3):
            v = rng.normal(size=5)
            assert abs(v @ S @ v) < 1e-8 * scale * (v @ v)
    print(f"{name}: worst |S + S^T| / (|M_dot| + 2|C|) = {worst:.2e}")


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_coriolis_and_gravity_follow_from_the_lagrangian(name):
    """Lagrange's equations give C(q, qd) qd = M_dot qd - 1/2 d/dq (qd^T M qd) and
    G = dV/dq; both sides by finite differences of the model's own M and V. The bias the
    derivative uses (bias_into) must be C qd + G."""
    m = model(name)
    rng = np.random.default_rng(3)
    for _ in range(N_STATES):
        q, qd = random_q(rng), random_qd(rng)
        C = m.coriolis_matrix(q, qd)

        def T(z, qd=qd):
            return qd @ m.mass_matrix(z) @ qd / 2

        def V(z, qd=qd):
            return m.energy(np.r_[z, qd])[1]

        dT = np.array([_d5(T, q, i) for i in range(5)])
        np.testing.assert_allclose(C @ qd, _m_dot(m, q, qd) @ qd - dT, rtol=0, atol=1e-9)
        G = np.array([_d5(V, q, i) for i in range(5)])
        np.testing.assert_allclose(m.gravity(q), G, rtol=0, atol=1e-9)
        bias = m._k.bias_into(q, qd, m._p, np.empty(5))
        np.testing.assert_allclose(bias, C @ qd + m.gravity(q), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------
# 3. The manual's state equations, implemented here in the manual's angles
# ---------------------------------------------------------------------------------------

def _coulomb_viscous(fc, fv, v, v_eps):
    return fc * math.tanh(v / v_eps) + fv * v


def manual_accelerations(xI, uI, params, naive_R_friction=False):
    """Accelerations [x_w, y_w, alpha_I, beta_I, R]_dd from the InTeCo manual's state
    equations exactly as printed (model.md section 3), in the manual's state
    ``xI = [x_w, y_w, alpha_I, beta_I, R, rates]`` and forces ``uI = [F_x, F_y, F_R]``
    with the manual's F_R (positive winds the line up).

    Friction, and its sign on R: the manual's net forces are N_i = (F_i - T_i)/m_i with
    T_i = f_c sign(v_i) + f_v v_i, each measured along the direction in which its own F_i
    is positive. For x_w and y_w that is the coordinate's rate. For the line, F_R is
    positive when the line winds up, so the velocity in T_R is the winding speed -R_dot:
    T_R = f_c sign(-R_dot) + f_v (-R_dot) = -(f_c sign(R_dot) + f_v R_dot). With this,
    friction opposes the motion of the line and the manual agrees with our model (where
    friction enters as -T(R_dot) on the generalised force +F_R along increasing R).
    Evaluating T_R at +R_dot instead (``naive_R_friction``) pushes the line along its
    motion - negative damping - and disagrees with the model by 2 T(R_dot)/M_c times a
    geometric factor, which the test checks is large.
    """
    _xw, _yw, a, b, R, xwd, ywd, ad, bd, Rd = xI
    Fx, Fy, FR = uI
    f = params.friction
    Ms, Mw, Mc, g = params.M_s, params.M_w, params.M_c, params.g
    Tx = _coulomb_viscous(f.fc_x, f.fv_x, xwd, f.v_eps)
    Ty = _coulomb_viscous(f.fc_y, f.fv_y, ywd, f.v_eps)
    v_wind = Rd if naive_R_friction else -Rd
    TR = _coulomb_viscous(f.fc_R, f.fv_R, v_wind, f.v_eps)

    mu1 = Mc / Mw
    mu2 = Mc / (Mw + Ms)
    N1 = (Fy - Ty) / Mw
    N2 = (Fx - Tx) / (Mw + Ms)
    N3 = (FR - TR) / Mc
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    V5 = R * bd**2 * sa * ca - 2 * Rd * ad + g * ca * cb
    V6 = 2 * bd * (R * ad * ca + Rd * sa) + g * sb
    V7 = R * bd**2 * sa**2 + g * sa * cb + R * ad**2

    y_dd = N1 + mu1 * ca * N3
    x_dd = N2 + mu2 * sa * sb * N3
    a_dd = (sa * N1 - ca * sb * N2 + (mu1 - mu2 * sb**2) * ca * sa * N3 + V5) / R
    b_dd = -(cb * N2 + mu2 * sa * cb * sb * N3 + V6) / (R * sa)
    R_dd = -ca * N1 - sa * sb * N2 - (1 + mu1 * ca**2 + mu2 * sa**2 * sb**2) * N3 + V7
    return np.array([x_dd, y_dd, a_dd, b_dd, R_dd])


def _ours_in_manual_order(acc):
    """Our accelerations [x_w, y_w, alpha, beta, R]_dd -> [x_w, y_w, alpha_I, beta_I, R]_dd
    (alpha_I = pi/2 - beta, beta_I = alpha)."""
    return np.array([acc[0], acc[1], -acc[3], acc[2], acc[4]])


@pytest.mark.parametrize("friction", [False, True], ids=["friction-off", "friction-on"])
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_agrees_with_the_manuals_state_equations(name, friction):
    """All five accelerations agree with the manual's equations to 1e-9 ABSOLUTE
    (m/s^2, rad/s^2) at random states and random forces. The accelerations here reach
    several hundred (friction on, short line); the measured worst disagreement is below
    1e-12 absolute, about 3e-14 relative to max(|acceleration|, 1)."""
    m = model(name, friction)
    rng = np.random.default_rng(4 + friction)
    worst_abs = worst_rel = 0.0
    for x in random_states(rng, 2 * N_STATES):
        u = random_forces(rng)
        ours = _ours_in_manual_order(m.derivative(0.0, x, u)[5:])
        uI = np.array([u[0], u[1], to_manual_force(u[2])])
        ref = manual_accelerations(to_manual_state(x), uI, m.params)
        err = np.abs(ours - ref)
        worst_abs = max(worst_abs, err.max())
        worst_rel = max(worst_rel, (err / np.maximum(np.abs(ref), 1.0)).max())
        assert err.max() <= 1e-9, (x, u, ours, ref)
    print(f"{name} friction={friction}: worst |ours - manual| = {worst_abs:.2e} "
          f"(relative {worst_rel:.2e})")


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_manual_friction_on_R_opposes_the_winding_speed(name):
    """The friction sign on R matters and is pinned: evaluating the manual's T_R at +R_dot
    (instead of the winding speed -R_dot) disagrees with the model wherever the line
    moves faster than the Coulomb width."""
    m = model(name, friction=True)
    rng = np.random.default_rng(6)
    for _ in range(50):
        x = np.r_[random_q(rng), random_qd(rng)]
        x[9] = rng.choice([-1, 1]) * rng.uniform(0.1, 1.0)
        u = random_forces(rng)
        ours = _ours_in_manual_order(m.derivative(0.0, x, u)[5:])
        uI = np.array([u[0], u[1], -u[2]])
        naive = manual_accelerations(to_manual_state(x), uI, m.params, naive_R_friction=True)
        # R_dd differs by 2 T_R / M_c (1 + mu1 c(a)^2 + mu2 ...) >= 2 f_v |R_dot| / M_c
        f = m.params.friction
        assert abs(naive[4] - ours[4]) > 2 * f.fv_R * abs(x[9]) / m.params.M_c


def test_manual_equations_oracle_is_sensitive():
    """The oracle itself must be able to fail: a 0.1 % change of the payload mass in the
    model is seen far above the 1e-9 tolerance."""
    p = preset("chapter")
    m_bad = CraneModel(p.replace(M_c=p.M_c * 1.001))
    rng = np.random.default_rng(7)
    x = np.r_[random_q(rng), random_qd(rng)]
    u = random_forces(rng)
    ours = _ours_in_manual_order(m_bad.derivative(0.0, x, u)[5:])
    ref = manual_accelerations(to_manual_state(x), [u[0], u[1], -u[2]], p)
    assert np.abs(ours - ref).max() > 1e-4


def test_a_five_vector_of_forces_is_the_three_actuated_ones():
    """[F_x, F_y, 0, 0, F_R] acts as [F_x, F_y, F_R]; a force on a swing angle is refused."""
    m = CraneModel("chapter")
    x = np.zeros(10)
    x[4], x[2], x[8] = 0.7, 0.05, 0.1
    u3 = np.array([3.0, -7.0, -11.0])
    u5 = np.array([3.0, -7.0, 0.0, 0.0, -11.0])
    np.testing.assert_array_equal(m.derivative(0.0, x, u5), m.derivative(0.0, x, u3))
    np.testing.assert_array_equal(m.step(x, u5, 1e-3, 5), m.step(x, u3, 1e-3, 5))
    with pytest.raises(ValueError, match=r"tau\[2:4\]"):
        m.derivative(0.0, x, [1.0, 2.0, 0.5, 0.0, 3.0])
