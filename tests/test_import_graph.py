"""The library's layering, read from its source (tests/import_graph.py draws it)."""

from __future__ import annotations

import import_graph as ig
import pytest


@pytest.fixture(scope="module")
def graph():
    return ig.without_package_reexports(ig.import_graph())


def _reusable(name: str) -> bool:
    return name != "thesislib" and name != "book" and not name.startswith("book.")


def test_no_import_cycle(graph):
    assert ig.find_cycle(graph) is None, f"import cycle: {' -> '.join(ig.find_cycle(graph))}"


def test_the_reusable_library_never_imports_the_books_tooling(graph):
    offenders = {name: sorted(t for t in targets if t == "book" or t.startswith("book."))
                 for name, targets in graph.items() if _reusable(name)}
    offenders = {name: targets for name, targets in offenders.items() if targets}
    assert not offenders, f"reusable modules import thesislib.book: {offenders}"


def test_the_generic_mpc_does_not_import_the_designs_built_on_it(graph):
    generic = [name for name in graph if name == "mpc" or name.startswith("mpc.")]
    designs = {"feedback", "ocp", "unicycle_mpc", "pathfollow", "formation", "stability"}
    offenders = {name: sorted(t for t in graph[name]
                              if t.split(".")[0] in designs) for name in generic}
    offenders = {name: targets for name, targets in offenders.items() if targets}
    assert not offenders, f"the generic MPC imports designs: {offenders}"


def test_the_graph_reader_finds_a_planted_cycle_and_a_planted_book_import(tmp_path):
    """The checks above can fail: a small package with a cycle and a reusable module that
    imports the book's tooling is read as such."""
    root = tmp_path / "thesislib"
    (root / "book").mkdir(parents=True)
    (root / "__init__.py").write_text("from . import a\n")
    (root / "a.py").write_text("from .b import thing\n")
    (root / "b.py").write_text("from . import a\nfrom .book.report import Ledger\n")
    (root / "book" / "__init__.py").write_text("")
    (root / "book" / "report.py").write_text("import numpy\n")
    planted = ig.without_package_reexports(ig.import_graph(root))
    assert planted["a"] == {"b"} and planted["b"] == {"a", "book.report"}
    assert set(ig.find_cycle(planted)) == {"a", "b"}


def test_the_drawing_is_written(tmp_path, graph):
    pytest.importorskip("matplotlib")
    target = tmp_path / "graph.svg"
    ig.draw(graph, target)
    assert target.stat().st_size > 1000
    text = target.read_text()
    assert "book.report" in text and "obstacles" in text
