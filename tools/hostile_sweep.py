"""Throw a few hundred careless or hostile inputs at the command line and the API and
count how many are handled cleanly. Not part of the test suite (it takes minutes).

    MPLBACKEND=Agg PYTHONPATH=src python tools/hostile_sweep.py [--list] [--only WORD]

Clean means:

- command line (run in this process through ``cranectl.cli.main``): a refused input
  ends with exit status 2 and exactly one line on stderr that names the bad value (the
  case's ``needle``), no traceback, and no file written; an accepted one ends with 0 or
  1 (a run that stopped early) and no traceback.
- API: a refused input raises ValueError or TypeError (MemoryError for a run too big
  to hold) whose one-line message names the bad value, or a run returns a result whose
  status says what went wrong; a user's own exception comes back unchanged. A bare
  library error (IndexError, KeyError, StopIteration, ZeroDivisionError, AttributeError,
  a numpy error) or a message that does not name the file or value is not clean.
- signals (a few real processes): SIGINT and SIGTERM end the job with 130 / 143, one
  line, no worker left, nothing half-written.

The table at the end counts cases per group; each unclean case is printed with what
happened.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Case:
    group: str
    name: str
    run: object  # callable(tmpdir) -> (clean: bool, detail: str)
    tags: tuple = field(default_factory=tuple)


CASES: list[Case] = []


def case(group, name):
    def deco(fn):
        CASES.append(Case(group, name, fn))
        return fn
    return deco


# ---------------------------------------------------------------------------------------
# command line, in-process

def cli(argv, cwd):
    """Run ``cranectl argv`` in this process in folder ``cwd``: (code, stdout, stderr,
    exception text or None)."""
    from cranectl.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    exc = None
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(argv))
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else 2
            except BaseException as e:  # escaped main: a traceback for the user
                code = None
                exc = "".join(traceback.format_exception_only(type(e), e)).strip()
    finally:
        os.chdir(old)
    return code, out.getvalue(), err.getvalue(), exc


def _files(d: Path):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def refused(argv, needle, before=None):
    """A CLI case that must be refused: exit 2, one line naming ``needle``, nothing new."""
    def run(tmp):
        if before:
            before(tmp)
        had = _files(tmp)
        code, out, err, exc = cli(argv, tmp)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        if exc:
            return False, f"escaped main: {exc}"
        if code != 2:
            return False, f"exit {code}, stderr {err.strip()[:200]!r}"
        if len(lines) != 1 or "Traceback" in err:
            return False, f"{len(lines)} stderr lines: {err.strip()[:300]!r}"
        if needle.lower() not in lines[0].lower():
            return False, f"message does not name {needle!r}: {lines[0][:200]!r}"
        new = sorted(set(_files(tmp)) - set(had))
        if new:
            return False, f"left files behind: {new[:5]}"
        return True, lines[0][:160]
    return run


def accepted(argv, codes=(0, 1), check=None):
    def run(tmp):
        code, out, err, exc = cli(argv, tmp)
        if exc:
            return False, f"escaped main: {exc}"
        if code not in codes or "Traceback" in err:
            return False, f"exit {code}: {err.strip()[:300]!r}"
        if check:
            return check(tmp, out, err)
        return True, out.strip().splitlines()[0][:160] if out.strip() else "ok"
    return run


SIM = ["simulate", "--quiet", "--duration", "0.2", "--out", "o"]

BAD_NUMBERS = ["nan", "inf", "-inf", "-1", "0", "abc", "", "1e400", "-0", "0x10", "1,2",
               "--1", "1e-320", "None"]

for opt in ("--duration", "--ts", "--h", "--R-d"):
    for v in BAD_NUMBERS:
        needle = opt if v in ("abc", "", "0x10", "1,2", "--1", "None") else ""
        # a value argparse refuses names the option; one we refuse names the value
        CASES.append(Case("cli simulate numbers", f"{opt} {v!r}",
                          refused([*SIM, f"{opt}={v}"], needle or {
                              "nan": "nan", "inf": "inf", "-inf": "inf", "-1": "-1",
                              "0": "0", "1e400": "inf", "-0": "0", "1e-320": "",
                          }.get(v, v))))

for opt in ("--kp", "--kd", "--ki"):
    for v in ["nan", "inf", "abc", "1,2", "1,2,3,4", "", ",,", "1;2;3", "1e400"]:
        CASES.append(Case("cli simulate gains", f"{opt} {v!r}",
                          refused([*SIM, f"{opt}={v}"], v if v != "" else opt)))

for v in ["-1", "1.5", "abc", "", "-0x1", "1e3"]:
    CASES.append(Case("cli seeds", f"simulate --seed {v!r}", refused([*SIM, f"--seed={v}"],
                                                                      "--seed")))
    CASES.append(Case("cli seeds", f"chapter --seed {v!r}",
                      refused(["chapter", "--quick", "--quiet", "--out", "c", f"--seed={v}"],
                              "--seed")))

LONG = "x" * 5000
for opt, vals in (("--preset", ["moon", "", "CHAPTER ", "π", LONG[:300], "../chapter"]),
                  ("--controller", ["magic", "", "PD", "pd ", "pd+", "+", "π", LONG[:300]]),
                  ("--trajectory", ["zigzag", "", "Circle", "p2p2", "π"]),
                  ("--gains", ["foo", "", "LAMBDA", "pwm2"])):
    for v in vals:
        CASES.append(Case("cli names", f"{opt} {v[:20]!r}", refused([*SIM, f"{opt}={v}"],
                                                                    v[:40] or "''")))

for v, needle in [("M_c=-1", "-1"), ("M_c=nan", "nan"), ("M_c", "M_c"), ("=1", "=1"),
                  ("X=1", "X=1"), ("M_c=abc", "abc"), ("g=0", "g"), ("M_s=0", "M_s"),
                  ("M_w=-0.0", "M_w"), ("M_c=inf", "inf"), ("M_c=1e400", "inf"),
                  ("M_c=", "M_c")]:
    CASES.append(Case("cli params", f"--param {v}", refused([*SIM, "--param", v], needle)))

# the other commands: each refused before it starts (tune and campaign need their extras)
for argv, needle in [
    (["campaign", "--samples", "0"], "0"), (["campaign", "--samples", "-1"], "-1"),
    (["campaign", "--samples", "abc"], "--samples"), (["campaign", "--seed", "-1"], "--seed"),
    (["campaign", "--controllers", "nosuch"], "nosuch"), (["campaign", "--controllers", ","], "','"),
    (["campaign", "--reference", "nosuch"], "nosuch"), (["campaign", "--time-scale", "nan"], "nan"),
    (["campaign", "--time-scale", "0"], "0"), (["campaign", "--ts", "0"], "0"),
    (["campaign", "--ts", "nan"], "nan"), (["campaign", "--manoeuvres", "zigzag"], "zigzag"),
    (["campaign", "--limit", "foo"], "foo"), (["campaign", "--limit", "pid+antiswing=abc"], "abc"),
    (["campaign", "--format", "xls"], "xls"), (["campaign", "--preset", "moon"], "moon"),
    (["campaign", "--workers", "0"], "--workers"), (["campaign", "--gains", "foo"], "foo"),
    (["campaign", "--controllers", "missing.toml"], "missing.toml"),
    (["tune", "--generations", "0"], "--generations"), (["tune", "--popsize", "1"], "popsize"),
    (["tune", "--seeds", "0"], "--seeds"), (["tune", "--laps", "nan"], "nan"),
    (["tune", "--sigma0", "-1"], "-1"), (["tune", "--h", "0"], "--h"),
    (["tune", "--h", "1e-12"], "1e-12"), (["tune", "--h", "0.003"], "0.003"),
    (["tune", "--base", "missing.toml"], "missing.toml"), (["tune", "--preset", "moon"], "moon"),
    (["tune", "--workers", "0"], "--workers"), (["tune", "--move-time", "-1"], "-1"),
    (["tune", "--hold", "nan"], "nan"), (["tune", "--peak-ref", "0"], "--peak-ref"),
    (["run", "--rig", "bogus", "--duration", "1"], "bogus"),
    (["run", "--rig", "tcp://127.0.0.1:1", "--duration", "1"], "127.0.0.1:1"),
    (["run", "--controller", "magic", "--duration", "1"], "magic"),
    (["run", "--config", "missing.toml", "--duration", "1"], "missing.toml"),
    (["run", "--duration", "nan"], "nan"),
]:
    CASES.append(Case("cli tune, campaign, run", " ".join(argv[:3]),
                      refused([*argv, "--quiet", "--out", "o"], needle)))


def _mkfile(name, text="mine"):
    def f(tmp):
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return f


for argv, needle, before in [
    (["simulate", "--quiet", "--duration", "0.2", "--out", ""], "empty", None),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "/proc/x"], "/proc/x", None),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "f.txt"], "f.txt", _mkfile("f.txt")),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "f.txt/sub"], "f.txt",
     _mkfile("f.txt")),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "d"], "run.csv", _mkfile("d/run.csv")),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "d"], "summary.json",
     _mkfile("d/summary.json")),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "/dev/null"], "/dev/null", None),
    (["chapter", "--quick", "--quiet", "--out", ""], "empty", None),
    (["chapter", "--quick", "--quiet", "--out", "t", "--overwrite"], "not written",
     _mkfile("t/thesis.tex")),
    (["chapter", "--quick", "--quiet", "--out", "t"], "--overwrite", _mkfile("t/thesis.tex")),
    (["chapter", "--quick", "--quiet", "--out", "f.txt", "--overwrite"], "f.txt",
     _mkfile("f.txt")),
    (["chapter", "--quick", "--quiet", "--out", ".", "--overwrite"], "current folder", None),
    (["chapter", "--quick", "--quiet", "--out", "..", "--overwrite"], "current folder", None),
    (["chapter", "--quick", "--quiet", "--out", "/proc", "--overwrite"], "/proc", None),
    (["chapter", "--quick", "--quiet", "--out", "/proc/report"], "/proc/report", None),
    (["chapter", "--quick", "--quiet", "--out", "/dev/shm", "--overwrite"], "/dev/shm", None),
    (["chapter", "--quick", "--quiet", "--out", "/", "--overwrite"], "'/'", None),
    (["chapter", "--quick", "--quiet", "--out", "c", "--preset", "moon"], "moon", None),
    (["chapter", "--quick", "--quiet", "--out", "c", "--workers", "0"], "--workers", None),
    (["chapter", "--quick", "--quiet", "--out", "c", "--workers", "-3"], "--workers", None),
    (["chapter", "--quick", "--quiet", "--out", "c", "--workers", "two"], "--workers", None),
    (["chapter", "--quick", "--quiet", "--out", "c", "--bogus"], "--bogus", None),
    (["simulate", "--bogus"], "--bogus", None),
    (["nonsense"], "nonsense", None),
    (["simulate", "--duration"], "--duration", None),
]:
    CASES.append(Case("cli output folders and misuse", " ".join(argv)[:70],
                      refused(argv, needle, before)))

for argv, needle in [
    ([*SIM, "--duration", "1e7"], "would need about"),
    ([*SIM, "--duration", "1e12"], "would need about"),
    ([*SIM, "--duration", "1e300"], "would need about"),
    ([*SIM, "--h", "1e-12"], "substeps"),
    ([*SIM, "--h", "1e-9"], "substeps"),
    ([*SIM, "--ts", "1e12"], "substeps"),
    ([*SIM, "--kp", "-100"], "-100"),
    ([*SIM, "--h", "0.02"], "h=0.02"),
    ([*SIM, "--h", "0.003"], "0.003"),
    ([*SIM, "--duration", "0.001"], "shorter than one sample"),
    ([*SIM, "--duration", "1e-300"], "shorter than one sample"),
    ([*SIM, "--R-d", "1.6"], "line range"),
    ([*SIM, "--R-d", "0.01"], "line range"),
    ([*SIM, "--R-d", "1e9"], "line range"),
    ([*SIM, "--trajectory", "p2p", "--R-d", "0.22", "--duration", "10"], "outside the range"),
    ([*SIM, "--trajectory", "p2p", "--R-d", "0.2"], "0.2"),
    ([*SIM, "--config", "missing.toml"], "missing.toml"),
    ([*SIM, "--config", "."], "."),
]:
    CASES.append(Case("cli sizes and ranges", " ".join(argv[5:])[:70], refused(argv, needle)))


ADAPT = ["config", "adapt", "industrial-tuned", "--plant", "workshop", "--quiet"]
for argv, needle, before in [
    ([*ADAPT, "--conditions", "windy", "--out", "a.toml"], "windy", None),
    ([*ADAPT, "--conditions", "", "--out", "a.toml"], "--conditions", None),
    ([*ADAPT, "--out", "a.toml"], "--overwrite", _mkfile("a.toml")),
    ([*ADAPT, "--out", "no/such/a.toml"], "no/such", None),
    ([*ADAPT, "--out", "/proc/a.toml"], "/proc/a.toml", None),
    ([*ADAPT, "--ts", "nan", "--out", "a.toml"], "nan", None),
    ([*ADAPT, "--from", "moon", "--out", "a.toml"], "moon", None),
    (["config", "check", "industrial-tuned", "--plant", "workshop", "--conditions", "x" * 300],
     "--conditions", None),
    (["config", "check", "industrial-tuned", "--plant", "workshop", "--ts", "-1"], "-1", None),
    (["margins", "--config", "chapter-drive", "--conditions", "windy"], "windy", None),
]:
    CASES.append(Case("cli config commands", " ".join(argv[2:])[:70],
                      refused(argv, needle, before)))


def _cfg(text):
    return lambda tmp: (tmp / "c.toml").write_text(text) if isinstance(text, str) else \
        (tmp / "c.toml").write_bytes(text)


for name, text in [("empty", ""), ("garbage", "[[[ not toml"), ("binary", b"\x00\xff\xfe"),
                   ("wrong type", 'controller = 5\n'), ("unknown key", 'bogus = 1\n')]:
    CASES.append(Case("cli config files", f"--config {name}",
                      refused([*SIM, "--config", "c.toml"], "c.toml", _cfg(text))))


def _integrator(tmp, out, err):
    ok = "integrator unstable" in out
    return ok, out.strip().splitlines()[0][:160] if out.strip() else err[:160]


for argv, check in [
    ([*SIM, "--ts", "0.05", "--h", "0.05", "--duration", "3"], _integrator),
    ([*SIM, "--ts", "0.02", "--h", "0.02", "--duration", "3"], None),
    ([*SIM, "--duration", "0.01"], None),
    ([*SIM, "--duration", "0.015"], None),
    ([*SIM, "--R-d", "1.5"], None),
    ([*SIM, "--R-d", "0.05"], None),
    ([*SIM, "--seed", "0"], None),
    ([*SIM, "--seed", "123456789012"], None),
    ([*SIM, "--kp", "0", "--kd", "0"], None),
    ([*SIM, "--kp", "1e6", "--kd", "1e6"], None),
    ([*SIM, "--ts", "1e12", "--h", "1e12", "--duration", "1e12"],
     lambda tmp, out, err: ("integrator unstable" in out or "diverged" in out, out[:160])),
    ([*SIM, "--controller", "pd+fcmac+antiswing"], None),
    ([*SIM, "--controller", "lqr+i"], None),
    ([*SIM, "--param", "M_c=100"], None),
    ([*SIM, "--param", "M_c=1e-6"], None),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "deep/a/b/c"], None),
    (["simulate", "--quiet", "--duration", "0.2", "--out", "sp ace/ü"], None),
]:
    CASES.append(Case("cli accepted", " ".join(argv[5:])[:70], accepted(argv, check=check)))


def _twice(tmp):
    for _ in range(2):
        code, out, err, exc = cli(SIM, tmp)
        if code != 0 or exc:
            return False, f"exit {code} {exc or err[:200]}"
    (tmp / "o" / "mine.txt").write_text("keep")
    code, out, err, exc = cli(SIM, tmp)
    return (code == 0 and (tmp / "o" / "mine.txt").read_text() == "keep",
            "re-run keeps the user's file")


CASES.append(Case("cli accepted", "simulate into its own folder three times", _twice))


# ---- the rig path, state files and in-place outputs (run, tune, campaign, rig serve)

RUN = ["run", "--rig", "sim", "--quiet", "--no-plot", "--duration", "0.2"]


def _garbage_peer(tmp):
    """A TCP server on 127.0.0.1 that answers every request with an HTTP error; its port
    goes into ``tmp/port``."""
    import socket
    import threading

    srv = socket.create_server(("127.0.0.1", 0))
    (tmp / ".port").write_text(str(srv.getsockname()[1]))

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            with c:
                try:
                    c.recv(512)
                    c.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
                except OSError:
                    pass

    threading.Thread(target=serve, daemon=True).start()


def _peer_run(tmp):
    _garbage_peer(tmp)
    port = (tmp / ".port").read_text()
    (tmp / ".port").unlink()
    return refused(["run", "--rig", f"tcp://127.0.0.1:{port}", "--quiet", "--no-plot",
                    "--duration", "1", "--out", "o"], f"127.0.0.1:{port}")(tmp)


def _manifest(job, *files):
    def f(tmp):
        from cranectl._io import write_manifest

        (tmp / "d").mkdir(exist_ok=True)
        for name, text in files:
            (tmp / "d" / name).write_text(text)
        write_manifest(tmp / "d", job, [n for n, _ in files])
    return f


def _state(meta):
    def f(tmp):
        np.savez(tmp / "s.npz", __cranectl_state__=np.array(meta))
    return f


def _fifo(tmp):
    os.mkfifo(tmp / "c.toml")


CASES.append(Case("cli rig, state files, outputs", "run --rig on a peer that is not a rig",
                  _peer_run))
for argv, needle, before in [
    ([*RUN, "--out", "d"], "run.csv", _mkfile("d/run.csv")),
    ([*RUN, "--out", "d", "--overwrite"], "faults.log", _mkfile("d/faults.log")),
    ([*RUN, "--out", "d"], "not empty", _mkfile("d/notes.txt")),
    ([*RUN, "--out", "d"], "--overwrite", _manifest("run", ("run.csv", "x"))),
    ([*RUN, "--out", "o", "--save-state", "w.txt"], "w.txt", None),
    ([*RUN, "--out", "o", "--save-state", "no/w.npz"], "no/w.npz", None),
    ([*RUN, "--out", "o", "--load-state", "s.npz"], "s.npz", _state('"text"')),
    ([*RUN, "--out", "o", "--load-state", "s.npz"], "s.npz", _state("[1, 2]")),
    (["tune", "--quiet", "--out", "d"], "tuned.toml", _mkfile("d/tuned.toml")),
    (["tune", "--quiet", "--out", "d"], "not empty", _mkfile("d/checkpoint.pkl")),
    (["tune", "--quiet", "--out", "d"], "checkpoint.json",
     _manifest("tune", ("checkpoint.json", '{"format": "cranectl-tune-check'))),
    (["campaign", "--quiet", "--out", "d", "--samples", "1", "--controllers", "pd"],
     "campaign.json", _mkfile("d/campaign.json", "[]")),
    (["rig", "serve", "--port", "0", "--watchdog", "nan"], "nan", None),
    (["rig", "serve", "--port", "0", "--watchdog=-1"], "-1", None),
    (["rig", "serve", "--port", "0", "--watchdog", "0"], "--watchdog", None),
    (["rig", "serve", "--port", "0", "--watchdog", "inf"], "inf", None),
    (["rig", "serve", "--port", "0", "--ts", "1e39"], "--ts", None),
    (["rig", "serve", "--port", "0", "--host", "999.1.1.1", "--allow", "any"], "999.1.1.1",
     None),
    (["rig", "serve", "--port", "0", "--host", "0.0.0.0"], "--allow", None),
    (["rig", "serve", "--port", "0", "--idle-timeout", "0"], "--idle-timeout", None),
    ([*SIM, "--config", "c.toml"], "n_rules", _cfg("[compensator.x]\nn_rules = 100000000\n")),
    ([*SIM, "--config", "c.toml"], "nested", _cfg("a = " + "[" * 50000 + "]" * 50000 + "\n")),
    ([*SIM, "--config", "c.toml"], "inputs", _cfg("[compensator.x]\ninputs = [[1]]\n")),
    ([*SIM, "--config", "c.toml"], "entry_time",
     _cfg('[antiswing]\nkind = "damper"\nentry_time = 1e-320\n')),
    ([*SIM, "--config", "c.toml"], "resolution", _cfg("[compensator.x]\nresolution = 0\n")),
    ([*SIM, "--config", "c.toml"], "name", _cfg('name = "' + "n" * 500_000 + '"\n')),
    ([*SIM, "--config", "c.toml"], "c.toml", _fifo),
    ([*SIM, "--config", "/dev/zero"], "/dev/zero", None),
]:
    CASES.append(Case("cli rig, state files, outputs", " ".join(argv)[:70],
                      refused(argv, needle, before)))


# ---------------------------------------------------------------------------------------
# API

def raises(fn, needle, kinds=(ValueError, TypeError)):
    def run(tmp):
        try:
            r = fn(tmp)
        except kinds as e:
            msg = str(e)
            if "\n" in msg.strip():
                return False, f"{type(e).__name__} over several lines: {msg[:200]!r}"
            if needle and needle.lower() not in msg.lower():
                return False, f"{type(e).__name__} not naming {needle!r}: {msg[:200]!r}"
            return True, f"{type(e).__name__}: {msg[:140]}"
        except BaseException as e:
            return False, f"bare {type(e).__name__}: {str(e)[:200]}"
        return False, f"accepted, returned {type(r).__name__} {getattr(r, 'status', '')!r}"
    return run


def stops(fn, needle):
    """A run that must come back with a status naming the problem (data kept)."""
    def run(tmp):
        try:
            r = fn(tmp)
        except BaseException as e:
            return False, f"raised {type(e).__name__}: {str(e)[:200]}"
        if r.ok or needle.lower() not in r.status.lower():
            return False, f"status {r.status[:200]!r}"
        return True, r.status[:160]
    return run


def _model():
    from cranectl.plant import CraneModel
    return CraneModel("chapter")


def _sim(duration=0.2, ctrl=None, ref=None, **kw):
    from cranectl.control import PD
    from cranectl.reference import Circle
    from cranectl.sim import simulate
    return simulate(_model(), ctrl or PD(), ref or Circle(R_d=0.6), duration, **kw)


for v, needle in [(None, "None"), ("1", "'1'"), ([1.0], "[1.0]"), (True, "True"),
                  (1j, "1j"), (float("nan"), "nan"), (-1.0, "-1"), (0, "0"),
                  (float("inf"), "inf"), (np.array([1.0, 2.0]), "duration")]:
    CASES.append(Case("api simulate arguments", f"duration={v!r}"[:60],
                      raises(lambda tmp, v=v: _sim(v), needle)))
for kw, needle in [({"ts": 0.0}, "ts"), ({"ts": -0.01}, "ts"), ({"ts": "0.01"}, "ts"),
                   ({"h": 0.0}, "h"), ({"h": None}, "h"), ({"h": float("nan")}, "nan"),
                   ({"h": 0.02}, "h=0.02"), ({"h": 3e-3}, "0.003"), ({"h": 1e-12}, "substeps"),
                   ({"ts": 1e12}, "substeps"), ({"ts": True}, "True"),
                   ({"max_steps": 10}, "max_steps"), ({"on_error": "ignore"}, "ignore"),
                   ({"engine": "warp"}, "warp"), ({"payload_force": np.zeros((3, 3))}, "shape"),
                   ({"payload_force": lambda t: [0, 0]}, "payload_force"),
                   ({"payload_force": lambda t: [np.nan, 0, 0]}, "payload_force")]:
    CASES.append(Case("api simulate arguments", f"{kw}"[:60],
                      raises(lambda tmp, kw=kw: _sim(**kw), needle)))
for x0, needle in [([0] * 9, "x0"), ([np.nan] * 10, "x0"), ("abc", "abc"),
                   ([0, 0, 0, 0, 0, 0, 0, 0, 0, 0], "R"), ([0, 0, 0, 0, -1, 0, 0, 0, 0, 0], "R"),
                   ([[0] * 10], "x0"), (None if False else {"a": 1}, "x0"),
                   (np.full((10, 1), 0.6), "shape (10, 1)")]:
    CASES.append(Case("api simulate arguments", f"x0={x0!r}"[:60],
                      raises(lambda tmp, x0=x0: _sim(x0=x0), needle)))
CASES.append(Case("api simulate arguments", "duration=1e12",
                  raises(lambda tmp: _sim(1e12), "would need", (MemoryError,))))
CASES.append(Case("api simulate arguments", "duration=1e9",
                  raises(lambda tmp: _sim(1e9), "would need", (MemoryError,))))


class Ctl:
    """A controller that returns ``what(t)``."""

    def __init__(self, what):
        self.what, self.ts, self.learning, self.learned_keys, self.log = what, 0.01, False, (), {}

    def reset(self):
        pass

    def state_dict(self):
        return {}

    def load_state_dict(self, d):
        pass

    def __call__(self, t, x, ref):
        return self.what(t)


class Boom(Exception):
    pass


def _boom(t):
    if t > 0.05:
        raise Boom("the user's bug")
    return np.zeros(3)


for name, what, needle in [
    ("returns NaN", lambda t: [np.nan, 0, 0], "non-finite"),
    ("returns inf", lambda t: [np.inf, 0, 0], "non-finite"),
    ("returns 2 forces", lambda t: [0, 0], "ill-shaped"),
    ("returns 4 forces", lambda t: [0, 0, 0, 0], "ill-shaped"),
    ("returns None", lambda t: None, "controller"),
    ("returns a string", lambda t: "abc", "controller"),
    ("returns a matrix", lambda t: np.zeros((3, 3)), "ill-shaped"),
    ("raises ZeroDivisionError", lambda t: 1 / 0, "ZeroDivisionError"),
    ("raises its own error later", _boom, "the user's bug"),
    ("raises KeyError", lambda t: {}["k"], "KeyError"),
    ("huge forces", lambda t: [1e300, 1e300, 1e300], ""),
]:
    fn = (lambda tmp, w=what: _sim(ctrl=Ctl(w), engine="python"))
    if name == "huge forces":
        CASES.append(Case("api controllers", name, lambda tmp, w=what: (
            (lambda r: (r["sat_x"].sum() > 0, r.status[:100]))(_sim(ctrl=Ctl(w))))))
    else:
        CASES.append(Case("api controllers", name, stops(fn, needle)))


def _user_error_comes_back(tmp):
    try:
        _sim(ctrl=Ctl(_boom), on_error="raise")
    except Boom:
        return True, "Boom propagated"
    except BaseException as e:
        return False, f"{type(e).__name__}: {e}"
    return False, "nothing raised"


CASES.append(Case("api controllers", "on_error='raise' gives the user's exception back",
                  _user_error_comes_back))


class Ref:
    def __init__(self, fn):
        from cranectl.reference import Circle
        self.c, self.fn = Circle(R_d=0.6), fn

    def __call__(self, t):
        return self.fn(self.c(t), t)


def _nan_after(s, t):
    if t > 0.05:
        s.q[0] = np.nan
    return s


for name, fn, needle in [
    ("NaN position after 0.05 s", _nan_after, "reference"),
    ("inf velocity", lambda s, t: s._replace(qd=s.qd + np.inf), "reference"),
    ("NaN acceleration", lambda s, t: s._replace(qdd=s.qdd * np.nan), "reference"),
    ("returns None", lambda s, t: None, "reference"),
    ("returns 2 arrays", lambda s, t: (s.q, s.qd), "reference"),
    ("short arrays", lambda s, t: (s.q[:3], s.qd, s.qdd), "reference"),
    ("strings", lambda s, t: ("a", "b", "c"), "reference"),
    ("positions at 1e300", lambda s, t: s._replace(q=s.q + 1e300), "beyond the crane's range"),
    ("x_w at 1e300 after 0.05 s", lambda s, t: s._replace(q=s.q + [1e300 * (t > 0.05), 0, 0, 0, 0]),
     "x_w=1e+300"),
]:
    for engine in ("auto", "python"):
        def go(tmp, fn=fn, engine=engine):
            try:
                return _sim(ref=Ref(fn), engine=engine)
            except ValueError as e:  # refused at the start: also clean if it says so
                class R:
                    ok, status = False, str(e)
                return R
        CASES.append(Case("api references", f"{name} ({engine})", stops(go, needle)))


def _load(name, content=None, writer=None, needle=None):
    def run(tmp):
        from cranectl.sim import SimResult
        p = tmp / name
        if writer:
            writer(p)
        elif content is not None:
            p.write_bytes(content) if isinstance(content, bytes) else p.write_text(content)
        return raises(lambda t: SimResult.load(p), needle or str(p))(tmp)
    return run


def _saved(ext):
    from cranectl.control import PD
    from cranectl.reference import Circle
    from cranectl.sim import simulate
    r = simulate(_model(), PD(), Circle(), 0.3)
    return r, ext


_CACHE = {}


def _good(tmp, ext):
    if ext not in _CACHE:
        r, _ = _saved(ext)
        d = Path(tempfile.mkdtemp())
        _CACHE[ext] = (r.save(d / ("run" + ext)), d)
    return _CACHE[ext]


def _writer(ext, mangle):
    def w(p):
        src, d = _good(None, ext)
        data = src.read_bytes()
        p.write_bytes(mangle(data))
        if ext == ".csv":
            (p.with_suffix(".json")).write_bytes((d / "run.json").read_bytes())
    return w


for ext in (".npz", ".csv", ".mat"):
    for frac in (0.0, 0.1, 0.5, 0.9, 0.99):
        CASES.append(Case("api result files", f"{ext} truncated to {frac:.0%}",
                          _load("r" + ext, writer=_writer(ext, lambda b, f=frac: b[:int(len(b) * f)]))))
    CASES.append(Case("api result files", f"{ext} random bytes",
                      _load("r" + ext, writer=_writer(ext, lambda b: os.urandom(len(b))))))
    CASES.append(Case("api result files", f"{ext} bit flips",
                      _load("r" + ext, writer=_writer(ext, lambda b: bytes(
                          c ^ 0x5A if i % 7 == 3 else c for i, c in enumerate(b))))))
    CASES.append(Case("api result files", f"{ext} missing", _load("missing" + ext)))
    CASES.append(Case("api result files", f"{ext} is a folder",
                      _load("d" + ext, writer=lambda p: p.mkdir())))
CASES.append(Case("api result files", ".txt", _load("r.txt", "x")))
CASES.append(Case("api result files", "no extension", _load("r", "x")))
CASES.append(Case("api result files", ".csv without its .json",
                  _load("r.csv", writer=lambda p: p.write_bytes(_good(None, ".csv")[0].read_bytes()))))
CASES.append(Case("api result files", ".csv with a broken .json",
                  _load("r.csv", writer=lambda p: (p.write_bytes(_good(None, ".csv")[0].read_bytes()),
                                                   p.with_suffix(".json").write_text("{")))))
CASES.append(Case("api result files", ".csv header only",
                  _load("r.csv", writer=lambda p: (p.write_text("time,x_w\n"),
                                                   p.with_suffix(".json").write_text('{"status": "ok"}')))))
CASES.append(Case("api result files", ".csv text in a cell",
                  _load("r.csv", writer=lambda p: (p.write_text("time,x_w\n0,a\n"),
                                                   p.with_suffix(".json").write_text('{"status": "ok"}')))))
CASES.append(Case("api result files", ".csv duplicate times",
                  _load("r.csv", writer=lambda p: (p.write_text("time,x_w\n0,1\n0,2\n"),
                                                   p.with_suffix(".json").write_text('{"status": "ok"}')))))


def _npz_edit(edit):
    def w(p):
        with np.load(_good(None, ".npz")[0]) as z:
            d = {k: z[k] for k in z.files}
        edit(d)
        np.savez(p, **d)
    return w


for name, edit in [("short channel", lambda d: d.update({"ch:x_w": d["ch:x_w"][:-2]})),
                   ("no time", lambda d: d.pop("time")),
                   ("no info", lambda d: d.pop("__info__")),
                   ("info not JSON", lambda d: d.update(__info__=np.array("{"))),
                   ("info a list", lambda d: d.update(__info__=np.array("[1]"))),
                   ("info without status", lambda d: d.update(__info__=np.array("{}"))),
                   ("2-D channel", lambda d: d.update({"ch:x_w": np.zeros((3, 3))})),
                   ("time backwards", lambda d: d.update(time=d["time"][::-1].copy())),
                   ("empty time", lambda d: d.update(time=np.zeros(0))),
                   ("object array", None)]:
    if edit is None:
        def w(p):
            np.savez(p, time=np.array([0.0, 1.0]), __info__=np.array([{"a": 1}], dtype=object))
        CASES.append(Case("api result files", f".npz {name}", _load("r.npz", writer=w)))
    else:
        CASES.append(Case("api result files", f".npz {name}", _load("r.npz", writer=_npz_edit(edit))))


def _save(path_fn, needle):
    def fn(tmp):
        r, _ = _saved(".npz")
        return r.save(path_fn(tmp))
    return raises(fn, needle, (ValueError, TypeError, OSError))


for name, pf, needle in [("unknown extension", lambda t: t / "r.xlsx", ".xlsx"),
                         ("no extension", lambda t: t / "r", "r"),
                         ("into /proc", lambda t: Path("/proc/r.npz"), ""),
                         ("missing folder", lambda t: t / "nope" / "r.npz", "")]:
    CASES.append(Case("api result files", f"save {name}", _save(pf, needle)))


for name, fn, needle in [
    ("preset moon", lambda t: __import__("cranectl.plant", fromlist=["preset"]).preset("moon"), "moon"),
    ("CraneModel('')", lambda t: __import__("cranectl.plant", fromlist=["CraneModel"]).CraneModel(""), "''"),
    ("CraneModel(5)", lambda t: __import__("cranectl.plant", fromlist=["CraneModel"]).CraneModel(5), "5"),
    ("M_c=-1", lambda t: __import__("cranectl.plant", fromlist=["preset"]).preset("chapter").replace(M_c=-1.0), "-1"),
    ("M_c=nan", lambda t: __import__("cranectl.plant", fromlist=["preset"]).preset("chapter").replace(M_c=float("nan")), "nan"),
    ("g=0", lambda t: __import__("cranectl.plant", fromlist=["preset"]).preset("chapter").replace(g=0.0), "g"),
    ("Quantizer(0)", lambda t: __import__("cranectl.sim", fromlist=["Quantizer"]).Quantizer(0.0), "0"),
    ("Quantizer(nan)", lambda t: __import__("cranectl.sim", fromlist=["Quantizer"]).Quantizer(float("nan")), "nan"),
    ("Circle(radius=nan)", lambda t: __import__("cranectl.reference", fromlist=["Circle"]).Circle(radius=float("nan")), "nan"),
    ("Circle(R_d=-1)", lambda t: __import__("cranectl.reference", fromlist=["Circle"]).Circle(R_d=-1.0), "-1"),
    ("Circle(omega=0)", lambda t: __import__("cranectl.reference", fromlist=["Circle"]).Circle(omega=0.0), "0"),
    ("Circle(laps=-1)", lambda t: __import__("cranectl.reference", fromlist=["Circle"]).Circle(laps=-1.0), "-1"),
    ("PointToPoint(duration=0)", lambda t: __import__("cranectl.reference", fromlist=["PointToPoint"]).PointToPoint(duration=0.0), "0"),
    ("PointToPoint(goal R=0)", lambda t: __import__("cranectl.reference", fromlist=["PointToPoint"]).PointToPoint(goal=(0, 0, 0.0)), "0"),
    ("registry.build('magic')", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("magic"), "magic"),
    ("registry.build('pd', ts=0)", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("pd", ts=0.0), "ts"),
    ("registry.build('pd', kp=nan)", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("pd", kp=float("nan")), "nan"),
    ("registry.build('pd', kp=(1,2))", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("pd", kp=(1.0, 2.0)), "kp"),
    ("registry.build('pd+fcmac', n_rules=0)", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("pd+fcmac", n_rules=0), "n_rules"),
    ("registry.build('lqr+i') without model", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("lqr+i"), "model"),
    ("PD(ts=0.02) in a 0.01 s loop", lambda t: _sim(ctrl=__import__("cranectl.control", fromlist=["PD"]).PD(ts=0.02)), "ts"),
    ("run_batch([1])", lambda t: __import__("cranectl.sim.batch", fromlist=["run_batch"]).run_batch([1], progress=False), "RunSpec"),
    ("run_batch workers=0", lambda t: __import__("cranectl.sim.batch", fromlist=["run_batch"]).run_batch([], workers=0, progress=False), "workers"),
    ("load_state_dict({})", lambda t: __import__("cranectl.control", fromlist=["registry"]).registry.build("pd+fcmac").load_state_dict({}), ""),
]:
    CASES.append(Case("api constructors", name, raises(fn, needle)))


def _summary_of(n):
    from cranectl.metrics import summary
    r, _ = _saved(".npz")
    w = r.window(0, n * 0.01 + 1e-9) if n else r.window(10.0)
    return summary(w)


for n in (0, 1, 2):
    def fn(tmp, n=n):
        try:
            s = _summary_of(n)
        except (ValueError, TypeError) as e:
            return True, f"refused: {e}"[:160]
        except BaseException as e:
            return False, f"bare {type(e).__name__}: {e}"
        return all(isinstance(v, float) for v in s.values()), f"{len(s)} numbers"
    CASES.append(Case("api metrics", f"summary of {n} samples", fn))


# ---------------------------------------------------------------------------------------
# real processes: signals

SRC_ENV = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent / "src"))


def _proc(argv, cwd):
    return subprocess.Popen([sys.executable, "-m", "cranectl", *argv], cwd=cwd, env=SRC_ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _kids(pid):
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                st = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(st[1]) == pid and st[0] != "Z":
                out.append(int(d.name))
    return out


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def signalled(argv, sig, after, code_want, workers=0):
    def run(tmp):
        p = _proc(argv, tmp)
        kids = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < after or (workers and len(kids) < workers
                                                 and time.monotonic() - t0 < 120):
            if p.poll() is not None:
                break
            kids = _kids(p.pid) or kids
            time.sleep(0.1)
        p.send_signal(sig)
        try:
            out, err = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
            for k in kids:
                if _alive(k):
                    os.kill(k, signal.SIGKILL)
            return False, "did not stop within 60 s"
        time.sleep(1.5)
        left = [k for k in kids if _alive(k)]
        for k in left:
            os.kill(k, signal.SIGKILL)
        junk = [str(q) for q in tmp.rglob("*") if ".partial-" in q.name or ".old-" in q.name]
        lines = [ln for ln in err.splitlines() if ln.strip()]
        # a signal that comes before the interpreter has reached cranectl's handler ends it
        # the default way (-signal), which is clean when it says nothing and wrote nothing
        early = p.returncode == -sig and not err.strip() and not list(tmp.iterdir())
        ok = ((p.returncode == code_want or early) and not left and not junk
              and len(lines) <= 1 and "Traceback" not in err)
        return ok, f"exit {p.returncode}, workers left {len(left)}/{len(kids)}, junk {junk[:2]}, " \
                   f"{lines[-1][:100] if lines else ''}"
    return run


SIG = [
    ("chapter SIGTERM with workers", ["chapter", "--quick", "--workers", "2", "--quiet", "--no-animation",
                                      "--out", "c"], signal.SIGTERM, 0.0, 143, 2),
    ("chapter SIGINT with workers", ["chapter", "--quick", "--workers", "2", "--quiet", "--no-animation",
                                     "--out", "c"], signal.SIGINT, 0.0, 130, 2),
    ("chapter SIGKILL with workers", ["chapter", "--quick", "--workers", "2", "--quiet", "--no-animation",
                                      "--out", "c"], signal.SIGKILL, 0.0, -9, 2),
    ("simulate SIGTERM at 1.5 s", ["simulate", "--quiet", "--duration", "200", "--out", "o"],
     signal.SIGTERM, 1.5, 143, 0),
    ("simulate SIGINT at 1.5 s", ["simulate", "--quiet", "--duration", "200", "--out", "o"],
     signal.SIGINT, 1.5, 130, 0),
]
for name, argv, sig, after, want, w in SIG:
    c = Case("signals", name, signalled(argv, sig, after, want, w))
    c.tags = ("slow",)
    CASES.append(c)


def _cold_compile_interrupt(tmp):
    """Ctrl-C while Numba compiles for the first time (an empty cache)."""
    env = dict(SRC_ENV, NUMBA_CACHE_DIR=str(tmp / "numba-cache"))
    results = []
    for delay in (3.0, 5.0, 6.5):
        for q in (tmp / "o",):
            if q.exists():
                import shutil
                shutil.rmtree(q)
        import shutil
        shutil.rmtree(tmp / "numba-cache", ignore_errors=True)
        p = subprocess.Popen([sys.executable, "-m", "cranectl", "simulate", "--quiet", "--duration",
                              "1", "--out", "o"], cwd=tmp, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=120)
        finished = p.returncode == 0 or (tmp / "o" / "run.npz").exists()
        results.append((delay, p.returncode, finished))
    ok = all(not fin and rc in (130, -2) for _, rc, fin in results)
    return ok, f"{results}"


c = Case("signals", "Ctrl-C during the first Numba compile (3 delays)", _cold_compile_interrupt)
c.tags = ("slow",)
CASES.append(c)


# ---------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="list the cases and stop")
    ap.add_argument("--only", default=None, help="run the cases whose group or name has this")
    ap.add_argument("--fast", action="store_true", help="skip the real-process signal cases")
    a = ap.parse_args(argv)
    cases = [c for c in CASES if a.only is None or a.only in c.group or a.only in c.name]
    if a.fast:
        cases = [c for c in cases if "slow" not in c.tags]
    if a.list:
        for c in cases:
            print(f"{c.group:32s} {c.name}")
        print(len(cases), "cases")
        return 0
    import warnings

    warnings.simplefilter("ignore")
    groups: dict[str, list[int]] = {}
    bad = []
    t0 = time.perf_counter()
    for i, c in enumerate(cases):
        with tempfile.TemporaryDirectory() as d:
            try:
                ok, detail = c.run(Path(d))
            except BaseException as e:  # the harness itself must not die on a case
                if isinstance(e, KeyboardInterrupt):
                    raise
                ok, detail = False, f"harness: {type(e).__name__}: {e}"
        g = groups.setdefault(c.group, [0, 0])
        g[0] += bool(ok)
        g[1] += 1
        if not ok:
            bad.append((c, detail))
        print(f"\r{i + 1}/{len(cases)} {c.group[:30]:30s}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"{'group':34s} {'clean':>6s} {'cases':>6s}")
    for g, (k, n) in groups.items():
        print(f"{g:34s} {k:6d} {n:6d}")
    total = sum(n for _, n in groups.values())
    clean = sum(k for k, _ in groups.values())
    print(f"{'total':34s} {clean:6d} {total:6d}   ({time.perf_counter() - t0:.0f} s)")
    for c, detail in bad:
        print(f"NOT CLEAN  [{c.group}] {c.name}: {detail}")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
