"""A simulation judges a controller under realistic conditions unless told otherwise: the
lab rig's sensors on a lab crane, the stated industrial set on a big one."""

import json

import numpy as np

from cranectl.cli import main
from cranectl.plant import PRESETS
from cranectl.sim.conditions import default_for
from cranectl.sim.result import SimResult


def test_the_default_follows_the_crane():
    assert default_for(PRESETS["chapter"]) == "lab"
    assert default_for(PRESETS["inteco"]) == "lab"
    assert default_for(PRESETS["industrial"]) == "industrial"
    assert default_for(PRESETS["workshop"]) == "industrial"


def test_simulate_runs_under_the_default_and_says_so(tmp_path, capsys):
    runs = {}
    for name, extra in (("auto", []), ("lab", ["--conditions", "lab"]),
                        ("ideal", ["--conditions", "ideal"])):
        out = tmp_path / name
        assert main(["simulate", "--duration", "2", "--quiet", "--out", str(out), *extra]) == 0
        text = capsys.readouterr().out
        runs[name] = SimResult.load(out / "run.npz")
        assert json.loads((out / "summary.json").read_text())["status"] == "ok"
        want = "ideal" if name == "ideal" else "lab"
        assert f"{want} conditions" in text
        assert runs[name].meta["conditions"] == want
    np.testing.assert_array_equal(runs["auto"]["F_x_cmd"], runs["lab"]["F_x_cmd"])
    assert not np.array_equal(runs["auto"]["F_x_cmd"], runs["ideal"]["F_x_cmd"])
