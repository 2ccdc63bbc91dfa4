"""The fuzzy CMAC's compiled kernels against their own sources run as plain Python
(``CRANECTL_NO_NUMBA=1``, in a separate process): the forward pass and the learning step
with every robust mode and both laws give the same numbers both ways."""

import numpy as np

from tests.plain_python import assert_close, compiled_and_plain

SCRIPT = r"""
import json, sys
import numpy as np
from cranectl.fcmac import FCMAC, FCMACConfig

out = {}
for robust in ("none", "sigma", "deadzone", "projection"):
    for law in ("weights", "full"):
        cfg = FCMACConfig(3, n_rules=7, lo=(-1.0, -1.0, -1.0), hi=(1.0, 1.0, 1.0), law=law,
                          k_w=30.0, robust=robust, deadzone=0.05, w_max=0.2, sigma_mod=0.5)
        net = FCMAC(cfg, seed=4)
        rng = np.random.default_rng(2)
        ys = []
        for k in range(25):
            x = rng.uniform(-1.2, 1.2, 3)
            if k % 3:  # learn at the input just evaluated (the cached pass) ...
                ys.append(float(net(x)[0]))
            net.learn(x, [rng.normal(0.0, 0.3)], 0.01)  # ... or at a fresh one
        p = net.params
        out[f"{robust}/{law}"] = {"y": ys, "W": p.W.ravel().tolist(), "c": p.c.ravel().tolist(),
                                  "sigma": p.sigma.ravel().tolist(),
                                  "phi": net.last_phi.tolist()}
json.dump(out, sys.stdout)
"""


def test_compiled_fcmac_equals_its_plain_python_source():
    compiled, plain = compiled_and_plain(SCRIPT)
    assert_close(compiled, plain)
    # the cases differ from each other: every robust mode and law is really exercised
    ws = {k: tuple(np.round(v["W"], 9)) for k, v in compiled.items()}
    assert len(set(ws.values())) == len(ws)
