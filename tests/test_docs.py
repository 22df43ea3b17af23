"""The architecture page and the README point at files, tables and tests that exist: the map cannot drift from the code."""

import importlib
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", REPO / "docs" / "architecture.md"]
FOLDERS = {"rig/": "isu_bench.rig", "identify/": "isu_bench.identify", "reports/": "isu_bench.reports",
           "isu_bench/": "isu_bench"}


TOP = ("rig/", "identify/", "reports/", "isu_bench/", "docs/", "tests/", "benchmarks/", "datasets/")


def _paths(text: str) -> set[str]:
    """Repository paths quoted in backticks (under one of the repository's folders; not a placeholder like NAME)."""
    quoted = re.findall(r"`([^`\s]+)`", text)
    return {q for q in quoted if q.startswith(TOP) and "NAME" not in q and re.fullmatch(r"[\w./-]+", q)}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_path_a_page_names_exists(page):
    missing = sorted(p for p in _paths(page.read_text()) if not (REPO / p).exists())
    assert not missing, f"{page.name} names paths that do not exist: {missing}"


def test_the_architecture_page_is_linked_from_the_readme():
    assert "docs/architecture.md" in (REPO / "README.md").read_text()


def _module_of(path: str) -> str:
    for folder, package in FOLDERS.items():
        if path.startswith(folder):
            return package + "." + path[len(folder):].removesuffix(".py").replace("/", ".")
    raise AssertionError(path)


@pytest.mark.parametrize("table, path", [("PROGRAMS", "rig/programs/registry.py"),
                                         ("MODULES", "identify/models/registry.py"),
                                         ("FORMATS", "rig/runfiles/formats.py"),
                                         ("SAMPLE_COLUMNS", "rig/can/codec.py"),
                                         ("SETUP_FIELDS", "rig/can/codec.py")])
def test_each_registry_table_the_pages_name_is_where_they_say(table, path):
    """The README's table and the architecture page send a new entry to these tables: each is a dict there."""
    for page in PAGES:
        assert f"`{table}`" in page.read_text() and f"`{path}`" in page.read_text(), (page.name, table)
    assert isinstance(getattr(importlib.import_module(_module_of(path)), table), dict)


@pytest.mark.parametrize("page", [*PAGES, *sorted((REPO / "docs").glob("*.md"))], ids=lambda p: p.name)
def test_docs_cite_no_machine_paths_or_working_notes(page):
    text = page.read_text()
    for pattern in (r"\.\./shared", r"/work/", r"/home/\w", r"/tmp/", r"\bissue #?\d+"):
        assert not re.search(pattern, text, flags=re.I), (page.name, pattern)
