"""One execution of the notebooks for both nbval and the book: a pytest plugin and a cache guard.

nbval executes every notebook to test it; the book build (MyST-NB, ``execute_notebooks: cache``)
would execute them all again. With ``-p nbval_cache --nbval-fill-cache=DIR`` this plugin keeps
the outputs nbval received for each cell and, for every notebook whose code cells all ran and
passed, writes the executed notebook into the jupyter-cache at ``DIR``: the book build then
finds it there and does not execute it again. A notebook with a failing, skipped or unrun cell
is not written, so the book executes it itself (and fails where nbval failed).

jupyter-cache keys a notebook by its code cells only, not by the library the code calls. So
the cache carries a stamp, the SHA-256 of the library's sources, ``environment.txt`` and
``pyproject.toml``; :func:`guard` empties a cache whose stamp differs from the sources of the
checkout, before nbval fills it and before the book reads it (``python tests/nbval_cache.py
guard DIR``, which the Makefile runs). A claim whose value moves therefore fails both ``make test``
(its cell raises under nbval) and ``make book`` (the stale outputs are gone; the notebook is
executed and the cell raises again).

Each notebook nbval executes is appended to ``DIR/executions.log``; ``python
tests/nbval_cache.py summary DIR BUILD_LOG...`` adds the executions the book builds logged and
prints how many times each notebook was executed (``.ci/run`` does, at its end).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAMP_NAME = "thesislib-sources.sha256"
LOG_NAME = "executions.log"


def sources_digest(root: Path = ROOT) -> str:
    """SHA-256 of what the notebooks' outputs depend on besides their own code.

    Parameters
    ----------
    root : pathlib.Path
        The repository's root.

    Returns
    -------
    str
        Hex digest over the library's Python sources, ``environment.txt`` and
        ``pyproject.toml``, each with its path relative to ``root``.
    """
    files = sorted((root / "src" / "thesislib").rglob("*.py"))
    files += [root / "environment.txt", root / "pyproject.toml"]
    digest = hashlib.sha256()
    for path in files:
        if path.is_file():
            digest.update(str(path.relative_to(root)).encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()


@contextlib.contextmanager
def _locked(cache_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on the cache (nbval's workers write into it at once)."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    with open(cache_dir.parent / (cache_dir.name + ".lock"), "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _guard_unlocked(cache_dir: Path, root: Path) -> bool:
    stamp = cache_dir / STAMP_NAME
    current = sources_digest(root)
    if stamp.is_file() and stamp.read_text().strip() == current:
        return False
    emptied = any(entry.name != STAMP_NAME for entry in cache_dir.iterdir())
    for entry in cache_dir.iterdir():
        if entry.is_dir():
            shutil.rmtree(entry)
        else:
            entry.unlink()
    stamp.write_text(current + "\n")
    return emptied


def guard(cache_dir: str | os.PathLike, root: Path = ROOT) -> bool:
    """Empty the execution cache if it was filled from other library sources than ``root``'s.

    Parameters
    ----------
    cache_dir : str or os.PathLike
        The jupyter-cache directory (``execute.cache`` in ``_config.yml``).
    root : pathlib.Path
        The repository whose sources the cache must match.

    Returns
    -------
    bool
        Whether cached notebooks were removed. The stamp of ``root``'s sources is written
        in either case.
    """
    cache_dir = Path(cache_dir)
    with _locked(cache_dir):
        return _guard_unlocked(cache_dir, root)


def log_execution(cache_dir: str | os.PathLike, who: str, notebook: str) -> None:
    """Append one execution of ``notebook`` by ``who`` to the cache's execution log."""
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    with open(cache_dir / LOG_NAME, "a") as log:
        log.write(f"{who}\t{notebook}\n")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--nbval-fill-cache", metavar="DIR", default=None,
        help="write every notebook nbval executed without failure into the jupyter-cache DIR "
             "(the book's execution cache), so that the book build does not execute it again")


class _Notebook:
    """What nbval did with one notebook: its node (cells get their outputs) and the counts."""

    def __init__(self, node) -> None:
        self.node = node
        self.code_cells = sum(cell.cell_type == "code" for cell in node.nb.cells)
        self.passed = 0
        self.incomplete = False
        self.started = time.perf_counter()
        self.seconds = 0.0


_NOTEBOOKS: dict[str, _Notebook] = {}


def _is_nbval_cell(item: pytest.Item) -> bool:
    return type(item).__name__ == "IPyNbCell" and hasattr(item, "cell")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call):
    outcome = yield
    if item.config.getoption("nbval_fill_cache") is None or not _is_nbval_cell(item):
        return
    report = outcome.get_result()
    key = str(item.parent.fspath)
    record = _NOTEBOOKS.setdefault(key, _Notebook(item.parent))
    if report.when == "call":
        if report.passed:
            record.passed += 1
            item.cell.outputs = list(item.test_outputs or [])
            item.cell.execution_count = record.passed
            for output in item.cell.outputs:
                if output.get("output_type") == "execute_result":
                    output["execution_count"] = record.passed
            record.seconds = time.perf_counter() - record.started
        else:
            record.incomplete = True
    elif report.skipped or report.failed:
        record.incomplete = True


