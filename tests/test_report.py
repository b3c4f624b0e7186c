"""The claims ledger: recording a claim checks it, and a failing check says what failed."""

import math

import numpy as np
import pytest

from thesislib import report
from thesislib.report import Ledger, Verdict


def test_a_claim_that_holds_is_recorded_and_returned():
    ledger = Ledger(chapter=6, glue=False)
    ledger.claim("entry", "the MPC enters Sigma", np.float64(4.4), report.between(4, 7),
                 thesis="about 6 s", fmt="{:.1f}")
    (claim,) = ledger.claims
    assert claim.value == 4.4 and type(claim.value) is float   # NumPy scalars become Python ones
    assert claim.shown == "4.4" and claim.verdict is Verdict.REPRODUCED
    assert claim.expectation.text == "in [4, 7]"


def test_a_claim_that_fails_raises_with_the_value_and_the_expectation():
    ledger = Ledger(chapter=6, glue=False)
    with pytest.raises(report.ClaimError, match=r"'entry'.*computed 8.0.*expected in \[4, 7\]"):
        ledger.claim("entry", "the MPC enters Sigma", 8.0, report.between(4, 7), fmt="{:.1f}")
    assert ledger.claims == []
    with pytest.raises(AssertionError):      # a failed claim fails nbval like an assert
        ledger.claim("entry", "again", 8.0, report.between(4, 7))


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
    ledger.claim("rank", "the unicycle has rank 3", 3, report.equals(3))
    with pytest.raises(ValueError, match="already used"):
        ledger.claim("rank", "again", 3, report.equals(3))
    with pytest.raises(ValueError, match="key"):
        ledger.claim("a:b", "colon", 3, report.equals(3))
    with pytest.raises(ValueError, match="reserved"):
        ledger.claim("ledger-table", "reserved", 3, report.equals(3))
    with pytest.raises(ValueError, match="statement"):
        ledger.claim("empty", "  ", 3, report.equals(3))
    with pytest.raises(ValueError, match="verdict"):
        ledger.claim("verdict", "bad verdict", 3, report.equals(3), verdict="maybe")
    with pytest.raises(ValueError, match="note"):
        ledger.claim("slip", "a slip without a reason", 3, report.equals(3), verdict="thesis slip")
    with pytest.raises(ValueError, match="Expectation"):
        ledger.claim("expect", "not an expectation", 3, 3)
    with pytest.raises(ValueError, match="chapter"):
        Ledger(chapter=0)


def test_table_and_counts():
    ledger = Ledger(chapter=8, glue=False)
    ledger.claim("a", "one", 1, report.equals(1))
    ledger.claim("b", "two", 2.0, report.close(2.0, abs=0.1), verdict=Verdict.DIFFERS,
                 note="because", thesis="2.1")
    ledger.claim("c", "x < y", True, report.holds(), verdict="beyond the thesis")
    counts = ledger.counts()
    assert counts[Verdict.REPRODUCED] == 1 and counts[Verdict.DIFFERS] == 1
    assert counts[Verdict.BEYOND] == 1 and counts[Verdict.SLIP] == 0
    table = ledger.table()
    html = table._repr_html_()
    assert html.count("<tr>") == 4 and "differs: because" in html
    assert table._repr_markdown_().count("\n") == 4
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
