"""The book as one PDF (``make pdf``), read back with Poppler's ``pdftotext`` and ``pdfinfo``:
enough pages, every thesis figure with its caption, the thesis' equation numbers, the
bibliography, no unresolved reference ("??"), no LaTeX error, no bookkeeping code and the
animations replaced by a sentence.

Run by ``make test-pdf`` after ``make pdf``.  Without a built PDF the tests skip, unless
``THESIS_PDF_REQUIRED=1`` (set by ``make test-pdf``), where a missing PDF fails.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LATEX = ROOT / "_build" / "latex"
PDF = LATEX / "book.pdf"
LOG = LATEX / "book.log"
REQUIRED = os.environ.get("THESIS_PDF_REQUIRED") == "1"
THESIS_FIGURES = 45
# The printed thesis has about 200 pages; the book, with its code, outputs and ledgers, more.
MINIMUM_PAGES = 150


def _need(what: str):
    if REQUIRED:
        pytest.fail(what)
    pytest.skip(what)


@pytest.fixture(scope="module")
def pdf() -> Path:
    if not PDF.is_file():
        _need(f"no {PDF}: run make pdf first")
    if shutil.which("pdftotext") is None or shutil.which("pdfinfo") is None:
        _need("pdftotext and pdfinfo are needed (Debian: poppler-utils; make tex installs it)")
    return PDF


@pytest.fixture(scope="module")
def text(pdf) -> str:
    raw = subprocess.run(["pdftotext", "-enc", "UTF-8", str(pdf), "-"], check=True,
                         capture_output=True, text=True).stdout
    return re.sub(r"\s+", " ", raw)


def _notebooks() -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((ROOT / "notebooks").glob("ch*.ipynb"))]


def _thesis_figures() -> list[str]:
    """X.Y of every cell named fig-X-Y whose caption starts "Thesis Figure X.Y:"."""
    numbers = []
    for notebook in _notebooks():
        for cell in notebook["cells"]:
            figure = cell["metadata"].get("mystnb", {}).get("figure", {})
            match = re.fullmatch(r"fig-(\d+)-(\d+)", figure.get("name", ""))
            if match:
                number = f"{match[1]}.{match[2]}"
                assert figure.get("caption", "").startswith(f"Thesis Figure {number}:"), number
                numbers.append(number)
    return numbers


def test_the_pdf_has_the_pages_of_a_book(pdf):
    info = subprocess.run(["pdfinfo", str(pdf)], check=True, capture_output=True,
                          text=True).stdout
    pages = int(re.search(r"^Pages:\s+(\d+)", info, re.M)[1])
    assert pages >= MINIMUM_PAGES, f"{pages} pages"


def test_every_thesis_figure_is_in_the_pdf_with_its_caption(text):
    numbers = _thesis_figures()
    assert len(numbers) == THESIS_FIGURES == len(set(numbers))
    missing = [n for n in numbers if f"Thesis Figure {n}:" not in text]
    assert not missing, f"thesis figures missing from the PDF's text: {missing}"


def test_the_chapters_keep_the_thesis_numbers(text):
    """notebooks/chNN_*.ipynb is chapter NN of the PDF (its table of contents: "NN Title")."""
    for path in sorted((ROOT / "notebooks").glob("ch*.ipynb")):
        number = int(re.match(r"ch(\d+)_", path.name)[1])
        cells = json.loads(path.read_text())["cells"]
        title = next(line[2:].strip() for cell in cells if cell["cell_type"] == "markdown"
                     for line in "".join(cell["source"]).splitlines() if line.startswith("# "))
        assert f"{number} {title}" in text, f"chapter {number} ({title}) is not numbered {number}"


def test_the_equations_keep_the_thesis_numbers(text):
    tags = sorted({tag for notebook in _notebooks() for cell in notebook["cells"]
                   if cell["cell_type"] == "markdown"
                   for tag in re.findall(r"\\tag\{([\d.]+)\}", "".join(cell["source"]))})
    assert len(tags) >= 20, tags
    missing = [tag for tag in tags if f"({tag})" not in text]
    assert not missing, f"equation numbers missing from the PDF: {missing}"


def test_the_bibliography_and_the_ledgers_are_printed(text):
    assert "Mat11" in text and "Caldeira Matos" in text
    assert "Optimization and control of nonholonomic vehicles and vehicles formations" in text
    # the verdict column of the chapters' ledgers (the reproduction page does not repeat them on
    # paper): without column widths the long ledgers ran off the page after their claim column
    # and the PDF held 13 of these; with them, every verdict prints
    assert text.count("reproduced") >= 40


def test_no_reference_is_left_unresolved(text):
    assert "??" not in text, text[max(0, text.index("??") - 200):text.index("??") + 100]


def test_the_latex_log_has_no_error_and_no_undefined_reference(pdf):
    log = LOG.read_text(encoding="utf-8", errors="replace")
    errors = [line for line in log.splitlines() if line.startswith("!")]
    assert not errors, errors[:5]
    for warning in ("There were undefined references", "Citation `", "Reference `"):
        assert warning not in log, f"the LaTeX log says: {warning}"
    missing = re.findall(r"Missing character: There is no (\S+)", log)
    assert not missing, f"characters the fonts lack: {sorted(set(missing))}"


def test_the_pdf_leaves_out_the_bookkeeping_code_and_the_players(text):
    # the thesis' chapters, up to the part "Using the library" (whose API reference shows
    # ledger.claim in the examples of its docstrings)
    chapters = text[text.index("CHAPTER ONE"):text.index("Part II Using the library")]
    assert "CHAPTER NINE" in chapters
    assert "ledger.claim(" not in chapters
    assert "import numpy as np" not in chapters          # the import cells
    assert text.count("ledger.claim(") >= 1             # the API reference's examples remain
    assert "IPython.core.display.HTML object" not in text
    assert text.count("An animation of this run plays here in the HTML version") >= 4


def test_the_pages_after_the_thesis_are_appendices(text):
    # the thesis has nine chapters; the library's and the reproduction's pages follow as
    # appendices A, B, ... (book/_ext/latex_book.py), not as chapters 10 and on
    assert "CHAPTER NINE" in text and "CHAPTER TEN" not in text
    assert "A Your own vehicle" in text and "APPENDIX" in text


def test_the_reproduction_page_prints_no_markdown_source(text):
    # the nine ledgers pasted on the HTML reproduction page are not repeated on paper (each
    # closes its chapter); raw Markdown table rows are what a paste would print
    assert "|---|" not in text
    assert "| key | claim |" not in text
