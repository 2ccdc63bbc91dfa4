"""Collection of the source tree's doctests: the modules of an optional extra that is not
installed are left out (their tests skip themselves); the processes the tests start
import the source tree under test; how pytest-xdist spreads the tests, over how many
processes; and the garbage collector's settings in each test process."""

import gc
import importlib.util
import os

import pytest

collect_ignore = []
if importlib.util.find_spec("gymnasium") is None:
    collect_ignore.append("src/cranectl/interop/gym_env.py")


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one process more than the cores this process may run on. The real-time
    and rig tests spend much of their time waiting on the clock (a run of seconds is seconds
    long), and the extra process keeps the cores busy meanwhile: on 2 cores the suite took
    about 190 s with 3 processes against 225-240 s with 2, from an empty Numba cache. xdist's
    ``PYTEST_XDIST_AUTO_NUM_WORKERS`` still sets the number."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # xdist's own reading of it
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return cores + 1


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    """With ``-n`` (and no other ``--dist``): tests spread one by one as in ``--dist
    load``, except that those of one ``xdist_group`` run in one process (the files that
    share the chapter's quick job: tests/conftest.py)."""
    if config.getoption("dist") != "load":
        return None
    from xdist.scheduler import LoadGroupScheduling

    return LoadGroupScheduling(config, log)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    # the workers name each test's group for the scheduler above
    if node.config.getoption("dist") == "load":
        node.workerinput["xdist_groups"] = True


def pytest_configure(config):
    # The tests import the source tree pytest's ``pythonpath`` names (``src``, or the
    # mutated copy tools/mutation.py gives with ``-o pythonpath=``); a process a test
    # starts would import an installed copy instead, which may be another version, and
    # whose Numba cache is another (in CI, empty: it compiled every kernel again).
    tree = [str(p) for p in config.getini("pythonpath")]
    old = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if tree and old[:len(tree)] != tree:
        os.environ["PYTHONPATH"] = os.pathsep.join(tree + old)
    if getattr(config, "workerinput", {}).get("xdist_groups"):
        config.option.loadgroup = True
    # A test process holds some 300 000 objects once it has collected (NumPy, Numba, SciPy,
    # Matplotlib, the tests), and a full collection of the garbage collector scans them
    # all: about 0.35 s. With the default thresholds (a full collection after every tenth
    # of the middle generation) each process made about 40, and the collector took about
    # a seventh of the suite's CPU time. After every hundredth, cycles are still
    # collected; the full collections are three times fewer.
    young, middle, _ = gc.get_threshold()
    gc.set_threshold(young, middle, 100)


def pytest_collection_finish(session):
    # What is alive after collection (the modules and the collected tests) lives to the
    # end: no later collection scans it again (gc.freeze). The real-time loop collects
    # before each run, and then scans what the tests made since, not everything.
    gc.collect()
    gc.freeze()


def pytest_unconfigure(config):
    gc.unfreeze()  # a session run in a process that goes on (pytest.main) leaves nothing pinned
