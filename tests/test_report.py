"""The claims ledger: recording a claim checks it, and a failing check says what failed."""

import math

import numpy as np
import pytest

from thesislib.book import report
from thesislib.book.report import Ledger, Verdict


def test_a_claim_that_holds_is_recorded_and_returned():
    ledger = Ledger(chapter=6, glue=False)
    ledger.claim("entry", "the MPC enters Sigma", np.float64(6.4), report.between(5, 7),
                 verdict="reproduced", thesis="about 6 s", where="p. 120", thesis_value=6.0,
                 fmt="{:.1f}")
    (claim,) = ledger.claims
    assert claim.value == 6.4 and type(claim.value) is float   # NumPy scalars become Python ones
    assert claim.shown == "6.4" and claim.verdict is Verdict.REPRODUCED
    assert claim.expectation.text == "in [5, 7]" and claim.where == "p. 120"
    assert claim.thesis_value == 6.0


def test_a_claim_that_fails_raises_with_the_value_and_the_expectation():
    ledger = Ledger(chapter=6, glue=False)
    with pytest.raises(report.ClaimError, match=r"'entry'.*computed 8.0.*expected in \[4, 7\]"):
        ledger.claim("entry", "the MPC enters Sigma", 8.0, report.between(4, 7), fmt="{:.1f}",
                     verdict="regression guard", note="range fitted to the run")
    assert ledger.claims == []
    with pytest.raises(AssertionError):      # a failed claim fails nbval like an assert
        ledger.claim("entry", "again", 8.0, report.between(4, 7), verdict="beyond the thesis")


@pytest.mark.parametrize(("expectation", "passing", "failing"), [
    (report.close(6.0, abs=0.5), 6.4, 6.6),
    (report.close(100.0, rel=0.01), 100.9, 101.1),
    (report.between(1, 2), 1.0, 2.0001),
    (report.at_most(3), 3.0, 3.0001),
    (report.at_least(3), 3.0, 2.9999),
    (report.below(3), 2.9999, 3.0),
    (report.above(3), 3.0001, 3.0),
    (report.equals(151), 151, 152),
    (report.equals((1, 2)), (1, 2), (2, 1)),
    (report.equals("left"), "left", "right"),
])
def test_expectations_pass_and_fail_where_they_should(expectation, passing, failing):
    assert expectation.holds(passing)
    assert not expectation.holds(failing)


def test_nan_never_passes_a_numerical_expectation():
    for expectation in (report.at_most(1), report.at_least(1), report.between(0, 1),
                        report.close(0.0, abs=1.0)):
        assert not expectation.holds(math.nan)


def test_holds_needs_a_true_boolean():
    assert report.holds().holds(True) and report.holds().holds(np.bool_(True))
    assert not report.holds().holds(False) and not report.holds().holds(1)


def test_numerical_expectation_refuses_booleans():
    with pytest.raises(ValueError, match="holds"):
        report.at_most(1).holds(True)


@pytest.mark.parametrize("build", [
    lambda: report.close(1.0),
    lambda: report.close(1.0, rel=-0.1),
    lambda: report.close(math.nan, abs=1),
    lambda: report.between(2, 1),
    lambda: report.at_most(math.inf),
    lambda: report.at_least("3"),
])
def test_malformed_expectations_raise_value_error(build):
    with pytest.raises(ValueError):
        build()


def test_malformed_claims_raise_value_error_naming_the_problem():
    ledger = Ledger(chapter=2, glue=False)
    ledger.claim("rank", "the unicycle has rank 3", 3, report.equals(3), verdict="beyond the thesis")
    beyond = {"verdict": "beyond the thesis"}
    with pytest.raises(ValueError, match="already used"):
        ledger.claim("rank", "again", 3, report.equals(3), **beyond)
    with pytest.raises(ValueError, match="key"):
        ledger.claim("a:b", "colon", 3, report.equals(3), **beyond)
    with pytest.raises(ValueError, match="key"):
        ledger.claim("a\nb", "a key with a newline", 3, report.equals(3), **beyond)
    with pytest.raises(ValueError, match="reserved"):
        ledger.claim("ledger-table", "reserved", 3, report.equals(3), **beyond)
    with pytest.raises(ValueError, match="statement"):
        ledger.claim("empty", "  ", 3, report.equals(3), **beyond)
    with pytest.raises(ValueError, match="verdict"):
        ledger.claim("verdict", "bad verdict", 3, report.equals(3), verdict="maybe")
    with pytest.raises(ValueError, match="note"):
        ledger.claim("slip", "a slip without a reason", 3, report.equals(3), verdict="thesis slip",
                     thesis="rank 2", where="p. 20", thesis_value=2)
    with pytest.raises(ValueError, match="Expectation"):
        ledger.claim("expect", "not an expectation", 3, 3, **beyond)
    with pytest.raises(ValueError, match="chapter"):
        Ledger(chapter=0)


