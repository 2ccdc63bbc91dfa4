"""The package's parts and their order, read from the source: every import (those inside
functions too) goes down the order, or stays inside its part, and no modules import
each other in a ring. The breaks and rings still there are listed: the test fails on a
new one, and on one that is gone but still listed."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

# the tests read one parse of the source (a few seconds): in one process, it is read once
pytestmark = pytest.mark.xdist_group("layers")

SRC = Path(__file__).resolve().parents[1] / "src" / "cranectl"

#: (part, rank, module prefixes): a module imports only from lower ranks or its own part.
#: Face -> jobs -> Batch -> Report -> Catalogue -> Sim -> Control -> FCMAC / Reference /
#: Plant -> Base (parts of one rank do not import each other).
PARTS = (
    ("Face", 9, ("cranectl.cli", "cranectl._cli", "cranectl.__main__", "cranectl.campaigns.cli",
                 "cranectl.tune.cli")),
    ("jobs", 8, ("cranectl.jobs", "cranectl.experiments", "cranectl.campaigns", "cranectl.tune",
                 "cranectl.realtime", "cranectl.margins", "cranectl.interop")),
    ("Batch", 7, ("cranectl.sim.batch",)),
    ("Report", 6, ("cranectl.report",)),
    ("Catalogue", 5, ("cranectl.control.config", "cranectl.control.registry", "cranectl.control.fit",
                      "cranectl.control.builder",
                      "cranectl.campaigns.baselines")),
    ("Sim", 4, ("cranectl.sim",)),
    ("Control", 3, ("cranectl.control",)),
    ("FCMAC", 2, ("cranectl.fcmac",)),
    ("Reference", 2, ("cranectl.reference",)),
    ("Plant", 2, ("cranectl.plant",)),
    ("Base", 1, ("cranectl._layout", "cranectl._compile", "cranectl._io", "cranectl._state",
                 "cranectl._pool",
                 "cranectl.metrics", "cranectl")),
)

#: Imports against the order, still to remove: (importer, imported).
KNOWN_BREAKS: set[tuple[str, str]] = set()
#: Rings of modules importing each other, still to remove (each as a sorted tuple).
KNOWN_CYCLES: set[tuple[str, ...]] = set()


def _module(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _exists(name: str) -> bool:
    p = SRC.parent / name.replace(".", "/")
    return p.with_suffix(".py").exists() or (p / "__init__.py").exists()


def imports() -> dict[str, set[str]]:
    """module -> the package's modules it imports, at the top or inside functions (a new
    graph each call: the source is parsed once)."""
    return {mod: set(deps) for mod, deps in _parsed_imports().items()}


@functools.lru_cache(maxsize=1)
def _parsed_imports() -> dict[str, frozenset[str]]:
    out = {}
    for path in SRC.rglob("*.py"):
        mod = _module(path)
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        out[mod] = frozenset(source_imports(path.read_text(), mod, pkg))
    return out


def source_imports(text: str, mod: str, pkg: str) -> set[str]:
    """The package's modules the source ``text`` of module ``mod`` (in package ``pkg``)
    imports, anywhere in it: at the top, inside functions, under ``if``."""
    found = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            if src.split(".")[0] != "cranectl":
                continue
            for a in node.names:  # `from . import x`: x is a module when it is one
                found.add(f"{src}.{a.name}" if _exists(f"{src}.{a.name}") else src)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "cranectl")
    found.discard(mod)
    return found


def part_of(mod: str) -> tuple[str, int]:
    best = None
    for name, rank, prefixes in PARTS:
        for p in prefixes:
            if (mod == p or mod.startswith(p + ".")) and (best is None or len(p) > best[2]):
                best = (name, rank, len(p))
    assert best is not None, f"{mod} belongs to no part"
    return best[0], best[1]


def breaks(graph) -> set[tuple[str, str]]:
    out = set()
    for a, targets in graph.items():
        pa, ra = part_of(a)
        for b in targets:
            pb, rb = part_of(b)
            if pa != pb and rb >= ra:
                out.add((a, b))
    return out


def cycles(graph) -> set[tuple[str, ...]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), set()
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.add(tuple(sorted(comp)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _graph_without_packages(graph):
    """The graph with a package's ``__init__`` (which imports its own modules to offer
    them) not counted as an importer of its own part: ``from . import x`` in a module of
    the package would otherwise close a ring with it."""
    return {a: {b for b in t if not (a == b.rpartition(".")[0] and _is_package(a))}
            for a, t in graph.items()}


def _is_package(mod: str) -> bool:
    return (SRC.parent / mod.replace(".", "/") / "__init__.py").exists()


def test_the_reader_sees_lazy_imports():
    g = imports()
    # inside a function of sim/result.py, and inside one of control/registry.py
    assert "cranectl.sim.plot" in g["cranectl.sim.result"]
    assert "cranectl.campaigns.baselines" in g["cranectl.control.registry"]
    # the breaks that were there, written lazily, are caught
    lazy = {
        "cranectl.sim.result": "def plot(self):\n    from ..report.figures import plot_run\n",
        "cranectl.report.chapter_report": "def write():\n    if True:\n"
                                          "        from ..sim.batch import map_forked\n",
        "cranectl.control.ensemble": "def f():\n    import cranectl.control.config\n",
    }
    for mod, text in lazy.items():
        graph = {mod: source_imports(text, mod, mod.rpartition(".")[0])}
        assert len(breaks(graph)) == 1, mod


def test_a_ring_of_lazy_imports_is_caught():
    ring = {"cranectl.campaigns.engine": "def f():\n    from .report import x\n",
            "cranectl.campaigns.report": "from .engine import y\n"}
    graph = {m: source_imports(t, m, "cranectl.campaigns") for m, t in ring.items()}
    assert cycles(graph) == {("cranectl.campaigns.engine", "cranectl.campaigns.report")}


def test_imports_go_down_the_order_of_the_parts():
    found = breaks(imports())
    assert found - KNOWN_BREAKS == set(), "new imports against the order"
    assert KNOWN_BREAKS - found == set(), "gone: drop them from KNOWN_BREAKS"


def test_no_new_rings_of_imports():
    found = cycles(_graph_without_packages(imports()))
    assert found - KNOWN_CYCLES == set(), "new rings of imports"
    assert KNOWN_CYCLES - found == set(), "gone: drop them from KNOWN_CYCLES"


def test_the_compiled_loop_and_the_compensators_import_no_catalogue():
    g = imports()
    assert not {m for m in g["cranectl.sim._fast"] if part_of(m)[0] == "Catalogue"}
    assert not {m for m in g["cranectl.fcmac._switching"] if part_of(m)[0] == "Control"}


def test_the_command_line_runs_no_job_itself():
    """cli.py parses and calls the jobs: it imports neither closed loop, nor the metrics
    a job reports, nor the rig client (the jobs in cranectl.jobs do)."""
    g = imports()
    for face in ("cranectl.cli", "cranectl._cli"):
        assert not g[face] & {"cranectl.sim", "cranectl.sim.loop", "cranectl.sim._fast",
                              "cranectl.realtime", "cranectl.realtime.loop",
                              "cranectl.realtime.client", "cranectl.metrics"}, face


def test_the_rig_client_takes_the_register_map_not_the_server():
    """The client and the server of the Modbus rig share the register map's module; the
    client does not import the server (its asyncio server, its simulated crane)."""
    g = imports()
    assert "cranectl.realtime.registers" in g["cranectl.realtime.client"]
    assert "cranectl.realtime.registers" in g["cranectl.realtime.server"]
    assert "cranectl.realtime.server" not in g["cranectl.realtime.client"]
