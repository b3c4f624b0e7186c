"""The book as one PDF (``make pdf``: Jupyter Book's LaTeX builder): what the printed page
leaves out or shows differently from the HTML pages.

- A code cell tagged ``hide-input`` (the imports and the ledger's bookkeeping, folded under
  "Show code cell source" in the HTML) loses its source: the PDF shows its output only.  Cells
  tagged ``remove-input`` lose it in both.
- A displayed equation that carries the thesis' number as ``\\tag{X.Y}`` is printed in an
  ``equation*`` with the tag outside Sphinx's ``split`` (amsmath forbids ``\\tag`` inside
  ``split``; MathJax accepts it there).
- Characters the monospaced font (GNU FreeMono) lacks are spelled in ASCII in code and
  outputs (``ᵀ`` as ``^T``).
- An animation (Matplotlib's JavaScript player, an HTML-only output) cannot play on paper; the
  PDF prints a sentence that points to the HTML book instead.  Every animation of the book
  replays a run whose still figure is in the same chapter.
- The ledger tables get column widths, so that their prose wraps inside the page.
- The parts after the thesis' nine chapters (using the library, about this reproduction) are
  appendices A, B, ...: their pages are not chapters 10 and on of the thesis.

The changes to the pages run only for the LaTeX builder, before MyST-NB chooses the output format of each
output (its ``SelectMimeType`` post-transform, priority 4); the HTML pages are unchanged.
"""

import re

from docutils import nodes
from sphinx.transforms.post_transforms import SphinxPostTransform

ANIMATION_NOTE = ("An animation of this run plays here in the HTML version of the book; "
                  "the chapter's figures show it still.")


# Characters of the code and outputs that FreeMono has no glyph for, and their ASCII spelling.
MONOSPACE_SPELLING = {"\u1d40": "^T"}

TAG = re.compile(r"\\tag\{[^{}]*\}")


def _tagged_equation(math: nodes.math_block) -> str | None:
    """The LaTeX of a displayed equation with one ``\\tag``, the tag outside ``split``."""
    if math.get("nowrap") or math.get("label"):     # verbatim, or numbered by Sphinx
        return None
    text = math.astext()
    tags = TAG.findall(text)
    if len(tags) != 1:
        return None
    body = TAG.sub("", text).strip()
    return f"\n\\begin{{equation*}}\n\\begin{{split}}{body}\\end{{split}}{tags[0]}\n\\end{{equation*}}\n"


def _is_animation(bundle: nodes.Element) -> bool:
    """A MyST-NB mime bundle whose only rich output is the JavaScript animation player."""
    types = {child.get("mime_type") for child in bundle.children}
    if types & {"image/png", "image/jpeg", "application/pdf", "text/latex"}:
        return False
    return any("_anim_img" in child.astext()        # the player's frame image
               for child in bundle.children if child.get("mime_type") == "text/html")


class PrintedPage(SphinxPostTransform):
    """Drop the bookkeeping cells' source, move the equations' tags and replace the
    animations (LaTeX only)."""

    default_priority = 3          # before MyST-NB's SelectMimeType (4)
    formats = ("latex",)

    def run(self, **kwargs) -> None:
        for cell in list(self.document.findall(nodes.container)):
            if cell.get("nb_element") != "cell_code":
                continue
            tags = cell.get("cell_metadata", {}).get("tags", [])
            if "hide-input" in tags:
                for child in list(cell.children):
                    if child.get("nb_element") == "cell_code_source":
                        cell.remove(child)
        for math in list(self.document.findall(nodes.math_block)):
            printed = _tagged_equation(math)
            if printed is not None:
                math["nowrap"] = True
                math.children = []
                math += nodes.Text(printed)
        for bundle in list(self.document.findall(nodes.container)):
            if bundle.get("nb_element") == "mime_bundle" and _is_animation(bundle):
                note = nodes.paragraph("", "", nodes.emphasis(text=ANIMATION_NOTE))
                bundle.replace_self(note)


#: The ledger tables' columns (thesislib.book.report.Ledger.table) and their shares of the page's
#: width on paper: without widths Sphinx typesets a long table with columns that do not wrap,
#: and the ledger's prose columns ran off the page.
LEDGER_COLUMNS = ("key", "claim", "thesis", "where", "book", "check", "verdict")
LEDGER_WIDTHS = (9, 24, 20, 9, 9, 10, 19)


def _header(table: nodes.table) -> tuple[str, ...]:
    for thead in table.findall(nodes.thead):
        for row in thead.findall(nodes.row):
            return tuple(entry.astext().strip() for entry in row.findall(nodes.entry))
    return ()


class LedgerWidths(SphinxPostTransform):
    """Give the ledger tables column widths, so that their cells wrap (LaTeX only)."""

    default_priority = 5          # after MyST-NB has turned the Markdown outputs into tables
    formats = ("latex",)

    def run(self, **kwargs) -> None:
        for table in list(self.document.findall(nodes.table)):
            if _header(table) != LEDGER_COLUMNS:
                continue
            specs = list(table.findall(nodes.colspec))
            if len(specs) != len(LEDGER_WIDTHS):
                continue
            for spec, width in zip(specs, LEDGER_WIDTHS, strict=True):
                spec["colwidth"] = width
            if "colwidths-given" not in table["classes"]:
                table["classes"].append("colwidths-given")


class MonospaceSpelling(SphinxPostTransform):
    """Spell in ASCII the characters FreeMono lacks, in every code and output block (LaTeX
    only; after the other post-transforms, glue's pastes among them)."""

    default_priority = 990
    formats = ("latex",)

    def run(self, **kwargs) -> None:
        for literal in list(self.document.findall(nodes.literal_block)):
            text = literal.astext()
            if any(char in text for char in MONOSPACE_SPELLING):
                for char, spelling in MONOSPACE_SPELLING.items():
                    text = text.replace(char, spelling)
                literal.rawsource = text          # still highlighted: rawsource == text
                literal.children = [nodes.Text(text)]


PART = re.compile(r"^\\part\{", re.M)


def appendices_after_the_thesis(tex: str) -> str:
    """``tex`` with ``\\appendix`` before its second ``\\part``: the parts after the thesis'
    chapters are lettered appendices (unchanged if it has one part, or is marked already)."""
    parts = list(PART.finditer(tex))
    if len(parts) < 2 or "\\appendix" in tex[parts[0].start():parts[1].start()]:
        return tex
    where = parts[1].start()
    return tex[:where] + "\\appendix\n" + tex[where:]


def _mark_appendices(app, exception) -> None:
    """After the LaTeX builder wrote the book's .tex (and before latexmk reads it)."""
    if exception is not None or app.builder.name != "latex":
        return
    from pathlib import Path

    for path in Path(app.outdir).glob("*.tex"):
        text = path.read_text(encoding="utf-8")
        marked = appendices_after_the_thesis(text)
        if marked != text:
            path.write_text(marked, encoding="utf-8")


def setup(app):
    app.add_post_transform(PrintedPage)
    app.add_post_transform(MonospaceSpelling)
    app.add_post_transform(LedgerWidths)
    app.connect("build-finished", _mark_appendices)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