def test_table_and_counts():
    ledger = Ledger(chapter=8, glue=False)
    ledger.claim("a", "one", 1, report.equals(1), verdict="reproduced", thesis="one",
                 where="p. 1", thesis_value=1)
    ledger.claim("b", "two", 2.0, report.close(2.0, abs=0.05), verdict=Verdict.DIFFERS,
                 note="because", thesis="2.1", where="(8.4)", thesis_value=2.1)
    ledger.claim("c", "x < y", True, report.holds(), verdict="beyond the thesis")
    ledger.claim("d", "solver against closed form", 1e-9, report.below(1e-6),
                 verdict="cross-checked", note="against the closed form")
    counts = ledger.counts()
    assert counts[Verdict.REPRODUCED] == 1 and counts[Verdict.DIFFERS] == 1
    assert counts[Verdict.BEYOND] == 1 and counts[Verdict.SLIP] == 0
    assert counts[Verdict.CROSS_CHECKED] == 1 and counts[Verdict.GUARD] == 0
    table = ledger.table()
    html = table._repr_html_()
    assert html.count("<tr>") == 5 and "differs: because" in html
    assert "<th>where</th>" in html and "<td>(8.4)</td>" in html
    assert table._repr_markdown_().count("\n") == 5
    with pytest.raises(ValueError, match="no claim"):
        Ledger(chapter=1, glue=False).table()


def test_values_are_glued_but_not_checked():
    ledger = Ledger(chapter=5, glue=False)
    ledger.value("solve-time", np.float64(0.091), fmt="{:.2f}")
    assert ledger.claims == []
    with pytest.raises(ValueError, match="already used"):
        ledger.value("solve-time", 1.0)


def test_markdown_table_escapes_pipes_and_checks_rows():
    text = report.markdown_table(["a", "b"], [["x|y", 1.23456]], {1: "{:.2f}"})
    assert "x\\|y" in text and "1.23" in text
    with pytest.raises(ValueError, match="row"):
        report.markdown_table(["a"], [[1, 2]])


# ---------------------------------------------------------------------------------------------
# The verdict rules (issue 25): each broken rule is refused when the claim is recorded
# ---------------------------------------------------------------------------------------------


def test_a_claim_has_no_default_verdict():
    with pytest.raises(TypeError, match="verdict"):
        Ledger(chapter=3, glue=False).claim("x", "a value", 1.0, report.close(1.0, abs=0.1))


def test_reproduced_needs_the_quote_its_place_and_the_thesis_value():
    ledger = Ledger(chapter=6, glue=False)
    base = {"verdict": "reproduced"}
    with pytest.raises(ValueError, match="thesis"):
        ledger.claim("a", "entry", 6.1, report.close(6.0, abs=0.5), **base, thesis_value=6.0)
    with pytest.raises(ValueError, match="where"):
        ledger.claim("a", "entry", 6.1, report.close(6.0, abs=0.5), **base, thesis="about 6 s",
                     thesis_value=6.0)
    with pytest.raises(ValueError, match="thesis_value"):
        ledger.claim("a", "entry", 6.1, report.close(6.0, abs=0.5), **base, thesis="about 6 s",
                     where="p. 120")
    with pytest.raises(ValueError, match="short quote"):
        ledger.claim("a", "entry", 6.1, report.close(6.0, abs=0.5), **base, thesis="x" * 400,
                     where="p. 120", thesis_value=6.0)
    assert ledger.claims == []


def test_reproduced_check_must_accept_the_thesis_value_and_be_two_sided():
    ledger = Ledger(chapter=6, glue=False)
    quote = {"verdict": "reproduced", "thesis": "about 6 s", "where": "p. 120"}
    with pytest.raises(ValueError, match="rejects the thesis' value"):
        ledger.claim("a", "entry", 4.4, report.between(3.5, 5.0), **quote, thesis_value=6.0)
    with pytest.raises(ValueError, match="two-sided"):
        ledger.claim("a", "entry", 4.4, report.at_least(0.0), **quote, thesis_value=6.0)
    with pytest.raises(ValueError, match="rejects"):       # a boolean is no number
        ledger.claim("b", "converges", True, report.holds(), **quote, thesis_value=1)


