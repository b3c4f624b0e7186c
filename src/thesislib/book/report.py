"""Results for the book: the claims ledger, glued values and Markdown tables.

Every number the book states in its prose comes out of a notebook.  A notebook records each
quantitative statement of the thesis that it checks as a :class:`Claim` through a
:class:`Ledger`; recording a claim *checks* it (an :class:`Expectation` compared with the
computed value, raising :class:`ClaimError` when it fails) and *glues* it (MyST-NB ``glue``)
under its key, so that the prose pastes the value the notebook computed::

    ledger = Ledger(chapter=6)
    ledger.claim("mpc-entry", "the MPC enters Sigma from (0, 1, pi/2) and stays", entry,
                 between(4.0, 7.0), thesis="about 6 s", fmt="{:.1f}")

and the Markdown cell says ``... enters it after {glue:text}`mpc-entry` s``.  The claim and its
check are one call, so they cannot drift apart.  Values that are measured but not claimed
(solve times, wall times) go through :meth:`Ledger.value`: glued, not checked.  At the end of
a chapter :meth:`Ledger.table` displays the ledger and glues it (as ``ledger-table``) for the
reproduction report, with the counts per verdict (``ledger-counts`` and
``claims-<verdict>``).
"""

from __future__ import annotations

import html
import math
import numbers
import string
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

__all__ = [
    "Verdict",
    "COMPARES_WITH_THESIS",
    "NEEDS_NOTE",
    "MAX_QUOTE",
    "TWO_SIDED",
    "Expectation",
    "close",
    "between",
    "at_most",
    "at_least",
    "below",
    "above",
    "equals",
    "holds",
    "ClaimError",
    "Claim",
    "Ledger",
    "glue",
    "markdown_table",
    "HTMLTable",
]


class Verdict(StrEnum):
    """How a claim fares in this book, under the rules :meth:`Ledger.claim` enforces.

    ``reproduced``
        The thesis prints this value or statement (``thesis=``, quoted, with ``where=``), and
        the book's value meets it: the check accepts the thesis' value (``thesis_value=``) and
        is two-sided, so that a value that contradicts the thesis fails it.
    ``cross-checked``
        The book against an independent computation of its own (a closed form against a
        solver, a PWA law against its QP, DP against exhaustive search); the note names it.
    ``differs``
        The book computes something else than the thesis prints; the check excludes the
        thesis' value and the note says why.
    ``thesis slip``
        The printed statement is wrong (a typo, a sign, a derivation); the check excludes the
        printed value and the note gives the right one.
    ``beyond the thesis``
        A result the thesis does not state (an addition, a study, a check of the book's own).
    ``regression guard``
        A range fitted around the value the book computed, with no reference outside the
        book: it fails when a rerun moves the result, and says nothing more.
    """

    REPRODUCED = "reproduced"
    CROSS_CHECKED = "cross-checked"
    DIFFERS = "differs"
    SLIP = "thesis slip"
    BEYOND = "beyond the thesis"
    GUARD = "regression guard"


#: The verdicts that compare the book with a value the thesis prints (``thesis_value`` needed).
COMPARES_WITH_THESIS = frozenset({Verdict.REPRODUCED, Verdict.DIFFERS, Verdict.SLIP})
#: The verdicts that need a note: what differs, what was cross-checked, what is guarded.
NEEDS_NOTE = frozenset({Verdict.CROSS_CHECKED, Verdict.DIFFERS, Verdict.SLIP, Verdict.GUARD})
#: Longest thesis quote (characters): a quote is a phrase or a value, not a paragraph.
MAX_QUOTE = 240
#: Expectation kinds that bound the value on both sides (a ``reproduced`` check must be one).
TWO_SIDED = frozenset({"close", "between", "equals", "holds"})
_MISSING = object()


