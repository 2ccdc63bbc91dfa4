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


def test_a_plant_name_too_long_for_a_path_is_an_unknown_preset(tmp_path, capsys):
    name = "x" * 400  # longer than a file name may be: the path check itself fails
    assert main(["simulate", "--plant", name, "--duration", "1", "--quiet", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown preset" in err and "--plant" in err and err.count("\n") == 1
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_a_source_crane_name_too_long_for_a_path_is_an_unknown_preset(tmp_path, capsys):
    assert main(["config", "adapt", "chapter-drive", "--plant", "workshop", "--from",
                 "y" * 400, "--out", str(tmp_path / "a.toml")]) == 2
    err = capsys.readouterr().err
    assert "unknown preset" in err and "--from" in err and err.count("\n") == 1
    assert not (tmp_path / "a.toml").exists()
