"""A controller configuration that asks for too much, or is not one, is refused in one
line naming the key or the file, before anything is built or read whole."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cranectl.control.config import (MAX_FILE_BYTES, MAX_MEMORY, ConfigError, NetworkConfig,
                                     load_config, loads)

import cranectl

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])


def _refused(text, *needles):
    with pytest.raises(ConfigError) as e:
        loads(text)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 400, msg[:400]
    for n in needles:
        assert n in msg, msg
    return msg


def test_a_compensator_over_the_memory_cap_is_refused_naming_the_key():
    msg = _refused('[compensator.x]\nn_rules = 100000000\n', "compensator.x.n_rules = 100000000",
                   "GB")
    assert "1 GB" in msg  # the cap is stated


def test_the_memory_a_network_needs_grows_with_its_rules_and_inputs():
    a, b = NetworkConfig(n_rules=20), NetworkConfig(n_rules=40)
    assert 0 < a.memory_bytes() < b.memory_bytes() < MAX_MEMORY
    c = NetworkConfig(inputs=("e_x_w", "x_w_dot"), lo=(-1, -1), hi=(1, 1), n_rules=20)
    assert c.memory_bytes() < a.memory_bytes()
    # just under the cap is accepted, just over it refused: the cap decides
    per_rule = 3 * NetworkConfig(n_rules=1).memory_bytes()  # three networks of the defaults
    n = MAX_MEMORY // per_rule
    text = "".join(f"[compensator.{a}]\nn_rules = {{0}}\n" for a in "xyR")
    loads(text.format(n))
    _refused(text.format(n + 1), "n_rules")


def test_deeply_nested_arrays_are_refused_in_one_line():
    _refused("a = " + "[" * 50000 + "]" * 50000 + "\n", "nested too deeply")


def test_an_input_that_is_not_a_name_is_refused_naming_inputs():
    _refused('[compensator.x]\ninputs = [[1]]\n', "inputs", "[1]")


@pytest.mark.parametrize("v", ["1e-320", "5e-324", "1e-09"])
def test_a_vanishing_entry_time_is_refused(v):
    _refused(f'[antiswing]\nkind = "damper"\nentry_time = {v}\n', "entry_time", v)


@pytest.mark.parametrize("key, v", [("resolution", "0"), ("block", "2"), ("block", '"a"'),
                                    ("n_layers", "100"), ("n_layers", "1.5")])
def test_grid_sizes_are_checked_whatever_the_network(key, v):
    _refused(f'[compensator.x]\nnetwork = "fcmac"\n{key} = {v}\n', key)


def test_a_huge_or_multi_line_name_is_refused_quickly():
    msg = _refused('name = "' + "n" * 10_000_000 + '"\n', "name", "100")
    assert "10000000 characters" in msg
    _refused('name = "a\\nb"\n', "name")


def test_a_config_file_larger_than_the_cap_is_refused(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text("# " + "x" * MAX_FILE_BYTES + "\n")
    with pytest.raises(ConfigError, match="larger than"):
        load_config(p)


def _load_in_child(path: str):
    """load_config in a child process with its memory bounded and a time limit: a FIFO
    must not hang, /dev/zero must not be read until memory runs out."""
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30));"
            "from cranectl.control.config import load_config, ConfigError\n"
            "try:\n    load_config(sys.argv[1])\nexcept ConfigError as e:\n"
            "    print('refused:', e)\n")
    try:
        return subprocess.run([sys.executable, "-c", code, path], capture_output=True,
                              text=True, timeout=60, env={**os.environ, "PYTHONPATH": SRC})
    except subprocess.TimeoutExpired:
        raise AssertionError(f"load_config({path!r}) hung") from None


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "ctrl.toml"
    os.mkfifo(fifo)
    p = _load_in_child(str(fifo))
    assert p.stdout.startswith("refused:") and "not a regular file" in p.stdout, p.stderr[-500:]


def test_dev_zero_is_refused_without_reading_it():
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    p = _load_in_child("/dev/zero")
    assert p.stdout.startswith("refused:") and "not a regular file" in p.stdout, p.stderr[-500:]


def test_the_packaged_configs_pass_the_limits():
    from cranectl.control.config import CONFIG_DIR

    for f in sorted(CONFIG_DIR.glob("*.toml")):
        load_config(f)

