"""The import graph of ``src/thesislib``: which module imports which, read from the source.

Run as a script to draw it::

    python tests/import_graph.py --svg _build/import_graph.svg

The drawing puts every module in a layer above everything it imports (the longest chain of
imports below it), colours the book's own tooling (``thesislib.book``) apart from the reusable
library, and prints the edges.  ``tests/test_import_graph.py`` checks its rules: no cycle, the
reusable modules never import the book's tooling, and the generic MPC does not import the
designs built on it.
"""

from __future__ import annotations

import argparse
import ast
import pathlib

SOURCE = pathlib.Path(__file__).resolve().parents[1] / "src" / "thesislib"


def module_names(root: pathlib.Path = SOURCE) -> dict[str, pathlib.Path]:
    """Every module of the package by dotted name relative to ``thesislib`` (a package is named
    by its directory; its ``__init__.py`` is the module)."""
    names = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts) or "thesislib"] = path
    return names


def _resolve(module: str, path: pathlib.Path, node: ast.ImportFrom, known: set[str]) -> list[str]:
    """The thesislib modules an ``from ... import ...`` statement of ``module`` reads."""
    if node.level == 0:
        if not (node.module or "").startswith("thesislib"):
            return []
        base = (node.module or "").removeprefix("thesislib").lstrip(".")
    else:
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        if module == "thesislib":
            package = []
        keep = len(package) - (node.level - 1)
        base = ".".join(package[:keep] + ([node.module] if node.module else []))
    targets = []
    for alias in node.names:
        candidate = f"{base}.{alias.name}" if base else alias.name
        if candidate in known:
            targets.append(candidate)          # from package import submodule
        elif base in known or base == "":
            targets.append(base or "thesislib")
    return targets


def import_graph(root: pathlib.Path = SOURCE) -> dict[str, set[str]]:
    """``{module: the thesislib modules it imports}``, over every import of its source
    (function-level imports included)."""
    names = module_names(root)
    known = set(names)
    graph: dict[str, set[str]] = {name: set() for name in names}
    for name, path in names.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                graph[name].update(t for t in _resolve(name, path, node, known) if t != name)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    target = alias.name.removeprefix("thesislib").lstrip(".")
                    if alias.name.startswith("thesislib") and target in known and target != name:
                        graph[name].add(target)
    return graph


def without_package_reexports(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges from a package's ``__init__`` to its own submodules (the
    re-exports a package's users read), which are not dependencies of the package's parts."""
    return {name: {t for t in targets if not t.startswith(f"{name}.") and name != "thesislib"}
            | ({t for t in targets} if name == "thesislib" else set())
            for name, targets in graph.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of imports as the list of its modules, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return stack[stack.index(target):] + [target]
            if state.get(target) is None:
                found = visit(target)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if state.get(node) is None:
            found = visit(node)
            if found:
                return found
    return None


def layers(graph: dict[str, set[str]]) -> dict[str, int]:
    """Each module's layer: 0 for a module that imports nothing of the package, else one more
    than the highest layer it imports (the graph must have no cycle)."""
    depth: dict[str, int] = {}

    def level(node: str) -> int:
        if node not in depth:
            depth[node] = 1 + max((level(t) for t in graph[node]), default=-1)
        return depth[node]

    for node in graph:
        level(node)
    return depth


def draw(graph: dict[str, set[str]], path: pathlib.Path) -> None:
    """Draw the graph, layer by layer, the book's tooling in its own colour, to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["svg.fonttype"] = "none"        # the modules' names stay text in an SVG

    shown = {name: targets for name, targets in graph.items()
             if name != "thesislib" and not name.split(".")[-1].startswith("_")}
    shown = {name: {t for t in targets if t in shown} for name, targets in shown.items()}
    level = layers(shown)
    rows: dict[int, list[str]] = {}
    for name in sorted(shown, key=lambda n: (level[n], n)):
        rows.setdefault(level[name], []).append(name)
    width = max(len(row) for row in rows.values())
    position = {}
    for depth, row in rows.items():
        for k, name in enumerate(row):
            position[name] = ((k + 0.5) * width / len(row), depth)
    fig, ax = plt.subplots(figsize=(max(10, 1.6 * width), 1.3 * (len(rows) + 1)))
    for name, targets in shown.items():
        for target in targets:
            (x0, y0), (x1, y1) = position[name], position[target]
            ax.annotate("", xy=(x1, y1 + 0.12), xytext=(x0, y0 - 0.12),
                        arrowprops={"arrowstyle": "->", "color": "0.6", "lw": 0.6})
    for name, (x, y) in position.items():
        book = name == "book" or name.startswith("book.")
        ax.text(x, y, name, ha="center", va="center", fontsize=8,
                bbox={"boxstyle": "round", "fc": "#fde0c5" if book else "#d6e6f5", "ec": "0.3"})
    ax.set_xlim(-0.5, width + 0.5)
    ax.set_ylim(-0.7, len(rows) - 0.3)
    ax.set_axis_off()
    ax.set_title("Imports of src/thesislib (an arrow points to what a module imports; "
                 "orange: the book's tooling, thesislib.book)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--svg", type=pathlib.Path, help="draw the graph to this file")
    arguments = parser.parse_args()
    graph = without_package_reexports(import_graph())
    for name in sorted(graph):
        print(f"{name}: {', '.join(sorted(graph[name])) or '-'}")
    if arguments.svg:
        draw(graph, arguments.svg)
        print(f"drawn to {arguments.svg}")


if __name__ == "__main__":
    main()
