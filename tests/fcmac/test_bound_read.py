"""A fuzzy CMAC whose parameters live in a controller's one-call buffers (``FCMAC._bind``)
shows what was learned when it is read."""

import numpy as np

from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.reference import Circle

REF = Circle(R_d=0.6)
X0 = np.array([0.1, 0.05, 0.01, -0.02, 0.6, 0.1, 0.0, 0.01, 0.0, 0.0])


def test_the_first_read_after_a_step_shows_what_that_step_learned():
    """A network held by the one-call buffers reads its parameters back when the buffers
    moved on: also after the very first step, with nothing read before it."""
    c1, c2 = PDFCMAC(networks=make_networks(seed=1)), PDFCMAC(networks=make_networks(seed=1))
    W0 = c1.nets[0].params.W.copy()
    c1(0.0, X0, REF(0.0))
    seen = c1.nets[0].params.W  # the first read of c1's network, after its first step
    c2(0.0, X0, REF(0.0))
    c2.nets[0].params  # noqa: B018
    c2(0.01, X0, REF(0.01))
    assert not np.array_equal(seen, W0)  # the step learned
    c1(0.01, X0, REF(0.01))
    assert np.array_equal(c1.nets[0].params.W, c2.nets[0].params.W)
