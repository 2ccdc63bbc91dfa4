"""The package's Numba switch: where the kernels' cache goes, and the notice that the
first run compiles."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cranectl import _compile

SRC = Path(__file__).resolve().parents[1] / "src"

#: A function whose source file is where nothing can be written (so Numba's own cache
#: locators find no place), compiled with cache=True through the package's switch.
SCRIPT = textwrap.dedent("""
    import sys, tempfile
    tempfile.tempdir = sys.argv[1]  # the temporary folder
    from cranectl import _compile
    ns = {}
    exec(compile("def f(x):\\n    return x + 1\\n", "/proc/version", "exec"), ns)
    g = _compile.njit(cache=True)(ns["f"])
    print(g(1), _compile._fallback[0] if _compile._fallback else "no fallback")
""")


def _run(env_extra, tmp="/proc"):
    pytest.importorskip("numba")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME",
                                                            "CRANECTL_NO_NUMBA")}
    env.update(PYTHONPATH=str(SRC), **env_extra)
    return subprocess.run([sys.executable, "-c", SCRIPT, tmp], env=env, capture_output=True,
                          text=True, timeout=120)


def test_no_place_for_the_cache_compiles_uncached_without_a_traceback():
    p = _run({"HOME": "/proc"})  # HOME and the temporary folder not writable
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert p.stdout.split() == ["2", "None"]


def test_a_folder_of_the_users_takes_the_cache_when_numba_has_none(tmp_path):
    p = _run({"HOME": "/proc"}, str(tmp_path))  # HOME read-only, a temporary folder
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    d = tmp_path / f"cranectl-numba-{os.getuid()}"
    assert p.stdout.split() == ["2", str(d)]
    assert list(d.rglob("*.nbi")), "nothing was cached there"


def test_the_notice_says_a_long_block_compiles_and_how_long_it_took(monkeypatch):
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "parent_process", lambda: None)  # a main process
    out = io.StringIO()
    with _compile.compile_notice(after=0.01, stream=out):
        time.sleep(0.3)
    text = out.getvalue()
    assert text.startswith("cranectl: compiling the compiled loop's kernels (first run only)")
    assert text.endswith(" s\n") and " done in " in text and text.count("\n") == 1


def _notice_in_a_worker(path):
    with open(path, "w") as out, _compile.compile_notice(after=0.01, stream=out):
        time.sleep(0.3)


def test_a_workers_notice_is_two_whole_lines(tmp_path):
    """A pool's worker shares its parent's stderr with the other workers and the progress
    bar: it says that it compiles, and what it took, in lines of their own."""
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork here")
    p = multiprocessing.get_context("fork").Process(target=_notice_in_a_worker,
                                                    args=(tmp_path / "err",))
    p.start()
    p.join(30)
    assert p.exitcode == 0
    lines = (tmp_path / "err").read_text().split("\n")
    assert lines[0] == "cranectl: compiling the compiled loop's kernels (first run only) ..."
    assert re.fullmatch(r"cranectl: compiled the compiled loop's kernels in \d+ s", lines[1])
    assert lines[2:] == [""]


def test_a_workers_notice_on_a_terminal_clears_the_bars_line_first(monkeypatch):
    import multiprocessing

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())
    out = Terminal()
    with _compile.compile_notice(after=0.01, stream=out):
        time.sleep(0.3)
    lines = out.getvalue().split("\n")
    assert len(lines) == 3 and lines[2] == ""
    assert all(ln.startswith("\r\x1b[2Kcranectl: compil") for ln in lines[:2]), lines


def test_the_notice_stays_quiet_for_a_short_block():
    out = io.StringIO()
    with _compile.compile_notice(after=5.0, stream=out):
        pass
    time.sleep(0.05)
    assert out.getvalue() == ""


def test_the_first_compiled_run_of_a_process_gives_the_notice_once(monkeypatch):
    from cranectl.control import registry
    from cranectl.plant import CraneModel, _kernels
    from cranectl.reference import Circle
    from cranectl.sim import _fast, simulate

    if not _kernels.COMPILED:
        pytest.skip("Numba not active")
    entered = []

    class Note:
        def __enter__(self):
            entered.append("in")

        def __exit__(self, *exc):
            entered.append("out")

    monkeypatch.setattr(_fast, "compile_notice", Note)
    monkeypatch.setattr(_fast, "_ran", set())
    m = CraneModel("chapter")
    for _ in range(2):
        r = simulate(m, registry.build("pd", ts=0.01), Circle(R_d=0.6), 0.5)
        assert r.meta["engine"] == "compiled"
    assert entered == ["in", "out"]
