"""Stopping a job: SIGTERM is handled like Ctrl-C, worker processes die with the parent
(even on SIGKILL), and an interrupt a library swallows still stops the job before it
writes anything."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cranectl.cli import main
from cranectl.plant import CraneModel


def _children(pid):
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _start_chapter(out):
    return subprocess.Popen(
        [sys.executable, "-m", "cranectl", "chapter", "--quick", "--workers", "2", "--quiet",
         "--no-animation", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _workers_of(p, n=2, timeout=90.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        kids = [k for k in _children(p.pid) if _alive(k)]
        if len(kids) >= n:
            return kids
        assert p.poll() is None, p.communicate()
        time.sleep(0.2)
    raise AssertionError("the job started no workers")


def _gone(pids, timeout=10.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if not any(_alive(k) for k in pids):
            return True
        time.sleep(0.1)
    return False


def test_sigterm_stops_the_job_like_ctrl_c_and_its_workers_with_it(tmp_path):
    p = _start_chapter(tmp_path / "chapter")
    kids = _workers_of(p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert "terminated; nothing half-written was left behind" in err and "Traceback" not in err
    assert _gone(kids)
    assert list(tmp_path.iterdir()) == []  # no report, no .partial- folder


def test_workers_die_when_the_parent_is_killed(tmp_path):
    p = _start_chapter(tmp_path / "chapter")
    kids = _workers_of(p)
    p.kill()
    p.communicate(timeout=60)
    try:
        assert _gone(kids), [k for k in kids if _alive(k)]
    finally:
        for k in kids:  # do not leave them to the next test if the check failed
            if _alive(k):
                os.kill(k, signal.SIGKILL)


def _swallowing(fn):
    """``fn`` as a call that, the first time, receives a SIGINT and swallows it (what
    Numba's first compilation does to a Ctrl-C)."""
    calls = []

    def wrapped(*a, **k):
        calls.append(1)
        if len(calls) == 1:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.5)
            except KeyboardInterrupt:
                pass  # swallowed
        return fn(*a, **k)

    return wrapped, calls


@pytest.fixture
def ctrl_c_handled():
    """Python's own Ctrl-C handler for the test, also when the test process was started
    with SIGINT ignored (a background job of a shell), which cranectl respects."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_an_interrupt_a_library_swallows_still_stops_the_job(tmp_path, monkeypatch, engine,
                                                             ctrl_c_handled):
    """The interrupt is raised inside a call that catches it: the compiled loop's first
    chunk, or a plant step of the per-sample loop. The job stops at its next progress
    step, exit 130, and writes nothing."""
    from cranectl.sim import _fast

    if engine == "compiled":
        wrapped, calls = _swallowing(_fast.closed_loop)
        monkeypatch.setattr(_fast, "closed_loop", wrapped)
    else:
        monkeypatch.setattr(_fast, "plan", lambda controller: None)  # no compiled plan
        wrapped, calls = _swallowing(CraneModel.step)
        monkeypatch.setattr(CraneModel, "step", wrapped)
    out = tmp_path / "o"
    code = main(["simulate", "--quiet", "--duration", "5", "--out", str(out)])
    assert calls, "the patched call was not reached"
    assert code == 130
    assert not out.exists()
    if engine == "python":
        assert len(calls) <= 201  # stopped at the next progress step, not at the end
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_an_error_left_by_a_swallowed_interrupt_is_the_interrupt(tmp_path, monkeypatch, capsys,
                                                                  ctrl_c_handled):
    """Numba, interrupted inside a compile, swallows the KeyboardInterrupt and fails the
    next compile with a RuntimeError: the job ends as interrupted (exit 130, one line,
    nothing written), not with that error's traceback. Without an interrupt the same error
    is not hidden."""
    from cranectl.sim import _fast

    def broken(*a, **k):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
        except KeyboardInterrupt:
            pass  # swallowed
        raise RuntimeError("no compiled object yet for <Library 'antiswing_law'>")

    monkeypatch.setattr(_fast, "closed_loop", broken)
    out = tmp_path / "o"
    assert main(["simulate", "--quiet", "--duration", "1", "--out", str(out)]) == 130
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cranectl: interrupted"), lines
    assert not out.exists()

    def failing(*a, **k):
        raise RuntimeError("a fault of the code, not of a Ctrl-C")

    monkeypatch.setattr(_fast, "closed_loop", failing)
    with pytest.raises(RuntimeError, match="a fault of the code"):
        main(["simulate", "--quiet", "--duration", "1", "--out", str(tmp_path / "p")])


def test_simulate_interrupt_handlers_are_restored_after_a_run(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    assert main(["simulate", "--quiet", "--duration", "0.1", "--out", str(tmp_path / "o")]) == 0
    assert signal.getsignal(signal.SIGTERM) == before


def test_ctrl_c_while_the_command_line_is_being_built_is_one_line(monkeypatch, capsys):
    """Building the parser imports the compiled parts (seconds on a cold start): a Ctrl-C
    then used to end in a KeyboardInterrupt traceback."""
    import cranectl.cli as cli

    def slow_import():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", slow_import)
    assert cli.main(["simulate"]) == 130
    err = capsys.readouterr().err
    lines = err.strip().splitlines()  # one line that says what happened, no traceback
    assert len(lines) == 1 and lines[0].startswith("cranectl: interrupted"), err
    assert "nothing half-written" in lines[0]


def test_sigterm_inside_an_exec_string_still_exits_143_under_python_m(tmp_path):
    """A signal that lands while a library runs ``exec("...")`` (scipy's array-API shim
    does, during the imports) leaves CPython 3.11 believing a KeyboardInterrupt went
    unhandled, and under ``python -m`` the process would then end by SIGINT (-2) after
    printing 'terminated'. Here the job's own code is that exec, so it is deterministic."""
    (tmp_path / "execjob.py").write_text(
        "import sys\n"
        "import cranectl.cli as cli\n"
        "def job(a):\n"
        "    exec('import os, signal, time\\nos.kill(os.getpid(), signal.SIGTERM)\\n'\n"
        "         'time.sleep(5)')\n"
        "    return 0\n"
        "cli.cmd_simulate = job\n"
        "sys.exit(cli.main(['simulate', '--out', sys.argv[1]]))\n")
    import cranectl

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path), str(Path(cranectl.__file__).resolve().parent.parent)]))
    p = subprocess.run([sys.executable, "-m", "execjob", str(tmp_path / "o")], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 143, (p.returncode, p.stderr[-500:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cranectl: terminated"), p.stderr
    assert not (tmp_path / "o").exists()