def test_differs_check_must_exclude_the_thesis_value():
    ledger = Ledger(chapter=6, glue=False)
    differs = {"verdict": "differs", "thesis": "about 6 s", "where": "p. 120", "note": "solver"}
    with pytest.raises(ValueError, match="must\nexclude|must exclude"):
        ledger.claim("mpc-entry", "entry", 4.4, report.between(3.5, 7.0), **differs,
                     thesis_value=6.0)
    ledger.claim("mpc-entry", "entry", 4.4, report.between(3.5, 5.5), **differs, thesis_value=6.0)
    with pytest.raises(ValueError, match="exclude"):
        ledger.claim("slip", "rank", 3, report.equals(3), verdict="thesis slip", thesis="rank 3",
                     where="p. 20", thesis_value=3, note="typo")


def test_cross_checked_and_guards_need_a_note():
    ledger = Ledger(chapter=5, glue=False)
    for verdict in ("cross-checked", "regression guard"):
        with pytest.raises(ValueError, match="note"):
            ledger.claim("x", "value", 1.0, report.close(1.0, abs=0.1), verdict=verdict)


def test_fmt_formats_the_value_and_never_replaces_it():
    ledger = Ledger(chapter=6, glue=False)
    beyond = {"verdict": "beyond the thesis"}
    with pytest.raises(ValueError, match="replacement field"):
        ledger.claim("a", "ratio", 0.9, report.close(0.9, abs=1e-6), **beyond, fmt="0.9 exactly")
    with pytest.raises(ValueError, match="alike"):
        ledger.claim("a", "ratio", 0.9, report.close(0.9, abs=1e-6), **beyond,
                     fmt=lambda v: "0.9 exactly")
    ledger.claim("a", "ratio", 0.9, report.close(0.9, abs=1e-6), **beyond, fmt="{:.1f} exactly")
    ledger.claim("b", "leaves", True, report.holds(), **beyond,
                 fmt=lambda v: "leaves" if v else "stays")
    assert [c.shown for c in ledger.claims] == ["0.9 exactly", "leaves"]


@pytest.mark.parametrize(("expectation", "value"), [
    (report.equals(5), np.array([])),          # an empty array is no 5
    (report.equals(1), True),                  # a boolean is no 1
    (report.equals(0), False),
    (report.equals([1]), [1, 1, 1]),           # no broadcasting
    (report.equals(np.array([1])), np.array([1, 1, 1])),
    (report.equals(True), 1),
])
def test_equals_is_exact(expectation, value):
    assert not expectation.holds(value)


@pytest.mark.parametrize("value", ["3", "inf", np.array([1.0, 2.0]), None])
def test_numeric_checks_refuse_what_is_no_number(value):
    with pytest.raises(ValueError, match="real number"):
        report.between(0, 5).holds(value)


def test_the_rules_refuse_what_would_defeat_them():
    ledger = Ledger(chapter=6, glue=False)
    differs = {"verdict": "differs", "thesis": "about 6 s", "where": "p. 114", "note": "solver"}
    for bad in (math.nan, None, "6", True):
        with pytest.raises(ValueError, match="thesis_value"):
            ledger.claim("a", "entry", 4.4, report.between(3.5, 5.5), **differs, thesis_value=bad)
    quote = {"verdict": "reproduced", "thesis": "after 6 seconds", "where": "p. 114"}
    with pytest.raises(ValueError, match="as wide"):
        ledger.claim("b", "entry", 6.0, report.between(-1e300, 1e300), **quote, thesis_value=6.0)
    with pytest.raises(ValueError, match="as wide"):
        ledger.claim("b", "entry", 6.0, report.close(6.0, rel=0.9), **quote, thesis_value=6.0)
    ledger.claim("b", "entry", 6.2, report.close(6.0, abs=0.5), **quote, thesis_value=6.0)
    beyond = {"verdict": "beyond the thesis"}
    with pytest.raises(ValueError, match="alike"):       # a field that shows nothing
        ledger.claim("c", "ratio", 0.9, report.close(0.9, abs=1e-6), **beyond,
                     fmt="0.9 exactly{!s:.0}")