# ---------------------------------------------------------------------------------------------
# Expectations: the comparison a claim makes
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Expectation:
    """A comparison of a computed value with what is expected of it.

    Build one with :func:`close`, :func:`between`, :func:`at_most`, :func:`at_least`,
    :func:`below`, :func:`above`, :func:`equals` or :func:`holds`.  ``holds(value)`` says
    whether the value passes; ``text`` says, in words, what is checked.

    Attributes
    ----------
    kind : str
        Which comparison: the name of the function that built it.
    target : object, optional
        The value of ``close`` and ``equals``.
    low, high : float, optional
        The bounds of ``between``, ``at_least``/``above`` and ``at_most``/``below``.
    rel, abs : float, optional
        The tolerances of ``close``.
    """

    kind: str
    target: object = None
    low: float | None = None
    high: float | None = None
    rel: float | None = None
    abs: float | None = None

    def holds(self, value) -> bool:
        """Whether ``value`` meets the expectation (NaN never does).

        Parameters
        ----------
        value : object
            A number, or for ``equals`` and ``holds`` any value.

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            If a numerical expectation is handed a boolean or something that is not a real number (a
            string, an array of more than one entry).
        """
        if self.kind == "equals":
            return _equal(value, self.target)
        if self.kind == "holds":
            return value is True or (isinstance(value, np.bool_) and bool(value))
        x = _number(value)
        if math.isnan(x):
            return False
        if self.kind == "close":
            target = _number(self.target)
            tolerance = max(self.abs or 0.0, (self.rel or 0.0) * abs(target))
            return abs(x - target) <= tolerance
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        if self.kind == "between":
            return low <= x <= high
        if self.kind == "at_most":
            return x <= high
        if self.kind == "at_least":
            return x >= low
        if self.kind == "below":
            return x < high
        if self.kind == "above":
            return x > low
        raise ValueError(f"unknown expectation kind {self.kind!r}")

    @property
    def text(self) -> str:
        """The comparison in words, for the ledger table."""
        if self.kind == "equals":
            return f"= {_show(self.target)}"
        if self.kind == "holds":
            return "holds"
        if self.kind == "close":
            parts = []
            if self.rel:
                parts.append(f"{100 * self.rel:g} %")
            if self.abs:
                parts.append(f"{self.abs:g}")
            return f"{_show(self.target)} ± {' or '.join(parts)}"
        if self.kind == "between":
            return f"in [{_show(self.low)}, {_show(self.high)}]"
        symbol = {"at_most": "≤", "at_least": "≥", "below": "<", "above": ">"}[self.kind]
        bound = self.high if self.kind in ("at_most", "below") else self.low
        return f"{symbol} {_show(bound)}"


