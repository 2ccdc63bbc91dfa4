"""Mutation testing by hand-rolled AST mutants: does the test suite notice when the code
is wrong? Not part of the test suite.

    MPLBACKEND=Agg python tools/mutation.py [--per-package N] [--seed S] [--only PKG]
                                            [--keys FILE] [--out FILE] [--resume]
                                            [--equivalent FILE] [--rerun-survivors]
    python tools/mutation.py --table docs/measurements/mutation.md --results A.json B.json

For each package (plant, sim, control, fcmac, metrics, reference, experiments/judging,
campaigns, tune, the output rules of ``_io``, realtime)
it lists every mutation point of its modules, samples ``N`` of them (uniformly, seeded,
the same sample for the same code and seed), and for each mutant: copies ``src`` to a temporary
folder, writes the module with one change (``ast.unparse``), and runs the package's
tests (``TESTS`` below: the tests of that package, not the whole suite, to fit two
shared cores) against the copy, stopping at the first failure. A mutant is killed when
a test fails or the run times out (3x the clean run), survived when every test passes.
Before the mutants, the unchanged but re-written modules must pass (a sanity run).

Operators: arithmetic (+ - * / ** swapped), comparisons (< <= > >= == != swapped),
``and``/``or`` swapped, ``not`` removed, numeric constants changed (0 <-> 1, c -> c + 1
for integers, c -> 1.5 c for floats), unary minus removed.

Equivalent mutants (a change that cannot change behaviour) are not detected: survivors
are listed with their line so that each can be judged by reading it. ``--keys FILE``
re-runs exactly the mutants listed in a previous ``--out`` JSON (to score "after").

A score worth quoting needs a larger sample than the default, on a shared machine
niced and in parts (about 1 min per mutant of control, whose kernels recompile; seconds
for the others)::

    MPLBACKEND=Agg nice -n 10 python tools/mutation.py --per-package 25 --seed 1 \
        --out before.json                       # stop it any time, then add --resume
    MPLBACKEND=Agg nice -n 10 python tools/mutation.py --keys before.json --out after.json

Long runs: ``--out`` is rewritten after every mutant, and ``--resume`` skips the mutants
already recorded in it (same module, line text and change), so a run can be stopped and
continued, or split by ``--only``. ``--equivalent FILE`` (default
``tools/mutation_equivalent.json``, a list of ``{"module", "code", "change", "class",
"reason"}``) names survivors judged by reading, each printed with its reason:

- ``equivalent``: the change cannot change what the code does (or only below any
  tolerance the code states);
- ``data``: a number that is a crane's parameter or a stated default (a preset's
  friction, a travel limit), not logic: any valid value is another crane, and only a
  snapshot of the number could notice the change.

A survivor that a new test kills is run again with ``--resume --rerun-survivors`` (the
same command otherwise); ``--table MD --results ...`` writes the table per package of
recorded runs (each row's sample and command are in its JSON) without running anything.
A sanity run that fails prints the end of the tests' report.

The score leaves both out: killed / (mutants - equivalent - data); ``raw`` counts the
data mutants as survivors: killed / (mutants - equivalent).
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"

#: package -> (modules, tests that judge them)
PACKAGES: dict[str, tuple[list[str], list[str]]] = {
    "plant": (["cranectl/plant/model.py", "cranectl/plant/_params.py",
               "cranectl/plant/_convert.py"], ["tests/plant"]),
    "sim": (["cranectl/sim/loop.py", "cranectl/sim/checks.py", "cranectl/sim/result.py"],
            ["tests/sim/test_loop.py", "tests/sim/test_checks.py",
             "tests/sim/test_result_files.py"]),
    "control": (["cranectl/control/pid.py", "cranectl/control/antiswing.py",
                 "cranectl/control/pd_fcmac.py", "cranectl/control/_base.py",
                 "cranectl/control/_kernels.py"],
                ["tests/control"]),
    "fcmac": (["cranectl/fcmac/_fcmac.py", "cranectl/fcmac/_albus.py"], ["tests/fcmac"]),
    "metrics": (["cranectl/metrics.py"], ["tests/sim/test_metrics_rules.py",
                                         "tests/sim/test_loop.py", "tests/sim/test_metrics.py",
                                         "tests/campaigns/test_run_metrics.py"]),
    "reference": (["cranectl/reference.py"], ["tests/sim/test_reference_rules.py",
                                             "tests/sim/test_loop.py",
                                             "tests/sim/test_reference.py"]),
    "judging": (["cranectl/experiments/judging.py"], ["tests/experiments/test_judging_rules.py",
                                                     "tests/experiments/test_judging.py",
                                                     "tests/experiments/test_chapter_job.py",
                                                     "tests/experiments/test_lap_window.py"]),
    # the state-file and output surfaces: their own fast tests (the real-time loop's
    # end-to-end tests take minutes a run, too long for a sample of mutants)
    "campaigns": (["cranectl/campaigns/engine.py"], ["tests/campaigns/test_engine_rules.py",
                                                   "tests/campaigns/test_configs.py",
                                                   "tests/campaigns/test_state_files.py",
                                                   "tests/campaigns/test_engine.py"]),
    "tune": (["cranectl/tune/tuner.py"], ["tests/tune/test_tuner_rules.py",
                                          "tests/tune/test_checkpoint.py",
                                          "tests/tune/test_tuner.py"]),
    "io": (["cranectl/_io.py"], ["tests/cli/test_io_rules.py", "tests/cli/test_out_rule.py",
                                 "tests/cli/test_outputs.py"]),
    # the real-time loop, the rig, its server and client: the fast unit tests first (-x
    # stops at the first failure), the runs in real time after
    "realtime": (["cranectl/realtime/supervisor.py", "cranectl/realtime/wrappers.py",
                  "cranectl/realtime/state.py", "cranectl/realtime/rig.py",
                  "cranectl/realtime/server.py", "cranectl/realtime/client.py",
                  "cranectl/realtime/loop.py"],
                 ["tests/realtime/test_realtime_rules.py",
                  "tests/realtime/test_supervisor.py", "tests/realtime/test_rig.py",
                  "tests/realtime/test_rig_access.py", "tests/cli/test_small_refusals.py",
                  "tests/realtime/test_modbus.py", "tests/realtime/test_loop.py",
                  "tests/realtime/test_rig_faults.py", "tests/realtime/test_cli_run.py"]),
}

SWAP_BIN = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
            ast.Pow: ast.Mult, ast.FloorDiv: ast.Div, ast.Mod: ast.Mult}
SWAP_CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
            ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is,
            ast.In: ast.NotIn, ast.NotIn: ast.In}


def _docstring_nodes(tree) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def points(tree) -> list[tuple[int, str]]:
    """Every (node index in ast.walk order, operator) that can be mutated."""
    docs = _docstring_nodes(tree)
    out = []
    for i, node in enumerate(ast.walk(tree)):
        if isinstance(node, ast.BinOp) and type(node.op) in SWAP_BIN:
            out.append((i, "binop"))
        elif isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in SWAP_CMP:
            out.append((i, "compare"))
        elif isinstance(node, ast.BoolOp):
            out.append((i, "boolop"))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.Not, ast.USub)):
            out.append((i, "unary"))
        elif (isinstance(node, ast.Constant) and id(node) not in docs
              and type(node.value) in (int, float) and not isinstance(node.value, bool)):
            out.append((i, "const"))
    return out


def mutate(tree, index: int, kind: str):
    """A copy of ``tree`` with the node at ``index`` mutated; (tree, description)."""
    t = copy.deepcopy(tree)
    node = list(ast.walk(t))[index]
    line = getattr(node, "lineno", 0)
    if kind == "binop":
        new = SWAP_BIN[type(node.op)]
        desc = f"{type(node.op).__name__} -> {new.__name__}"
        node.op = new()
    elif kind == "compare":
        new = SWAP_CMP[type(node.ops[0])]
        desc = f"{type(node.ops[0]).__name__} -> {new.__name__}"
        node.ops = [new()]
    elif kind == "boolop":
        new = ast.Or if isinstance(node.op, ast.And) else ast.And
        desc = f"{type(node.op).__name__} -> {new.__name__}"
        node.op = new()
    elif kind == "unary":
        desc = f"{type(node.op).__name__} removed"
        for parent in ast.walk(t):
            for name, value in ast.iter_fields(parent):
                if value is node:
                    setattr(parent, name, node.operand)
                elif isinstance(value, list):
                    for j, v in enumerate(value):
                        if v is node:
                            value[j] = node.operand
    else:
        v = node.value
        if isinstance(v, int):
            nv = 1 if v == 0 else (0 if v == 1 else v + 1)
        else:
            nv = 1.0 if v == 0.0 else v * 1.5
        desc = f"{v!r} -> {nv!r}"
        node.value = nv
    ast.fix_missing_locations(t)
    return t, line, desc


def _relocate(m: dict) -> int:
    """The index of a recorded mutant in the module as it is now (the code may have
    moved since): the point of the same kind and change on a line with the same text."""
    import difflib

    src = (SRC / m["module"]).read_text()
    tree = ast.parse(src)
    lines = src.splitlines()
    same, near = [], []
    for i, kind in points(tree):
        if kind != m["kind"]:
            continue
        _, line, desc = mutate(tree, i, kind)
        if desc != m["change"] or not line:
            continue
        text = lines[line - 1].strip()
        col = getattr(list(ast.walk(tree))[i], "col_offset", None)
        if text == m["code"] and m.get("col") in (None, col):  # the column tells apart
            same.append(i)  # the same change at two places of one line
        else:  # the line was edited since: the same change on the most similar line
            near.append((difflib.SequenceMatcher(None, text, m["code"]).ratio(), i, text))
    if same:  # "nth": which of several identical places on the line it was
        return m["index"] if m["index"] in same else same[min(m.get("nth", 0), len(same) - 1)]
    if near and max(near)[0] >= 0.8:
        r, i, text = max(near)
        print(f"  {m['package']:10s} MOVED    {m['module']}:{m['line']} {m['change']}: that line "
              f"was edited since; taking the same change on '{text[:60]}' ({r:.0%} alike)",
              flush=True)
        return i
    print(f"  {m['package']:10s} GONE     {m['module']}:{m['line']} {m['change']} (that code "
          f"has changed since)", flush=True)
    return -1


def run_tests(src_root: Path, tests: list[str], timeout: float,
              report: list | None = None) -> tuple[str, float]:
    """Run ``tests`` against ``src_root``: ("passed" | "failed" | "timeout" | "error ...",
    seconds). With ``report`` (a list), the end of pytest's output is appended to it."""
    tests = [t for t in tests if (ROOT / t).exists()]
    # a cold Numba cache for every run: a cached kernel that calls a function of another
    # module (the laws' dispatch, the compiled loop) is not recompiled when that function
    # changes, and would run the unmutated code
    cache = src_root.parent / "numba-cache"
    shutil.rmtree(cache, ignore_errors=True)
    env = dict(os.environ, PYTHONPATH=str(src_root), MPLBACKEND="Agg",
               NUMBA_CACHE_DIR=str(cache))
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "-o", f"pythonpath={src_root}", "-o", "addopts=", *tests]
    t0 = time.perf_counter()
    # a session of its own: on a timeout the whole group goes (servers, pools the tests
    # started would otherwise hold the pipes open and the machine's cores)
    p = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.communicate()
        return "timeout", time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if report is not None:
        report.append("\n".join(out.splitlines()[-40:]))
    if p.returncode == 0:
        return "passed", dt
    if p.returncode == 1:
        return "failed", dt
    return f"error {p.returncode}: {out[-300:]}", dt


