"""The PD + FCMAC law, one compiled kernel, against its own source run as plain Python
(``CRANECTL_NO_NUMBA=1``, in a separate process): the same forces, logs and learned
parameters. Plain Python also checks the kernel's slicing, which compiled code does not
bounds-check."""

from tests.plain_python import assert_close, compiled_and_plain

SCRIPT = r"""
import json, sys
import numpy as np
from cranectl.control.pd_fcmac import PDFCMAC, make_networks
from cranectl.reference import Circle

c = PDFCMAC(networks=make_networks(n_rules=6, k_w=40.0), record=True)
assert c.fused
ref = Circle(R_d=0.6)
rng = np.random.default_rng(9)
us, logs = [], []
for k in range(20):
    x = np.zeros(10)
    x[[0, 1, 2, 3, 4]] = rng.uniform([-0.4, -0.4, -0.05, -0.05, 0.5], [0.4, 0.4, 0.05, 0.05, 0.8])
    x[5:] = rng.normal(0.0, 0.1, 5)
    us.append(c(0.01 * k, x, ref(0.01 * k)).tolist())
    logs.append(c.log)
json.dump({"u": us, "log": logs, "phi": [n.last_phi.tolist() for n in c.nets],
           "state": {k: v.ravel().tolist() for k, v in c.state_dict().items()}}, sys.stdout)
"""


def test_compiled_pdfcmac_law_equals_its_plain_python_source():
    compiled, plain = compiled_and_plain(SCRIPT)
    assert_close(compiled, plain)
    assert max(abs(v) for v in compiled["state"]["W_R"]) > 0  # it learned
