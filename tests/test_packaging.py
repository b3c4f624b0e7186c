"""The project as others install and cite it: the declared dependencies cover every import of
the library and of the notebooks, the licence text is the one pyproject.toml names, and
CITATION.cff is Citation File Format 1.2.0 with the thesis among its references.

The install itself (a wheel in an empty virtual environment) is tests/install_check.sh, run by
`make install-check` and `.ci/run`: it needs the package registry, which unit tests do not."""

from __future__ import annotations

import ast
import functools
import importlib.metadata
import json
import pathlib
import re
import sys
import tomllib

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
# Imports whose distribution is not the one of their top-level name.
SUBMODULE_DISTRIBUTIONS = {"dask.distributed": "distributed"}


def _canonical(requirement: str) -> str:
    name = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert name, f"not a requirement: {requirement!r}"
    return re.sub(r"[-_.]+", "-", name.group(1)).lower()


CORE = {_canonical(r) for r in PROJECT["dependencies"]}
EXTRAS = {group: {_canonical(r) for r in requirements}
          for group, requirements in PROJECT.get("optional-dependencies", {}).items()}


@functools.cache
def _providers() -> dict[str, list[str]]:
    return importlib.metadata.packages_distributions()


def _distribution(module: str) -> str:
    """The distribution that provides ``module``, from the installed environment."""
    if module in SUBMODULE_DISTRIBUTIONS:
        return SUBMODULE_DISTRIBUTIONS[module]
    top = module.split(".")[0]
    providers = _providers().get(top)
    assert providers, f"no installed distribution provides {top!r} (imported as {module!r})"
    return _canonical(providers[0])


def _third_party(tree: ast.AST, nested: bool | None = None) -> set[str]:
    """Imported third-party modules: when the module is imported (nested=False: outside any
    function, including under a module-level ``try`` or ``if``), inside functions (True) or
    anywhere (None)."""
    found: set[str] = set()

    def visit(node: ast.AST, in_function: bool) -> None:
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules = [node.module]
        else:
            modules = []
        if nested is None or in_function == nested:
            found.update(m for m in modules if m.split(".")[0] not in sys.stdlib_module_names
                         and m.split(".")[0] != "thesislib")
        inside = in_function or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        for child in ast.iter_child_nodes(node):
            visit(child, inside)

    visit(tree, False)
    return found


def _library_imports(nested: bool | None) -> dict[str, set[str]]:
    imports: dict[str, set[str]] = {}
    for path in sorted((ROOT / "src" / "thesislib").glob("*.py")):
        for module in _third_party(ast.parse(path.read_text()), nested):
            imports.setdefault(_distribution(module), set()).add(f"{path.stem}: {module}")
    return imports


def test_what_importing_the_library_needs_is_a_core_dependency():
    module_level = _library_imports(nested=False)
    assert {"numpy", "casadi", "daqp"} <= module_level.keys()    # the parse finds imports
    missing = {d: sorted(w) for d, w in module_level.items() if d not in CORE}
    assert not missing, f"imported at module level but not in [project] dependencies: {missing}"


def test_every_import_of_a_function_is_declared_in_the_core_or_a_group():
    anywhere = _library_imports(nested=None)
    declared = CORE.union(*EXTRAS.values())
    missing = {d: sorted(w) for d, w in anywhere.items() if d not in declared}
    assert not missing, f"imported but declared nowhere in pyproject.toml: {missing}"
    # where the lazily imported tools belong
    assert {"rockit-meco", "do-mpc", "gekko", "dymos", "openmdao"} <= EXTRAS["peers"]
    assert {"dask", "distributed"} <= EXTRAS["dask"]
    assert {"myst-nb", "ipython"} <= EXTRAS["book"]


def test_every_core_dependency_is_imported_by_the_library():
    unused = CORE - _library_imports(nested=None).keys()
    assert not unused, f"declared in [project] dependencies but never imported: {sorted(unused)}"


def test_the_notebooks_import_only_what_the_core_and_the_book_group_declare():
    declared = CORE | EXTRAS["book"]
    missing = {}
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            if cell["cell_type"] != "code":
                continue
            source = "\n".join(line for line in "".join(cell["source"]).splitlines()
                               if not line.lstrip().startswith(("%", "!")))
            for module in _third_party(ast.parse(source)):
                if _distribution(module) not in declared:
                    missing.setdefault(_distribution(module), set()).add(path.stem)
    assert not missing, f"notebooks import what neither the core nor [book] declares: {missing}"


def test_every_declared_distribution_is_pinned_in_the_environment():
    pinned = {_canonical(line) for line in (ROOT / "environment.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#")}
    unpinned = CORE.union(*EXTRAS.values()) - pinned
    assert not unpinned, f"declared in pyproject.toml but not pinned in environment.txt: {unpinned}"


def test_the_licence_file_is_the_licence_pyproject_names():
    assert PROJECT["license"] == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n")
    assert "Copyright (c) 2026 thesislib contributors" in text
    assert "Permission is hereby granted, free of charge" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in text


@pytest.fixture(scope="module")
def citation() -> dict:
    return yaml.safe_load((ROOT / "CITATION.cff").read_text())


def test_citation_file_is_cff_1_2_0_for_the_book(citation):
    assert citation["cff-version"] == "1.2.0"
    for key in ("message", "title", "authors"):          # the keys CFF 1.2.0 requires
        assert citation.get(key), f"CITATION.cff lacks {key}"
    assert citation["type"] == "software"
    assert citation["license"] == PROJECT["license"]
    assert str(citation["version"]) == PROJECT["version"]
    assert all("name" in a or "family-names" in a for a in citation["authors"])


def test_citation_file_references_the_thesis(citation):
    (thesis,) = [r for r in citation["references"] if r["type"] == "thesis"]
    assert thesis["title"] == ("Optimization and control of nonholonomic vehicles and "
                               "vehicles formations")
    assert thesis["authors"] == [{"family-names": "Caldeira Matos", "given-names": "A. C. D."}]
    assert thesis["institution"]["name"] == "Universidade do Porto"
    assert thesis["year"] == 2011 and thesis["thesis-type"] == "PhD thesis"
    # the landing page cites both
    intro = (ROOT / "book" / "intro.md").read_text()
    assert "## How to cite" in intro
    assert citation["title"] in intro and thesis["title"] in intro
