"""The one execution of the notebooks (tests/nbval_cache.py): nbval fills the book's cache.

A small book of one notebook, tested by nbval with the plugin, then built by Jupyter Book: the
build must read the notebook from the cache (and render its glued value) instead of executing
it; a notebook with a failing cell must not reach the cache; a cache filled from other library
sources must be emptied by the guard.
"""

import os
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from jupyter_cache import get_cache

sys.path.insert(0, str(Path(__file__).parent))
import nbval_cache  # noqa: E402

BIN = Path(sys.executable).parent


def _book(tmp_path: Path, cells: list[str]) -> Path:
    (tmp_path / "_config.yml").write_text(
        "title: t\nexecute:\n  execute_notebooks: cache\n  cache: _build/.jupyter_cache\n")
    (tmp_path / "_toc.yml").write_text("format: jb-book\nroot: nb\n")
    notebook = nbformat.v4.new_notebook()
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                       "language": "python"}
    notebook.cells = [nbformat.v4.new_markdown_cell("# T\n\nThe answer is {glue:}`answer`.")]
    notebook.cells += [nbformat.v4.new_code_cell(source) for source in cells]
    nbformat.write(notebook, tmp_path / "nb.ipynb")
    return tmp_path / "nb.ipynb"


def _nbval(tmp_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "nbval_cache",
         "--nbval-fill-cache=_build/.jupyter_cache", "--nbval-lax", "nb.ipynb"],
        cwd=tmp_path, capture_output=True, text=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parent)})


GOOD = ["from myst_nb import glue\nanswer = 6 * 7\nglue('answer', answer, display=False)",
        "print('the cell ran')"]


def test_nbval_fills_the_cache_the_book_reads(tmp_path):
    path = _book(tmp_path, GOOD)
    tested = _nbval(tmp_path)
    assert tested.returncode == 0, tested.stdout + tested.stderr
    cache = get_cache(str(tmp_path / "_build" / ".jupyter_cache"))
    record = cache.match_cache_notebook(nbformat.read(path, as_version=4))
    _, executed = cache.merge_match_into_notebook(nbformat.read(path, as_version=4))
    streams = [output.get("text", "") for cell in executed.cells if cell.cell_type == "code"
               for output in cell.outputs]
    assert "the cell ran\n" in streams
    assert record.data["execution_seconds"] > 0
    built = subprocess.run([str(BIN / "jupyter-book"), "build", "."], cwd=tmp_path,
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    assert "Using cached notebook" in built.stdout
    assert "Executing notebook" not in built.stdout
    assert 'answer is <span class="output text_plain">42' in (
        tmp_path / "_build" / "html" / "nb.html").read_text()
    log = tmp_path / "book.log"
    log.write_text(built.stdout)
    counts = nbval_cache.execution_summary(tmp_path / "_build" / ".jupyter_cache", [str(log)])
    assert [count for count in counts.values()] == [{"nbval": 1, "book": 0}]
    seconds = nbval_cache.execution_seconds(tmp_path / "_build" / ".jupyter_cache")
    assert list(seconds) == list(counts) and list(seconds.values())[0] > 0


def test_a_failing_notebook_is_not_cached(tmp_path):
    path = _book(tmp_path, GOOD + ["raise RuntimeError('a claim moved')"])
    tested = _nbval(tmp_path)
    assert tested.returncode != 0
    cache = get_cache(str(tmp_path / "_build" / ".jupyter_cache"))
    with pytest.raises(KeyError):
        cache.match_cache_notebook(nbformat.read(path, as_version=4))


def test_guard_empties_a_cache_from_other_sources(tmp_path):
    cache_dir = tmp_path / "cache"
    assert nbval_cache.guard(cache_dir) is False           # new: nothing to remove
    (cache_dir / "global.db").write_text("a cached notebook")
    assert nbval_cache.guard(cache_dir) is False           # same sources: kept
    assert (cache_dir / "global.db").exists()
    (cache_dir / nbval_cache.STAMP_NAME).write_text("0" * 64 + "\n")
    assert nbval_cache.guard(cache_dir) is True            # other sources: emptied
    assert not (cache_dir / "global.db").exists()
    assert (cache_dir / nbval_cache.STAMP_NAME).read_text().strip() == (
        nbval_cache.sources_digest())


def test_the_digest_follows_the_library_sources(tmp_path):
    root = tmp_path / "repo"
    (root / "src" / "thesislib").mkdir(parents=True)
    (root / "src" / "thesislib" / "a.py").write_text("x = 1\n")
    (root / "environment.txt").write_text("numpy==2\n")
    before = nbval_cache.sources_digest(root)
    (root / "src" / "thesislib" / "a.py").write_text("x = 2\n")
    assert nbval_cache.sources_digest(root) != before


def test_no_cache_has_no_execution_times(tmp_path):
    assert nbval_cache.execution_seconds(tmp_path / "absent") == {}