def _write(cache_dir: Path, record: _Notebook) -> None:
    from jupyter_cache import get_cache
    from jupyter_cache.base import CacheBundleIn

    path = str(record.node.fspath)
    cache = get_cache(str(cache_dir))
    cache.cache_notebook_bundle(
        CacheBundleIn(record.node.nb, path, data={"execution_seconds": record.seconds}),
        check_validity=False, overwrite=True)


def pytest_sessionfinish(session: pytest.Session) -> None:
    option = session.config.getoption("nbval_fill_cache")
    if option is None or not _NOTEBOOKS:
        return
    cache_dir = Path(option)
    with _locked(cache_dir):
        _guard_unlocked(cache_dir, ROOT)
        for record in _NOTEBOOKS.values():
            name = os.path.relpath(str(record.node.fspath), ROOT)
            log_execution(cache_dir, "nbval", name)
            if record.incomplete or record.passed != record.code_cells:
                continue
            _write(cache_dir, record)
    _NOTEBOOKS.clear()


def execution_summary(cache_dir: str | os.PathLike, build_logs: list[str]) -> dict[str, dict[str, int]]:
    """How many times each notebook was executed, by nbval and by the book builds.

    Parameters
    ----------
    cache_dir : str or os.PathLike
        The cache whose ``executions.log`` the plugin wrote.
    build_logs : list of str
        Logs of ``jupyter-book build`` runs; MyST-NB writes one "Executing notebook" line for
        each notebook it executes (and "Using cached notebook" for one it reads). A log that
        does not exist is a build that did not run, and counts nothing.

    Returns
    -------
    dict
        ``{notebook: {"nbval": n, "book": m}}``, notebooks relative to the repository.
    """
    counts: dict[str, dict[str, int]] = {}
    log = Path(cache_dir) / LOG_NAME
    if log.is_file():
        for line in log.read_text().splitlines():
            who, _, notebook = line.partition("\t")
            counts.setdefault(notebook, {"nbval": 0, "book": 0})[who] += 1
    for build_log in build_logs:
        if not Path(build_log).is_file():     # a build that did not run
            continue
        for line in Path(build_log).read_text(errors="replace").splitlines():
            if "Executing notebook" not in line or ".ipynb" not in line:
                continue
            path = line[:line.index(".ipynb") + len(".ipynb")].split()[-1]
            notebook = os.path.relpath(os.path.abspath(path), ROOT)
            counts.setdefault(notebook, {"nbval": 0, "book": 0})["book"] += 1
    return dict(sorted(counts.items()))


def execution_seconds(cache_dir: str | os.PathLike) -> dict[str, float]:
    """Each cached notebook's execution time (s), as nbval or the book build recorded it.

    Parameters
    ----------
    cache_dir : str or os.PathLike
        The jupyter-cache directory.

    Returns
    -------
    dict
        ``{notebook: seconds}``, notebooks relative to the repository; empty without a cache.
    """
    if not (Path(cache_dir) / "global.db").is_file():
        return {}
    from jupyter_cache import get_cache

    seconds = {}
    for record in get_cache(str(cache_dir)).list_cache_records():
        value = (record.data or {}).get("execution_seconds")
        if value is not None:
            seconds[os.path.relpath(os.path.abspath(record.uri), ROOT)] = float(value)
    return seconds


def _main(argv: list[str]) -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    guarding = commands.add_parser("guard", help="empty the cache if the library changed")
    guarding.add_argument("cache_dir")
    summary = commands.add_parser("summary", help="how many times each notebook was executed")
    summary.add_argument("cache_dir")
    summary.add_argument("build_logs", nargs="*")
    arguments = parser.parse_args(argv)
    if arguments.command == "guard":
        if guard(arguments.cache_dir):
            print(f"{arguments.cache_dir}: emptied, its notebooks were executed with other "
                  "library sources")
        return
    seconds = execution_seconds(arguments.cache_dir)
    print("Executions of each notebook (nbval, book) and its execution time in the cache:")
    counts = execution_summary(arguments.cache_dir, arguments.build_logs)
    for notebook in sorted(set(counts) | set(seconds)):
        count = counts.get(notebook, {"nbval": 0, "book": 0})
        took = f", {seconds[notebook]:.0f} s" if notebook in seconds else ""
        print(f"  {notebook}: nbval {count['nbval']}, book {count['book']}, "
              f"total {count['nbval'] + count['book']}{took}")
    chapters = {name: value for name, value in seconds.items() if "/ch" in name}
    if chapters:
        slowest = max(chapters, key=chapters.__getitem__)
        print(f"  slowest chapter: {slowest}, {chapters[slowest]:.0f} s (goal: at most 90 s, "
              "measured on an idle machine; CI runs two notebooks at once)")


if __name__ == "__main__":
    _main(sys.argv[1:])
