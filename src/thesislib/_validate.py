"""Argument checks shared by the public functions of thesislib.

Each helper either returns the argument converted (a float, an int, a NumPy array) or raises
``ValueError`` with a message that names the argument and says what is expected, so that a
wrong argument never surfaces as a ``TypeError`` deep in NumPy, CasADi or a solver.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import reprlib
from typing import Any

import casadi as ca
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
    ``delta`` apart has ``steps_of(t_final, delta)`` intervals.  More than :data:`MAX_STEPS`
    intervals is refused: a loop that long would look like a hang.
    """
    unit = positive_number(unit, unit_name)
    duration = positive_number(duration, name)
    if duration / unit > MAX_STEPS:
        raise ValueError(f"{name}={duration} is {duration / unit:.3g} intervals of "
                         f"{unit_name}={unit}, more than {MAX_STEPS:.0e}: a loop that long would "
                         f"look like a hang; shorten {name} or lengthen {unit_name}")
    count = round(duration / unit)
    if count < 1 or abs(count * unit - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"{name}={duration} must be a positive multiple of {unit_name}={unit}")
    return int(count)


#: The most sampling intervals a loop of the library runs (:func:`steps_of`).
MAX_STEPS = 10_000_000


def seed(value, name: str = "seed") -> int:
    """A seed for ``numpy.random.default_rng``: a non-negative integer."""
    return nonnegative_integer(value, name)


def callable_or_none(value, name: str):
    """``value`` if it is callable or None."""
    if value is not None and not callable(value):
        raise ValueError(f"{name} must be callable (or None); got {short(value)}")
    return value


def check_law(law, name: str, signature: str, arguments: tuple, size: int | None,
              scalar: bool = False):
    """Call ``law(*arguments)`` (CasADi symbols) once and check what it returns.

    A law of the library's ``ops`` convention takes the module it computes with as its last
    argument (``numpy`` or ``casadi``).  A wrong signature is a ``TypeError`` that says so; a
    result that is not a number or CasADi expression, or has other than ``size`` entries
    (``None``: any), a ``ValueError`` naming ``name``.

    Returns
    -------
    casadi.SX
        The result as one column.
    """
    try:
        value = law(*arguments)
    except TypeError as error:
        raise TypeError(f"{name} must be callable as {signature}, where ops is the module it "
                        f"computes with (numpy or casadi: the library's ops convention); called "
                        f"with CasADi symbols it raised TypeError: {error}") from error
    kind = "one number" if scalar else ("a number, a sequence of numbers or a vector"
                                        if size is None else f"{size} numbers")
    column: Any
    try:
        if isinstance(value, list | tuple):
            if scalar:
                raise TypeError
            column = ca.vertcat(*[v if isinstance(v, ca.SX | ca.MX) else ca.SX(v)
                                  for v in value])   # type: ignore[arg-type]
        elif isinstance(value, ca.SX | ca.MX):
            column = value
        elif isinstance(value, numbers.Real | np.ndarray | np.generic | ca.DM) and not isinstance(
                value, bool):
            column = ca.SX(ca.DM(np.asarray(value, dtype=float)))
        else:
            raise TypeError
    except (TypeError, NotImplementedError, RuntimeError):
        raise ValueError(f"{name} ({signature}) must return {kind} (floats or CasADi "
                         f"expressions); got {short(value)}") from None
    if column.shape[1] != 1 and column.shape[0] != 1:
        raise ValueError(f"{name} ({signature}) must return {kind}; got a matrix of shape "
                         f"{column.shape}")
    entries = column.numel()
    if (scalar and entries != 1) or (size is not None and entries != size):
        raise ValueError(f"{name} ({signature}) must return {kind}; got {entries}")
    return ca.vec(column)


def law_output(value, name: str, size: int) -> np.ndarray:
    """What a NumPy law returned, as ``size`` finite floats, or a ValueError naming the law."""
    try:
        array = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must return {size} numbers; got {short(value)}") from None
    if array.shape != (size,):
        raise ValueError(f"{name} must return {size} numbers; got {array.size}: {short(value)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} returned a value that is not finite: {array.tolist()}")
    return array


def speed_pairs(v, w, v_name: str, w_name: str) -> tuple[np.ndarray, np.ndarray]:
    """Two reference speeds (linear and angular), scalars or 1-D arrays of one shape, as 1-D
    float arrays; ``ValueError`` naming both otherwise."""
    v_array = np.atleast_1d(real_array(v, v_name)).astype(float)
    w_array = np.atleast_1d(real_array(w, w_name)).astype(float)
    if v_array.shape != w_array.shape or v_array.ndim != 1:
        raise ValueError(f"{v_name} and {w_name} must be scalars or 1-D arrays of one shape; "
                         f"got {v_array.shape} and {w_array.shape}")
    return v_array, w_array


def same_option(built, value) -> bool:
    """Whether an option given beside a prebuilt object equals the one it was built with:
    None only equals None, a boolean only an equal boolean, strings exactly, numbers and arrays
    within 1e-12 (relative and absolute), dataclasses (a design) field by field by these rules,
    anything else by ``==``."""
    if built is None or value is None:
        return built is value
    if isinstance(built, bool | np.bool_) or isinstance(value, bool | np.bool_):
        return (isinstance(built, bool | np.bool_) and isinstance(value, bool | np.bool_)
                and bool(built) == bool(value))
    if isinstance(built, str) or isinstance(value, str):
        return built == value
    if dataclasses.is_dataclass(built) or dataclasses.is_dataclass(value):
        return (type(built) is type(value)
                and all(same_option(getattr(built, f.name), getattr(value, f.name))
                        for f in dataclasses.fields(built)))
    try:
        first, second = np.asarray(built, dtype=float), np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return bool(built == value)
    return first.shape == second.shape and bool(np.allclose(first, second, rtol=1e-12,
                                                            atol=1e-12))


def check_prebuilt(given: dict, built: dict, prebuilt: str) -> None:
    """The one check of "a prebuilt object or the options to build it": every option in
    ``given`` must be one the prebuilt object records in ``built`` and equal to it
    (:func:`same_option`), otherwise a ValueError names the option and both values."""
    for name, value in given.items():
        if name not in built:
            raise ValueError(f"{name!r} is not an option the prebuilt {prebuilt} records; pass "
                             "it to the constructor instead")
        if not same_option(built[name], value):
            raise ValueError(f"{name}={value!r} contradicts the prebuilt {prebuilt}, built with "
                             f"{name}={built[name]!r}; pass one or the other")