def write_table(md: Path, files: list[Path], equivalent: dict) -> None:
    """The table per package of recorded mutants (``--out`` files), with the command that
    samples and runs each package, the equivalent and data mutants with their reasons,
    and the survivors left, written to ``md``."""
    rows: dict[str, list[dict]] = {}
    where: dict[str, Path] = {}
    for f in files:
        for m in json.loads(f.read_text()):
            rows.setdefault(m["package"], []).append(m)
            where[m["package"]] = f
    head = ["package", "modules", "mutants", "killed", "survived", "equivalent", "data",
            "score", "runs [min]", "command"]
    out = ["# Mutation testing", "",
           "Written by `tools/mutation.py --table` from the recorded runs; do not edit by "
           "hand. Each package's modules are mutated one change at a time (operators, "
           "comparisons, constants; see the tool's docstring) and its own tests are run "
           "against the copy with `-x` and a timeout of three times the clean run; a mutant "
           "is killed when a test fails or the run times out. The score is killed / (mutants "
           "- equivalent - data); survivors judged by reading are listed below with the "
           "reason (`tools/mutation_equivalent.json`). \"runs\": the time of the mutants' "
           "test runs on the shared two-core machine, niced.", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    judged_rows, left = [], []
    for pkg in [p for p in PACKAGES if p in rows] + sorted(set(rows) - set(PACKAGES)):
        ms = rows[pkg]
        k = sum(m["killed"] for m in ms)
        cls = []
        for m in ms:
            if m["killed"]:
                continue
            j = equivalent.get((m["module"], m["code"], m["change"]))
            cls.append(j[0] if j else "survived")
            (judged_rows if j else left).append((pkg, m, j))
        e, d, sv = cls.count("equivalent"), cls.count("data"), cls.count("survived")
        n = len(ms)
        samples = {json.dumps(m["sample"], sort_keys=True) for m in ms if m.get("sample")}
        smp = json.loads(samples.pop()) if len(samples) == 1 else None
        rel = where[pkg].resolve()
        rel = rel.relative_to(ROOT) if ROOT in rel.parents else rel
        cmd = (f"`MPLBACKEND=Agg nice -n 10 python tools/mutation.py --only {pkg} "
               f"--per-package {smp['per_package']} --seed {smp['seed']} --out {rel}`"
               if smp else f"`python tools/mutation.py --keys {rel}`")
        mods = ", ".join(f"`{m.removeprefix('cranectl/')}`" for m in PACKAGES.get(pkg, ([],))[0])
        out.append(f"| {pkg} | {mods} | {n} | {k} | {sv} | {e} | {d} | "
                   f"{100 * k / max(n - e - d, 1):.0f} % | "
                   f"{sum(m.get('seconds', 0.0) for m in ms) / 60:.0f} | {cmd} |")
    out += ["", "Tests run per package: " + "; ".join(
        f"{pkg}: " + ", ".join(f"`{t}`" for t in PACKAGES[pkg][1])
        for pkg in PACKAGES if pkg in rows) + ".", "",
        "A survivor killed by a test added later is run again with `--resume "
        "--rerun-survivors` (same command); its row then records the new outcome.", ""]
    out += ["## Equivalent and data mutants", ""]
    if not judged_rows:
        out.append("None.")
    for pkg, m, j in judged_rows:
        out.append(f"- {pkg}, `{m['module']}:{m['line']}` `{m['change']}` in "
                   f"`{m['code'][:90]}`: {j[0]}, {j[1]}")
    out += ["", "## Survivors left", ""]
    if not left:
        out.append("None.")
    for pkg, m, _ in left:
        out.append(f"- {pkg}, `{m['module']}:{m['line']}` `{m['change']}` in `{m['code'][:90]}`")
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(out) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-package", type=int, default=12, help="mutants sampled per package")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default=None, help="packages, comma-separated (default: all)")
    ap.add_argument("--keys", default=None, help="re-run the mutants of a previous --out")
    ap.add_argument("--out", default=None, help="write the outcome of every mutant (JSON)")
    ap.add_argument("--resume", action="store_true",
                    help="skip the mutants already recorded in --out and keep them")
    ap.add_argument("--equivalent", default=str(ROOT / "tools" / "mutation_equivalent.json"),
                    help="survivors judged equivalent, with the reason (JSON list)")
    ap.add_argument("--rerun-survivors", action="store_true",
                    help="with --resume: run again the recorded mutants that survived (after "
                         "a test was added for them)")
    ap.add_argument("--table", default=None, metavar="MD",
                    help="run nothing: write the table per package of the --out files given "
                         "by --results to MD (Markdown)")
    ap.add_argument("--results", nargs="*", default=[], metavar="JSON",
                    help="the --out files --table reads")
    a = ap.parse_args(argv)
    if a.resume and not a.out:
        ap.error("--resume needs --out FILE")
    if a.rerun_survivors and not a.resume:
        ap.error("--rerun-survivors needs --resume")
    equivalent = {}
    if a.equivalent and Path(a.equivalent).exists():
        for e in json.loads(Path(a.equivalent).read_text()):
            equivalent[(e["module"], e["code"], e["change"])] = (e.get("class", "equivalent"),
                                                                e["reason"])
    if a.table:
        if not a.results:
            ap.error("--table needs --results FILE ...")
        write_table(Path(a.table), [Path(f) for f in a.results], equivalent)
        print(f"wrote {a.table}")
        return 0
    sample = {"per_package": a.per_package, "seed": a.seed} if not a.keys else None

    work = Path(tempfile.mkdtemp(prefix="cranectl-mut-"))
    src_root = work / "src"
    shutil.copytree(SRC, src_root, ignore=shutil.ignore_patterns("__pycache__"))
    plan: dict[str, list[tuple[str, int, str]]] = {}
    if a.keys:
        for m in json.loads(Path(a.keys).read_text()):
            if not a.only or m["package"] in a.only.split(","):
                i = _relocate(m)
                if i >= 0:
                    plan.setdefault(m["package"], []).append((m["module"], i, m["kind"]))
    else:
        only = set(a.only.split(",")) if a.only else set(PACKAGES)
        for pkg, (mods, _) in PACKAGES.items():
            if pkg not in only:
                continue
            rng = random.Random(f"{a.seed}-{pkg}")  # the same sample whatever else runs
            allp = []
            for mod in mods:
                tree = ast.parse((SRC / mod).read_text())
                allp += [(mod, i, k) for i, k in points(tree)]
            rng.shuffle(allp)
            plan[pkg] = sorted(allp[:a.per_package])
            print(f"{pkg}: {len(allp)} mutation points, sampling {len(plan[pkg])}", flush=True)

    results = []
    done = {}
    if a.resume and Path(a.out).exists():
        results = json.loads(Path(a.out).read_text())
        if a.rerun_survivors:
            again = [m for m in results if not m["killed"]
                     and (m["module"], m["code"], m["change"]) not in equivalent]
            print(f"running again {len(again)} recorded survivors", flush=True)
            results = [m for m in results if m not in again]
        # the column tells apart the same change at two places of one line
        done = {(m["module"], m["code"], m["change"], m["line"], m.get("col")): m
                for m in results}

    def key_of(mod, index, kind):
        tree = ast.parse((SRC / mod).read_text())
        _, line, desc = mutate(tree, index, kind)
        code = (SRC / mod).read_text().splitlines()[line - 1].strip() if line else ""
        return (mod, code, desc, line, getattr(list(ast.walk(tree))[index], "col_offset", None))

    summary = {}
    try:
        for pkg, muts in plan.items():
            mods, tests = PACKAGES[pkg]
            todo = [m for m in muts if key_of(*m) not in done]
            old = [done[key_of(*m)] for m in muts if key_of(*m) in done]
            for m in old:
                judged = equivalent.get((m["module"], m["code"], m["change"]))
                verdict = "killed  " if m["killed"] else (f"{judged[0]:8s}" if judged else "SURVIVED")
                print(f"  {pkg:10s} {verdict} {m['module']}:{m['line']} {m['change']:22s} "
                      f"(recorded)  {m['code'][:70]}", flush=True)
            if not todo:
                summary[pkg] = old
                continue
            for mod in mods:  # the sanity run: re-written, unchanged modules pass
                (src_root / mod).write_text(ast.unparse(ast.parse((SRC / mod).read_text())))
            why: list[str] = []
            status, base = run_tests(src_root, tests, 1800, report=why)
            if status != "passed":
                print(f"{pkg}: the unchanged modules do not pass ({status}); skipped. "
                      f"The end of the tests' report:\n{''.join(why)}", flush=True)
                continue
            timeout = max(60.0, 3 * base)
            for mod, index, kind in todo:
                tree = ast.parse((SRC / mod).read_text())
                mtree, line, desc = mutate(tree, index, kind)
                orig = (src_root / mod).read_text()
                (src_root / mod).write_text(ast.unparse(mtree))
                try:
                    status, dt = run_tests(src_root, tests, timeout)
                finally:
                    (src_root / mod).write_text(orig)
                dead = status != "passed"
                src_line = (SRC / mod).read_text().splitlines()[line - 1].strip() if line else ""
                col = getattr(list(ast.walk(tree))[index], "col_offset", None)
                results.append({"package": pkg, "module": mod, "index": index, "kind": kind,
                                "line": line, "col": col, "change": desc, "status": status,
                                "killed": dead, "code": src_line, "seconds": round(dt, 1),
                                **({"sample": sample} if sample else {})})
                judged = equivalent.get((mod, src_line, desc)) if not dead else None
                verdict = "killed  " if dead else (f"{judged[0]:8s}" if judged else "SURVIVED")
                print(f"  {pkg:10s} {verdict} {mod}:{line} {desc:22s}"
                      f" ({status}, {dt:.0f} s)  {src_line[:70]}", flush=True)
                if judged:
                    print(f"             {judged[0]}: {judged[1]}", flush=True)
                if a.out:
                    Path(a.out).write_text(json.dumps(results, indent=1))
            summary[pkg] = old + results[len(results) - len(todo):]
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if a.out:
            Path(a.out).write_text(json.dumps(results, indent=1))
    print(f"\n{'package':12s} {'killed':>7s} {'mutants':>8s} {'equiv.':>7s} {'data':>5s} "
          f"{'score':>7s} {'raw':>6s}")
    for pkg, rows in summary.items():
        k = sum(m["killed"] for m in rows)
        cls = [equivalent.get((m["module"], m["code"], m["change"]), ("",))[0]
               for m in rows if not m["killed"]]
        e, d = cls.count("equivalent"), cls.count("data")
        n = len(rows)
        print(f"{pkg:12s} {k:7d} {n:8d} {e:7d} {d:5d} {100 * k / max(n - e - d, 1):6.0f}% "
              f"{100 * k / max(n - e, 1):5.0f}%")
    for pkg, rows in summary.items():
        for m in rows:
            if not m["killed"] and (m["module"], m["code"], m["change"]) not in equivalent:
                print(f"  survivor {pkg:10s} {m['module']}:{m['line']} {m['change']}  "
                      f"{m['code'][:70]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
