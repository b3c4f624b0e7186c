"""The book's structure: every page in the table of contents exists, and the promises the pages
make about themselves hold (the "Your own vehicle" page needs at most 30 lines of user code)."""

from __future__ import annotations

import json
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _toc_files() -> list[str]:
    return re.findall(r"file:\s*(\S+)", (ROOT / "_toc.yml").read_text())


def test_every_page_of_the_table_of_contents_exists():
    missing = [f for f in _toc_files()
               if not any((ROOT / f"{f}{ext}").exists() for ext in (".md", ".ipynb"))]
    assert not missing, f"pages listed in _toc.yml but missing: {missing}"


def test_every_notebook_is_in_the_table_of_contents():
    listed = set(_toc_files())
    notebooks = {f"notebooks/{p.stem}" for p in (ROOT / "notebooks").glob("*.ipynb")}
    assert notebooks <= listed, f"notebooks not in _toc.yml: {sorted(notebooks - listed)}"


def test_your_own_vehicle_takes_at_most_30_lines_of_user_code():
    notebook = json.loads((ROOT / "notebooks" / "your_own_vehicle.ipynb").read_text())
    user_cells = [cell for cell in notebook["cells"]
                  if "user-code" in cell["metadata"].get("tags", [])]
    assert len(user_cells) == 1, "the page marks its user code with one 'user-code' cell"
    lines = [line for line in "".join(user_cells[0]["source"]).splitlines()
             if line.strip() and not line.strip().startswith("#")]
    assert len(lines) <= 30, f"the user code has {len(lines)} lines"
    assert "SampledDataMPC(" in "".join(lines) and "car_like(" in "".join(lines)


def test_the_chapters_fold_their_bookkeeping_and_show_their_computations():
    """Every code cell of a chapter that records a ledger claim or value, and the import cell
    that opens it, folds its source (hide-input) or removes it (remove-input); the pages then
    read as the chapter, and the claims stay in the prose (glue) and the ledger table. Cells
    without bookkeeping show their code."""
    folded = shown = 0
    for path in sorted((ROOT / "notebooks").glob("ch*.ipynb")):
        code = [c for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]
        for index, cell in enumerate(code):
            source = "".join(cell["source"])
            tags = set(cell["metadata"].get("tags", []))
            bookkeeping = index == 0 or re.search(r"\bledger\.(claim|value)\(", source)
            if bookkeeping:
                assert tags & {"hide-input", "remove-input", "remove-cell"}, \
                    f"{path.name}: bookkeeping cell {cell.get('id')} shows its code"
                folded += 1
            elif not tags & {"hide-input", "remove-input", "remove-cell"}:
                shown += 1
    assert folded >= 50 and shown >= 30, (folded, shown)


def test_no_backtick_fence_carries_a_backtick_in_its_title():
    # CommonMark: the info string of a backtick fence may not contain a backtick, so a
    # ```{prf:theorem} Title {cite}`key` block breaks and its text renders as code; such
    # directives take a colon fence (:::{prf:theorem} ...)
    broken = []
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")) + sorted((ROOT / "book").glob("*.md")):
        if path.suffix == ".ipynb":
            cells = json.loads(path.read_text())["cells"]
            texts = ["".join(c["source"]) for c in cells if c["cell_type"] == "markdown"]
        else:
            texts = [path.read_text()]
        for text in texts:
            for line in text.splitlines():
                if re.match(r"^\s*```+\{", line) and "`" in line.lstrip().lstrip("`"):
                    broken.append(f"{path.name}: {line.strip()}")
    assert not broken, "backtick fences with a backtick in the title:\n" + "\n".join(broken)
