"""The package says who made it, under which licence, how to cite it, and its version
from one place; the extras reference each other instead of copying their lists."""

import re
import tomllib
from pathlib import Path

import cranectl

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PROJECT = PYPROJECT["project"]


def test_version_comes_from_one_place():
    assert "version" not in PROJECT and "version" in PROJECT["dynamic"]
    attr = PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "cranectl.__version__"
    assert re.fullmatch(r"\d+\.\d+\.\d+", cranectl.__version__)


def test_dev_extra_names_the_other_extras_instead_of_copying_them():
    extras = PROJECT["optional-dependencies"]
    refs = [r for r in extras["dev"] if r.startswith("cranectl[")]
    assert len(refs) == 1
    named = set(refs[0][len("cranectl["):-1].split(","))
    # everything the tests use; rl (torch) only for examples/learn_rl.py, whose tests skip
    assert named == set(extras) - {"dev", "docs", "rl"}
    copied = {r for name in named for r in extras[name]} & set(extras["dev"])
    assert not copied, copied


def test_docs_extra_holds_what_builds_the_site():
    docs = " ".join(PROJECT["optional-dependencies"]["docs"])
    for pkg in ("mkdocs", "mkdocs-material", "mkdocstrings[python]"):
        assert pkg in docs


def test_licence_names_its_holder_and_matches_the_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert re.search(r"Copyright \(c\) \d{4} The cranectl developers", text)
    # an SPDX expression, the licence file named (PEP 639), no classifier to contradict it
    assert PROJECT["license"] == "MIT" and PROJECT["license-files"] == ["LICENSE"]
    assert not [c for c in PROJECT["classifiers"] if c.startswith("License ::")]
    assert PROJECT["authors"] == [{"name": "The cranectl developers"}]


def test_citation_file_cites_this_version_and_the_chapter():
    text = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^cff-version: 1\.2\.0$", text, re.M)
    assert re.search(rf"^version: {re.escape(cranectl.__version__)}$", text, re.M)
    assert re.search(r"^  - type: book-section$", text, re.M)
    title = " ".join(text.split("Stable Adaptive Compensation", 1)[1].split("\n")[:2]).split()
    assert "Overhead" in title and "Cranes" in title
    assert "doi:" not in text.lower()  # the chapter's text states none: none is invented


def test_changelog_has_an_entry_for_this_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    assert f"## {cranectl.__version__} (" in text
