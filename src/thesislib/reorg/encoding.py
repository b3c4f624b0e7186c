"""Bit sets and base-k numerals: the encodings of the dynamic programme (Section 8.4).

A set ``S`` of targets is held in an integer, bit ``j`` set for target ``j`` (Section 8.4.2);
a sequence ``V`` of speed indices is a base-k numeral, most significant digit first (Section
8.4.1, Example 5).  Algorithms 1-4 split the last digit off a numeral (``V DIV k``,
``V MOD k``) and a target off a set (``S \\ {j}``).
"""

from __future__ import annotations

import math

from .._validate import nonnegative_integer, positive_integer, short

__all__ = [
    "set_bits",
    "bits_to_set",
    "encode_sequence",
    "decode_sequence",
    "split_sequence",
]


def set_bits(elements) -> int:
    """The bit set of a collection of non-negative integers (bit ``j`` set for element ``j``).

    Parameters
    ----------
    elements : iterable of int
        Non-negative integers.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If ``elements`` is not a collection or holds something other than a non-negative
        integer.
    """
    try:
        elements = list(elements)
    except TypeError:
        raise ValueError(f"elements must be a collection of integers; got {short(elements)}") from None
    value = 0
    for j in elements:
        value |= 1 << nonnegative_integer(j, "set elements")
    return value


def bits_to_set(value: int) -> list[int]:
    """The elements of a bit set, in increasing order.

    Parameters
    ----------
    value : int
        A non-negative bit set.

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        If ``value`` is not a non-negative integer.
    """
    value = nonnegative_integer(value, "value")
    return [j for j in range(value.bit_length()) if value >> j & 1]


def encode_sequence(digits, base: int) -> int:
    """A sequence of digits in ``range(base)`` as a base-``base`` numeral (Example 5).

    Parameters
    ----------
    digits : sequence of int
        The sequence, most significant digit first.
    base : int
        At least 1 (with one speed every digit is 0, and so is the numeral).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If ``base`` is not a positive integer or a digit is not an integer in ``range(base)``.
    """
    base = _base(base)
    try:
        digits = list(digits)
    except TypeError:
        raise ValueError(f"digits must be a sequence of integers; got {short(digits)}") from None
    value = 0
    for d in digits:
        d = nonnegative_integer(d, "digits")
        if d >= base:
            raise ValueError(f"digits must lie in range({base}); got {d}")
        value = value * base + d
    return value


def decode_sequence(value: int, length: int, base: int) -> list[int]:
    """Inverse of :func:`encode_sequence` for a sequence of ``length`` digits.

    Parameters
    ----------
    value : int
        A numeral below ``base ** length``.
    length : int
        Number of digits.
    base : int
        At least 1 (with one speed every digit is 0, and so is the numeral).

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        If ``base`` is not a positive integer, or ``value`` is negative or not below
        ``base ** length`` (it would need more than ``length`` digits: the leading ones would
        be lost).
    """
    value = nonnegative_integer(value, "value")
    length, base = nonnegative_integer(length, "length"), _base(base)
    too_long = base > 1 and value.bit_length() > length * math.log2(base) + 1
    if too_long or value >= base**length:
        raise ValueError(f"value must be below base ** length = {base}**{length} = "
                         f"{base**length} to have {length} digits; got {value}")
    digits = []
    for _ in range(length):
        value, d = divmod(value, base)
        digits.append(d)
    return digits[::-1]


def split_sequence(value: int, base: int) -> tuple[int, int]:
    """Split the last digit off a sequence numeral (V DIV k, V MOD k).

    Parameters
    ----------
    value : int
        A numeral of :func:`encode_sequence`.
    base : int
        At least 1 (with one speed every digit is 0, and so is the numeral).

    Returns
    -------
    (int, int)
        The sequence without its last digit, and the last digit.

    Raises
    ------
    ValueError
        If ``value`` is not a non-negative integer or ``base`` not a positive one.
    """
    return divmod(nonnegative_integer(value, "value"), _base(base))


def _base(base) -> int:
    # base 1 is the numeral of one speed: every digit is 0, the numeral 0
    return positive_integer(base, "base")

