"""The claims of every notebook, read statically: verdicts given, quotes found in the thesis.

The ledger enforces its rules when a notebook runs (tests/test_report.py); this test reads the
notebooks' ``ledger.claim(...)`` calls without running them and checks what only the thesis
text can tell: every quote of a claim that compares with the thesis (``reproduced``,
``differs``, ``thesis slip``) is printed in the thesis, word for word.  The thesis text is not
part of the repository; it lies in ``../shared/thesis/thesis.txt`` beside the project (or where
``THESIS_TEXT`` points), and the quote test is skipped, saying so, where it is absent.
"""

from __future__ import annotations

import ast
import json
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("ch*.ipynb"))
COMPARING = {"reproduced", "differs", "thesis slip"}
VERDICT_NAMES = {"REPRODUCED": "reproduced", "CROSS_CHECKED": "cross-checked",
                 "DIFFERS": "differs", "SLIP": "thesis slip", "BEYOND": "beyond the thesis",
                 "GUARD": "regression guard"}


def _thesis_text() -> str | None:
    candidates = [os.environ.get("THESIS_TEXT"), ROOT.parent / "shared" / "thesis" / "thesis.txt"]
    for candidate in candidates:
        if candidate and Path(candidate).is_file():
            return Path(candidate).read_text(encoding="utf-8", errors="replace")
    return None


def normalise(text: str) -> str:
    """Letters and digits only, lower case, with the ligatures the PDF extraction lost removed.

    The extraction dropped the spaces at line ends, turned "fi", "ff", "fl", "ffi" into one
    glyph ("\\ufffd", "¢ ", "¤") and math into glyphs; removing every such pair and glyph from
    both the quote and the thesis compares what both still have.
    """
    text = text.lower()
    text = re.sub(r"ffi|ffl|ff|fi|fl", "", text)
    return re.sub(r"[^a-z0-9]", "", text)


def claims_of(path: Path):
    """(key, verdict, thesis, where) of every ``.claim(...)`` call in a notebook's code."""
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    for cell in cells:
        if cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        tree = ast.parse("\n".join(line for line in source.splitlines()
                                   if not line.lstrip().startswith(("%", "!"))))
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "claim"):
                continue
            keywords = {k.arg: k.value for k in node.keywords}
            key = ast.unparse(node.args[0]) if node.args else "?"
            yield key, _verdict(keywords.get("verdict")), _literal(keywords.get("thesis")), \
                _literal(keywords.get("where"))


def _verdict(node) -> str | None:
    if node is None:
        return None
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Attribute) and node.attr in VERDICT_NAMES:
        return VERDICT_NAMES[node.attr]
    return "?"


def _literal(node):
    if node is None:
        return ""
    try:
        return ast.literal_eval(node)
    except ValueError:
        return None    # computed at run time: the ledger checks it then


ALL_CLAIMS = [(path.stem, *claim) for path in NOTEBOOKS for claim in claims_of(path)]


def test_the_notebooks_hold_claims():
    assert len(ALL_CLAIMS) > 200


@pytest.mark.parametrize(("notebook", "key", "verdict", "thesis", "where"), ALL_CLAIMS,
                         ids=[f"{c[0]}:{c[1]}" for c in ALL_CLAIMS])
def test_every_claim_names_its_verdict(notebook, key, verdict, thesis, where):
    assert verdict is not None, f"{notebook} {key}: no verdict= (the ledger has no default)"
    assert verdict != "?", f"{notebook} {key}: the verdict must be written out, not computed"


COMPARING_CLAIMS = [c for c in ALL_CLAIMS if c[2] in COMPARING]
#: Every claim that quotes the thesis, whatever its verdict: the quote must be the thesis' words.
QUOTING_CLAIMS = [c for c in ALL_CLAIMS if c[2] in COMPARING or (isinstance(c[3], str) and c[3])]


@pytest.mark.parametrize(("notebook", "key", "verdict", "thesis", "where"), QUOTING_CLAIMS,
                         ids=[f"{c[0]}:{c[1]}" for c in QUOTING_CLAIMS])
def test_every_quote_is_printed_in_the_thesis(notebook, key, verdict, thesis, where):
    text = _thesis_text()
    if text is None:
        pytest.skip("the thesis text is not beside the project (../shared/thesis/thesis.txt)")
    assert isinstance(thesis, str) and thesis, f"{notebook} {key}: a literal thesis= quote"
    assert isinstance(where, str) and where, f"{notebook} {key}: a literal where="
    haystack = normalise(text)
    fragments = [normalise(fragment) for fragment in re.split(r"\.\.\.|…", thesis)]
    # a quote of symbols only normalises to nothing, and a short one is found anywhere
    assert sum(len(f) for f in fragments) >= 4, (f"{notebook} {key}: the quote {thesis!r} has too "
                                                 f"few words to be found in the thesis")
    for fragment, needle in zip(re.split(r"\.\.\.|…", thesis), fragments, strict=True):
        if needle:
            assert needle in haystack, (f"{notebook} {key}: the quote {fragment.strip()!r} is "
                                        f"not in the thesis text")


def test_normalise_matches_across_lost_ligatures_and_line_ends():
    printed = "the so called \ufffdnite parameterizations, a¢ ne andthe e¢ cient"
    assert normalise("finite parameterizations") in normalise(printed)
    assert normalise("affine and the efficient") in normalise(printed)
    assert normalise("infinite parameterizations") not in normalise(printed)
