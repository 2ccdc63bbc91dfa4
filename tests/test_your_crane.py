"""The "Your crane" guide's commands run as written (on a small tuning budget), and the
crane they reach fits the claims the guide makes of it."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from cranectl.cli import main
from cranectl.control.config import CONFIG_DIR, load_config, packaged_config
from cranectl.control.fit import check_fit, errors
from cranectl.plant import WORKSHOP, load_plant

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide" / "your-crane.md"


def guide_commands() -> list[list[str]]:
    """The ``cranectl`` commands of the guide's first indented block, continuations
    joined, as argument lists."""
    block = re.search(r"\n\n((?:    .*\n)+)", GUIDE.read_text()).group(1)
    text = block.replace("\\\n", " ")
    return [shlex.split(line)[1:] for line in text.splitlines() if line.strip()]


def small_budget(args: list[str]) -> list[str]:
    out = list(args)
    for opt, v in (("--generations", "1"), ("--popsize", "2")):
        if opt in out:
            out[out.index(opt) + 1] = v
    if out[0] == "tune":
        out += ["--workers", "1", "--quiet"]
    if out[0] == "simulate":
        out += ["--quiet"]
    return out


def test_the_guides_commands_run_as_written(tmp_path, monkeypatch, capsys):
    cmds = guide_commands()
    assert [c[0] for c in cmds] == ["plant", "config", "tune", "simulate"]
    monkeypatch.chdir(tmp_path)
    for c in cmds:
        assert main(small_budget(c)) == 0, c
    assert load_plant("my-crane.toml") == WORKSHOP
    tuned = load_config("tune-my-crane/tuned.toml")
    assert tuned.antiswing.lean_filter == 2.0
    assert not errors(check_fit(tuned, WORKSHOP))
    assert (tmp_path / "run-my-crane" / "summary.json").exists()
    assert "ok" in capsys.readouterr().out


@pytest.mark.parametrize("name", sorted(p.stem for p in CONFIG_DIR.glob("*.toml")))
def test_every_packaged_config_is_refused_on_the_workshop_crane_until_adapted(tmp_path, name):
    assert errors(check_fit(packaged_config(name), WORKSHOP)), name
    out = tmp_path / f"{name}.toml"
    assert main(["config", "adapt", name, "--plant", "workshop", "--out", str(out)]) == 0
    assert not errors(check_fit(load_config(out), WORKSHOP))
