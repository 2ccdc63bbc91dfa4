"""Collection of the source tree's doctests: the modules of an optional extra that is not
installed are left out (their tests skip themselves); and how pytest-xdist spreads the
tests."""

import importlib.util

import pytest

collect_ignore = []
if importlib.util.find_spec("gymnasium") is None:
    collect_ignore.append("src/cranectl/interop/gym_env.py")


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
    if getattr(config, "workerinput", {}).get("xdist_groups"):
        config.option.loadgroup = True
