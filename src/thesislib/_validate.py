"""Argument checks shared by the public functions of thesislib.

Each helper either returns the argument converted (a float, an int, a NumPy array) or raises
``ValueError`` with a message that names the argument and says what is expected, so that a
wrong argument never surfaces as a ``TypeError`` deep in NumPy, CasADi or a solver.
"""

from __future__ import annotations

import math
import numbers
import reprlib

import numpy as np

__all__ = [
    "short",
    "real_number",
    "positive_number",
    "nonnegative_number",
    "positive_integer",
    "nonnegative_integer",
    "real_array",
    "steps_of",
    "seed",
    "callable_or_none",
]


def short(value) -> str:
    """A short representation of an argument for an error message."""
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"an array of shape {value.shape}"
    return reprlib.repr(value)


def real_number(value, name: str, finite: bool = True) -> float:
    """``value`` as a float; booleans, complex numbers, strings and None are refused."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number; got {short(value)}")
    value = float(value)
    if math.isnan(value) or (finite and not math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number; got {short(value)}")
    return value


def positive_number(value, name: str) -> float:
    """A finite float ``> 0``."""
    value = real_number(value, name)
    if value <= 0:
        raise ValueError(f"{name} must be positive; got {short(value)}")
    return value


def nonnegative_number(value, name: str) -> float:
    """A finite float ``>= 0``."""
    value = real_number(value, name)
    if value < 0:
        raise ValueError(f"{name} must be non-negative; got {short(value)}")
    return value


def positive_integer(value, name: str) -> int:
    """An int ``>= 1`` (an integral float such as ``3.0`` is accepted)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a positive integer; got {short(value)}")
    if isinstance(value, numbers.Integral):
        integer = int(value)
    else:
        number = float(value)
        if not math.isfinite(number) or int(number) != number:
            raise ValueError(f"{name} must be a positive integer; got {short(value)}")
        integer = int(number)
    if integer < 1:
        raise ValueError(f"{name} must be a positive integer; got {short(value)}")
    return integer


def nonnegative_integer(value, name: str) -> int:
    """An int ``>= 0``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a non-negative integer; got {short(value)}")
    if isinstance(value, numbers.Integral):
        integer = int(value)
    else:
        number = float(value)
        if not math.isfinite(number) or int(number) != number:
            raise ValueError(f"{name} must be a non-negative integer; got {short(value)}")
        integer = int(number)
    if integer < 0:
        raise ValueError(f"{name} must be a non-negative integer; got {short(value)}")
    return integer


def real_array(value, name: str, shape: tuple | None = None, finite: bool = True,
               ndim: int | None = None) -> np.ndarray:
    """``value`` as a float array of real numbers (no complex, no strings, no objects).

    ``shape`` fixes the shape (``None`` entries match any length), ``ndim`` only the number of
    dimensions; ``finite`` refuses NaN and infinity.
    """
    try:
        array = np.asarray(value)
    except Exception:  # noqa: BLE001 - ragged or otherwise unconvertible input
        raise ValueError(f"{name} must be an array of real numbers; got {short(value)}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be an array of real numbers; got {short(value)}")
    array = array.astype(float)
    if ndim is not None and array.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s); got shape {array.shape}")
    if shape is not None:
        if array.ndim != len(shape) or any(s is not None and s != a for s, a in
                                           zip(shape, array.shape, strict=True)):
            expected = "(" + ", ".join("K" if s is None else str(s) for s in shape) + \
                ("," if len(shape) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {expected}; got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (no NaN or infinity); got {short(value)}")
    if not finite and np.any(np.isnan(array)):
        raise ValueError(f"{name} must not contain NaN; got {short(value)}")
    return array


def steps_of(duration, unit, name: str = "t_final", unit_name: str = "delta") -> int:
    """``round(duration / unit)`` when ``duration`` is a positive whole multiple of ``unit``.

    The one horizon check of the library's loops: a run of ``t_final`` seconds with samples
    ``delta`` apart has ``steps_of(t_final, delta)`` intervals.
    """
    unit = positive_number(unit, unit_name)
    duration = positive_number(duration, name)
    count = round(duration / unit)
    if count < 1 or abs(count * unit - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"{name}={duration} must be a positive multiple of {unit_name}={unit}")
    return int(count)


def seed(value, name: str = "seed") -> int:
    """A seed for ``numpy.random.default_rng``: a non-negative integer."""
    return nonnegative_integer(value, name)


def callable_or_none(value, name: str):
    """``value`` if it is callable or None."""
    if value is not None and not callable(value):
        raise ValueError(f"{name} must be callable (or None); got {short(value)}")
    return value