def _finite(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number; got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite; got {value}")
    return value


def close(target, rel: float | None = None, abs: float | None = None) -> Expectation:
    """``|value - target| <= max(abs, rel |target|)``.

    Parameters
    ----------
    target : float
        The expected value.
    rel : float, optional
        Relative tolerance.
    abs : float, optional
        Absolute tolerance; at least one of ``rel`` and ``abs`` is required.

    Returns
    -------
    Expectation

    Raises
    ------
    ValueError
        If ``target`` is not a finite real number, neither ``rel`` nor ``abs`` is given, or a given
        tolerance is negative or not finite.
    """
    target = _finite(target, "target")
    if rel is None and abs is None:
        raise ValueError("close needs a tolerance: give rel, abs or both")
    for name, tol in (("rel", rel), ("abs", abs)):
        if tol is not None and not (_finite(tol, name) >= 0):
            raise ValueError(f"{name} must be non-negative; got {tol}")
    return Expectation("close", target=target, rel=rel, abs=abs)


def between(low, high) -> Expectation:
    """``low <= value <= high``.

    Parameters
    ----------
    low, high : float
        Finite bounds, ``low <= high``.

    Returns
    -------
    Expectation

    Raises
    ------
    ValueError
        If ``low`` or ``high`` is not a finite real number, or ``low > high``.
    """
    low, high = _finite(low, "low"), _finite(high, "high")
    if low > high:
        raise ValueError(f"low must not exceed high; got [{low}, {high}]")
    return Expectation("between", low=low, high=high)


def at_most(bound) -> Expectation:
    """``value <= bound``.

    Parameters
    ----------
    bound : float
        A finite number.

    Returns
    -------
    Expectation

    Raises
    ------
    ValueError
        If ``bound`` is not a finite real number (booleans are refused).
    """
    return Expectation("at_most", high=_finite(bound, "bound"))


def at_least(bound) -> Expectation:
    """``value >= bound``.

    Parameters
    ----------
    bound : float
        A finite number.

    Returns
    -------
    Expectation

    Raises
    ------
    ValueError
        If ``bound`` is not a finite real number (booleans are refused).
    """
    return Expectation("at_least", low=_finite(bound, "bound"))


def below(bound) -> Expectation:
    """``value < bound``.

    Parameters
    ----------
    bound : float
        A finite number.

    Returns
    -------
    Expectation

    Raises
    ------
    ValueError
        If ``bound`` is not a finite real number (booleans are refused).
    """
    return Expectation("below", high=_finite(bound, "bound"))


def above(bound) -> Expectation:
    """``value > bound``.

    Parameters
    ----------
    bound : float
        A finite number.

    Returns
    -------
    Expectation

    Raises
    ------
    ValueError
        If ``bound`` is not a finite real number (booleans are refused).
    """
    return Expectation("above", low=_finite(bound, "bound"))


def equals(target) -> Expectation:
    """``value == target`` exactly (integers, strings, tuples, booleans, SymPy objects).

    Parameters
    ----------
    target : object
        The expected value.

    Returns
    -------
    Expectation
    """
    return Expectation("equals", target=target)


def holds() -> Expectation:
    """The value is ``True`` (a property that the notebook computed as a boolean).

    Returns
    -------
    Expectation
    """
    return Expectation("holds")


def _number(value) -> float:
    if isinstance(value, bool | np.bool_):
        raise ValueError("a numerical expectation needs a number, not a boolean (use holds())")
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    # Strings ("3", "inf") and arrays are not numbers, even where float() would take them.
    if not isinstance(value, numbers.Real):
        raise ValueError(f"a numerical expectation needs a real number; got {value!r}")
    return float(value)


def _kind(value) -> str:
    """The kind of a value for exact comparison: a boolean is not the number 1."""
    if isinstance(value, bool | np.bool_):
        return "bool"
    if isinstance(value, numbers.Number):
        return "number"
    return "other"


def _equal(value, target) -> bool:
    if _kind(value) != _kind(target):
        return False
    if _kind(value) == "number":
        return value == target
    if isinstance(value, np.ndarray) or isinstance(target, np.ndarray):
        # same shape and the same entries: no broadcasting of [1, 1, 1] against [1]
        left, right = np.asarray(value), np.asarray(target)
        return left.shape == right.shape and left.size > 0 and bool(np.all(left == right))
    if isinstance(value, list | tuple) and isinstance(target, list | tuple):
        return len(value) == len(target) and all(
            _equal(a, b) for a, b in zip(value, target, strict=True))
    try:
        result = value == target
    except Exception:  # noqa: BLE001 - an incomparable pair is simply unequal
        return False
    if isinstance(result, np.ndarray):
        return False
    return bool(result)


def _show(value) -> str:
    if isinstance(value, float | np.floating):
        return f"{float(value):.6g}"
    return str(value)


# ---------------------------------------------------------------------------------------------
# Claims and the ledger
# ---------------------------------------------------------------------------------------------


class ClaimError(AssertionError):
    """A recorded claim failed its check: the computation no longer gives what the book says."""


@dataclass(frozen=True)
class Claim:
    """One quantitative statement of the thesis (or of the book) and its check.

    Attributes
    ----------
    chapter : int
        The thesis chapter.
    key : str
        The glue key under which ``shown`` is pasted into the prose.
    statement : str
        What is claimed, in words (plain text; it goes into HTML tables).
    thesis : str
        The thesis' value or statement, quoted ("" where the thesis says nothing).
    where : str, default ""
        Where the thesis prints it: page, equation, table or figure ("" without a quote).
    value : object
        The book's computed value.
    expectation : Expectation
        The comparison that was checked.
    verdict : Verdict
    note : str
        What differs, what was cross-checked or guarded, and why.
    shown : str
        ``value`` as the prose shows it (formatted by ``fmt``).
    thesis_value : object, optional
        The thesis' value in the terms of ``value`` (``None`` where no comparison is made).
    """

    chapter: int
    key: str
    statement: str
    thesis: str
    value: object = field(repr=False)
    expectation: Expectation
    verdict: Verdict
    note: str
    shown: str
    where: str = ""
    thesis_value: object = field(default=None, repr=False)


class Ledger:
    """The claims of one chapter: recorded, checked and glued in one call each.

    Parameters
    ----------
    chapter : int
        The thesis chapter the notebook reproduces.
    glue : bool or None, optional
        Glue every value for MyST-NB; ``None`` (default) glues when running inside an IPython
        kernel, so that the library also works in plain scripts and tests.

    Raises
    ------
    ValueError
        If ``chapter`` is not a positive integer.

    Examples
    --------
    >>> ledger = Ledger(chapter=1, glue=False)
    >>> ledger.claim("circle", "circumference of the unit circle", 6.283185,
    ...              close(6.2832, abs=1e-4), verdict="reproduced", thesis="2 pi = 6.2832",
    ...              where="p. 1", thesis_value=6.2832)
    >>> ledger.claim("square", "area of the unit square", 2.0, equals(1.0),
    ...              verdict="beyond the thesis")
    Traceback (most recent call last):
    ...
    thesislib.book.report.ClaimError: ...
    """

    def __init__(self, chapter: int, glue: bool | None = None):
        if isinstance(chapter, bool) or not isinstance(chapter, int) or chapter < 1:
            raise ValueError(f"chapter must be a positive integer; got {chapter!r}")
        self.chapter = chapter
        self._glue = _in_kernel() if glue is None else bool(glue)
        self.claims: list[Claim] = []
        self._keys: set[str] = set()
        self._started = time.perf_counter()

    @property
    def elapsed(self) -> float:
        """Seconds since the ledger was created (at the top of a notebook: its run time)."""
        return time.perf_counter() - self._started

    def claim(self, key: str, statement: str, value, expect: Expectation, *,
              verdict: Verdict | str, thesis: str = "", where: str = "",
              thesis_value=_MISSING, note: str = "", fmt=None) -> None:
        """Record, check and glue one claim, under the rules of its verdict.

        Returns nothing, so that a claim at the end of a notebook cell adds no output to it
        (a figure cell must display its figure only).

        The rules (each broken one is a ``ValueError`` that names it):

        * every verdict is given explicitly; there is no default;
        * a quote (``thesis``) is short (at most :data:`MAX_QUOTE` characters) and says where
          it is printed (``where``);
        * ``reproduced``, ``differs`` and ``thesis slip`` compare with the thesis: they need the
          quote, its place and the thesis' value in the terms of ``value`` (``thesis_value``);
          a ``reproduced`` check accepts ``thesis_value`` and is two-sided (:data:`TWO_SIDED`),
          a ``differs`` or ``thesis slip`` check rejects it;
        * ``cross-checked``, ``differs``, ``thesis slip`` and ``regression guard`` need a note;
        * ``fmt`` formats the value and must depend on it (a format string without a field, or
          a callable that shows two different values alike, is refused).

        Parameters
        ----------
        key : str
            Glue key, lower case with dashes; unique in the notebook.
        statement : str
            The claim in words, as the ledger table shows it.
        value : object
            The computed value.
        expect : Expectation
            What the value must satisfy.
        verdict : Verdict or str
            How the result relates to the thesis (see :class:`Verdict`).
        thesis : str, default ""
            What the thesis prints, quoted verbatim (an ellipsis "..." may join two fragments).
        where : str, default ""
            Where the thesis prints it ("p. 89", "(6.9)", "Table 4.1", "Figure 6.3").
        thesis_value : object, optional
            The thesis' value in the terms of ``value`` (a number, a boolean, a string).
        note : str, default ""
            What differs, what independent computation was compared, what is guarded.
        fmt : str or callable, optional
            Formats the value for the prose and the table: a format string such as
            ``"{:.2f}"`` or a callable returning a string (default: six significant digits).

        Raises
        ------
        ClaimError
            When ``value`` fails ``expect``: the message names the claim, the value and what
            was expected.
        ValueError
            For a malformed claim: a duplicate or malformed key, an empty statement, an
            unknown verdict, or a broken rule of the verdict (listed above).
        """
        self._check_key(key)
        if not isinstance(statement, str) or not statement.strip():
            raise ValueError("statement must say what is claimed (a non-empty string)")
        if not isinstance(expect, Expectation):
            raise ValueError(f"expect must be an Expectation (close, between, ...); got {expect!r}")
        try:
            verdict = Verdict(verdict)
        except ValueError:
            raise ValueError(f"verdict must be one of {[v.value for v in Verdict]}; "
                             f"got {verdict!r}") from None
        for name, text in (("thesis", thesis), ("where", where), ("note", note)):
            if not isinstance(text, str):
                raise ValueError(f"{name} must be a string; got {text!r}")
        thesis, where = thesis.strip(), where.strip()
        if len(thesis) > MAX_QUOTE:
            raise ValueError(f"claim {key!r}: thesis must be a short quote (at most {MAX_QUOTE} "
                             f"characters); got {len(thesis)}")
        if thesis and not where:
            raise ValueError(f"claim {key!r}: a thesis quote needs where= (page, equation, "
                             f"table or figure)")
        if where and not thesis:
            raise ValueError(f"claim {key!r}: where= is given but thesis= is empty")
        if verdict in NEEDS_NOTE and not note.strip():
            raise ValueError(f"claim {key!r}: a claim with verdict {verdict.value!r} needs a "
                             f"note saying why")
        value = _plain(value)
        if verdict in COMPARES_WITH_THESIS:
            if not thesis:
                raise ValueError(f"claim {key!r}: verdict {verdict.value!r} needs the thesis' "
                                 f"statement (thesis=) and its place (where=)")
            if thesis_value is _MISSING:
                raise ValueError(f"claim {key!r}: verdict {verdict.value!r} needs "
                                 f"thesis_value=, the thesis' value in the terms of value")
            thesis_value = _plain(thesis_value)
            if expect.kind not in ("equals", "holds"):
                if (isinstance(thesis_value, bool) or not isinstance(thesis_value, numbers.Real)
                        or not math.isfinite(thesis_value)):
                    raise ValueError(f"claim {key!r}: a numerical check needs a finite number as "
                                     f"thesis_value; got {thesis_value!r}")
            elif thesis_value is None:
                raise ValueError(f"claim {key!r}: thesis_value must say what the thesis "
                                 f"states (not None)")
            accepts = _accepts(expect, thesis_value)
            if verdict is Verdict.REPRODUCED:
                if expect.kind not in TWO_SIDED:
                    raise ValueError(f"claim {key!r}: a 'reproduced' check must be two-sided "
                                     f"(close, between, equals, holds); got {expect.kind}")
                width = _width(expect)
                if thesis_value not in (0, 0.0) and width is not None and \
                        width > abs(float(thesis_value)):
                    raise ValueError(f"claim {key!r}: a 'reproduced' check as wide as "
                                     f"{expect.text} admits values that contradict the thesis' "
                                     f"{thesis_value!r}: keep its width within the thesis' value")
                if not accepts:
                    raise ValueError(f"claim {key!r}: the check ({expect.text}) rejects the "
                                     f"thesis' value {thesis_value!r}: not 'reproduced'")
            elif accepts:
                raise ValueError(f"claim {key!r}: the check ({expect.text}) accepts the thesis' "
                                 f"value {thesis_value!r}: a {verdict.value!r} check must "
                                 f"exclude it")
        elif thesis_value is _MISSING:
            thesis_value = None
        else:
            thesis_value = _plain(thesis_value)
        _check_format(key, value, fmt)
        shown = _format(value, fmt)
        if not expect.holds(value):
            raise ClaimError(f"claim {key!r} of chapter {self.chapter} failed: {statement}: "
                             f"computed {shown} ({value!r}), expected {expect.text}")
        self._keys.add(key)
        record = Claim(self.chapter, key, statement, thesis, value, expect, verdict, note, shown,
                       where, thesis_value)
        self.claims.append(record)
        if self._glue:
            glue(key, shown)

    def value(self, key: str, value, fmt=None) -> None:
        """Glue a measured value that is not a claim (a solve time, a wall time).

        Such values change from run to run; the prose may show them, the ledger does not
        check them.  Returns nothing (see :meth:`claim`).

        Parameters
        ----------
        key : str
            Glue key, unique in the notebook.
        value : object
            The measured value.
        fmt : str or callable, optional
            As in :meth:`claim`.

        Raises
        ------
        ValueError
            If ``key`` is empty, holds ``:`` or white space, is already used in this chapter or is
            reserved (``ledger-...``, ``claims-...``), or if the value is glued and ``fmt`` cannot
            format it.
        """
        self._check_key(key)
        value = _plain(value)
        self._keys.add(key)
        if self._glue:
            glue(key, _format(value, fmt))

    def counts(self) -> dict:
        """The number of claims of every verdict (zeros included).

        Returns
        -------
        dict of str to int
        """
        counts = {v: 0 for v in Verdict}
        for c in self.claims:
            counts[c.verdict] += 1
        return counts

    def table(self) -> HTMLTable:
        """The ledger as a table (displayable in a notebook; HTML and Markdown).

        Also glues it as ``ledger-table``, the counts as ``ledger-counts`` and each count as
        ``claims-<verdict>`` (spaces as dashes), for the reproduction report.

        Returns
        -------
        HTMLTable

        Raises
        ------
        ValueError
            If the ledger holds no claim yet.
        """
        if not self.claims:
            raise ValueError("the ledger holds no claim yet")
        rows = [[c.key, c.statement, c.thesis or "—", c.where or "—", c.shown,
                 c.expectation.text, c.verdict.value + (f": {c.note}" if c.note else "")]
                for c in self.claims]
        table = HTMLTable(["key", "claim", "thesis", "where", "book", "check", "verdict"], rows,
                          caption=f"Claims ledger of Chapter {self.chapter}: "
                                  f"{len(self.claims)} claims, each checked when recorded.")
        counts = self.counts()
        summary = HTMLTable(["chapter"] + [v.value for v in Verdict] + ["total"],
                            [[str(self.chapter)] + [str(counts[v]) for v in Verdict]
                             + [str(len(self.claims))]])
        if self._glue:
            glue("ledger-table", table)
            glue("ledger-counts", summary)
            for verdict, count in counts.items():
                glue("claims-" + verdict.value.replace(" ", "-"), str(count))
            glue("claims-total", str(len(self.claims)))
        return table

    def _check_key(self, key) -> None:
        if (not isinstance(key, str) or not key or ":" in key or key.strip() != key
                or any(ch.isspace() for ch in key)):
            raise ValueError(f"key must be a non-empty string without ':' or white space; "
                             f"got {key!r}")
        if key in self._keys or key.startswith(("ledger-", "claims-")):
            raise ValueError(f"key {key!r} is already used in this chapter (or reserved)")


def _plain(value):
    """NumPy scalars to Python ones (glued text must not read ``np.float64(...)``)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.item()
    return value


def _accepts(expect: Expectation, value) -> bool:
    """Whether ``expect`` accepts ``value``; a value of the wrong kind is not accepted."""
    try:
        return expect.holds(value)
    except ValueError:
        return False


def _width(expect: Expectation) -> float | None:
    """The width of the values a numerical check admits (None for exact checks)."""
    if expect.kind == "between" and expect.low is not None and expect.high is not None:
        return expect.high - expect.low
    if expect.kind == "close":
        target = abs(float(expect.target))   # type: ignore[arg-type]
        return 2 * max(expect.abs or 0.0, (expect.rel or 0.0) * target)
    return None


def _perturbed(value):
    """A value unlike ``value`` of the same kind, to see whether a format depends on it."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, numbers.Integral):
        return int(value) * 7 + 13
    if isinstance(value, numbers.Real):
        x = float(value)
        return 1e3 if not math.isfinite(x) else x * 7.0 + 13.0 * max(1.0, abs(x))
    if isinstance(value, str):
        return value + "-other"
    return None


def _check_format(key: str, value, fmt) -> None:
    """Refuse a ``fmt`` that replaces the value instead of formatting it."""
    if fmt is None:
        return
    if isinstance(fmt, str):
        fields = [name for _, name, _, _ in string.Formatter().parse(fmt) if name is not None]
        if not fields:
            raise ValueError(f"claim {key!r}: fmt {fmt!r} has no replacement field; it would "
                             f"show the same text whatever the value")
        show = fmt.format
    elif callable(fmt):
        show = fmt
    else:
        raise ValueError(f"claim {key!r}: fmt must be a format string or a callable; got {fmt!r}")
    other = _perturbed(value)
    if other is None:
        return
    try:
        same = str(show(other)) == str(show(value))
    except Exception:  # noqa: BLE001 - a format that cannot take the other value depends on it
        return
    if same:
        raise ValueError(f"claim {key!r}: fmt shows {value!r} and {other!r} alike; it must "
                         f"format the value, not replace it")


def _format(value, fmt) -> str:
    if fmt is None:
        return _show(value)
    if callable(fmt):
        return str(fmt(value))
    try:
        return fmt.format(value)
    except (ValueError, TypeError) as error:
        raise ValueError(f"fmt {fmt!r} cannot format {value!r}: {error}") from None


def _in_kernel() -> bool:
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython is a dependency of the book
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def glue(key: str, value) -> None:
    """Glue ``value`` under ``key`` for MyST-NB without displaying it (no-op outside a kernel).

    Parameters
    ----------
    key : str
        The glue key, cited in Markdown as ``{glue:text}`key```.
    value : object
        What to glue (a formatted string, a table, a figure).
    """
    if not _in_kernel():
        return
    from myst_nb import glue as myst_glue

    myst_glue(key, value, display=False)


# ---------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------


class HTMLTable:
    """A table that renders as HTML in the book (also pasted across pages) and as Markdown.

    Cells are plain text (escaped for HTML).

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequence
        One entry per header in every row.
    caption : str, default ""

    Raises
    ------
    ValueError
        If a row does not have one entry per header.
    """

    def __init__(self, headers: Sequence[str], rows: Sequence[Sequence], caption: str = ""):
        self.headers = [str(h) for h in headers]
        self.rows = [[str(cell) for cell in row] for row in rows]
        if any(len(row) != len(self.headers) for row in self.rows):
            raise ValueError("every row must have one entry per header")
        self.caption = caption

    def _repr_html_(self) -> str:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self.headers)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
                       for row in self.rows)
        caption = f"<caption>{html.escape(self.caption)}</caption>" if self.caption else ""
        return (f'<table class="table ledger">{caption}<thead><tr>{head}</tr></thead>'
                f"<tbody>{body}</tbody></table>")

    def _repr_markdown_(self) -> str:
        return markdown_table(self.headers, self.rows)

    def __repr__(self) -> str:
        return self._repr_markdown_()


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence], formats=None) -> str:
    """A Markdown table; display it in a notebook with ``IPython.display.Markdown``.

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequence
        One entry per header in every row; ``None`` is an empty cell and pipes are escaped.
    formats : dict of int to str, optional
        Maps a column index to a format string such as ``"{:.3f}"`` for its non-string cells.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If a row does not have one entry per header.
    """
    headers = [str(h) for h in headers]
    if any(len(row) != len(headers) for row in rows):
        raise ValueError("every row must have one entry per header")
    formats = formats or {}

    def cell(j, value):
        if j in formats and value is not None and not isinstance(value, str):
            return formats[j].format(value)
        text = "" if value is None else str(value)
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(j, v) for j, v in enumerate(row)) + " |" for row in rows]
    return "\n".join(lines)
