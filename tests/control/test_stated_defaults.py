"""The controllers' defaults are what they state: the chapter's printed gains, the
feed-forward's viscous gains read from the chapter preset, the damper's gravity."""

import math

import numpy as np

from cranectl.control import PD, PID
from cranectl.control import antiswing
from cranectl.control.antiswing import damper_rate_gain
from cranectl.control.pid import PDVFF
from cranectl.plant import preset


def test_pd_and_pid_default_to_the_chapters_printed_gains():
    """Section 4.6 of the chapter (as in the design notes, section 5): K_p1 = diag[5, 5,
    0, 0, 1], K_d1 = diag[80, 80, 0, 0, 10], K_i1 = diag[0.25, 0.25, 0, 0, 0.1] on
    (x_w, y_w, alpha, beta, R); the controllers hold the actuated entries."""
    kp, kd, ki = (5.0, 5.0, 1.0), (80.0, 80.0, 10.0), (0.25, 0.25, 0.1)
    for c in (PD(), PID()):
        np.testing.assert_array_equal(c.kp, kp)
        np.testing.assert_array_equal(c.kd, kd)
    np.testing.assert_array_equal(PID().ki, ki)


def test_velocity_feed_forward_defaults_to_the_chapter_cranes_viscous_friction():
    np.testing.assert_array_equal(PDVFF().kv, preset("chapter").friction.viscous)


def test_the_damper_gain_rule_uses_the_gravity_its_module_states():
    z = np.array([0.7, 0.3])
    for R in (0.3, 0.6, 1.2):
        np.testing.assert_allclose(damper_rate_gain(z, R, 0.0),
                                   2 * z * math.sqrt(antiswing.G0 * R), rtol=1e-12)
    assert antiswing.G0 == preset("chapter").g  # standard gravity, as the presets'
