"""Costs and terminal sets of the sampled-data MPC (4.2), for any vehicle model.

:func:`quadratic_cost` and :func:`quadratic_terminal_cost` build the usual ``L`` and ``W``;
:class:`BoxTerminalSet` is a box S; :class:`TerminalSet` is what
:class:`~thesislib.mpc.SampledDataMPC` needs of any S.  All follow the library's ``ops``
convention: ``cost(q, u, ops)``, ``cost(q, ops)``, with ``ops`` the module (``numpy`` or
``casadi``) to compute with.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from .._validate import real_array, short
from ..geometry import wrap_angle

__all__ = [
    "TerminalSet",
    "BoxTerminalSet",
    "quadratic_cost",
    "quadratic_terminal_cost",
]


@runtime_checkable
class TerminalSet(Protocol):
    """What :class:`SampledDataMPC` needs of a terminal set S.

    ``constraint(q)`` is a CasADi expression (scalar or vector) that is ``<= 0`` exactly on S;
    ``violation(q)`` is zero in S and positive outside; ``contains(q)`` says whether ``q`` is in
    S.
    """

    def constraint(self, q):
        """A CasADi expression (scalar or vector) that is ``<= 0`` exactly on S.

        Parameters
        ----------
        q : array_like or casadi expression, shape (n,)
            State.

        Returns
        -------
        casadi.MX or casadi.SX
        """
        ...

    def violation(self, q) -> float:
        """Zero in S, positive outside.

        Parameters
        ----------
        q : array_like, shape (n,)
            State.

        Returns
        -------
        float
        """
        ...

    def contains(self, q) -> bool:
        """Whether ``q`` lies in S.

        Parameters
        ----------
        q : array_like, shape (n,)
            State.

        Returns
        -------
        bool
        """
        ...


@dataclass(frozen=True)
class BoxTerminalSet:
    """A box terminal set ``|q_i - centre_i| <= half_widths_i`` (``inf`` leaves a state free).

    Parameters
    ----------
    centre : sequence of float
        The centre of the box, one entry per state.
    half_widths : sequence of float
        Positive half-widths, ``inf`` for an unconstrained state.
    angles : tuple of int
        States that are angles: their difference to the centre is wrapped to ``(-pi, pi]``.
    """

    centre: tuple
    half_widths: tuple
    angles: tuple = ()

    def __post_init__(self):
        centre = real_array(self.centre, "centre", ndim=1)
        widths = real_array(self.half_widths, "half_widths", shape=(len(centre),), finite=False)
        if np.any(widths <= 0):
            raise ValueError(f"half_widths must be positive; got {self.half_widths}")
        object.__setattr__(self, "angles", _angle_indices(self.angles, len(centre)))
        object.__setattr__(self, "centre", tuple(centre.tolist()))
        object.__setattr__(self, "half_widths", tuple(widths.tolist()))

    def _offsets(self, q, ops):
        out = []
        for i, (c, w) in enumerate(zip(self.centre, self.half_widths, strict=True)):
            if math.isinf(w):
                continue
            d = q[i] - c
            if i in self.angles:
                d = ca.atan2(ca.sin(d), ca.cos(d)) if ops is ca else wrap_angle(float(d))
            out.append((d, w))
        return out

    def constraint(self, q):
        """``(d_i / w_i)^2 - 1 <= 0`` for every bounded state, ``d = q - centre``.

        Parameters
        ----------
        q : array_like or casadi expression, shape (n,)
            State.

        Returns
        -------
        casadi.MX or casadi.SX
            One entry per bounded state.
        """
        rows = [(d / w) ** 2 - 1 for d, w in self._offsets(q, ca)]
        return ca.vertcat(*rows) if rows else ca.DM.zeros(1)

    def violation(self, q) -> float:
        """The largest ``|d_i| - w_i`` over the bounded states (zero inside).

        Parameters
        ----------
        q : array_like, shape (n,)
            State; angles are wrapped before the test.

        Returns
        -------
        float

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite (NaN is in no set).
        """
        q = real_array(q, "q", shape=(len(self.centre),))
        worst = max((abs(d) - w for d, w in self._offsets(q, np)), default=0.0)
        return max(0.0, float(worst))

    def contains(self, q) -> bool:
        """Whether ``q`` lies in the box.

        Parameters
        ----------
        q : array_like, shape (n,)
            State; angles are wrapped before the test.

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite (NaN is in no set).
        """
        return self.violation(q) <= 0.0


def quadratic_cost(Q, R, q_ref=None, u_ref=None, angles=()) -> Callable:
    """A running cost ``(q - q_ref)' Q (q - q_ref) + (u - u_ref)' R (u - u_ref)``.

    Parameters
    ----------
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive semidefinite control weight.
    q_ref, u_ref : array_like, optional
        The references (default zero).
    angles : tuple of int
        States that are angles: their error is wrapped (``atan2(sin, cos)``) so that a turn by
        ``2 pi`` costs nothing.

    Returns
    -------
    callable
        ``cost(q, u, ops)`` in the library's ``ops`` convention.

    Examples
    --------
    >>> import numpy as np
    >>> L = quadratic_cost(np.eye(3), 0.1 * np.eye(2))
    >>> float(L(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0]), np))
    1.1
    """
    Q, R = _weight(Q, "Q"), _weight(R, "R")
    q_ref = np.zeros(len(Q)) if q_ref is None else real_array(q_ref, "q_ref", shape=(len(Q),))
    u_ref = np.zeros(len(R)) if u_ref is None else real_array(u_ref, "u_ref", shape=(len(R),))
    angles = _angle_indices(angles, len(Q))

    def cost(q, u, ops=np):
        return _quadratic(Q, [_error(q, i, q_ref[i], i in angles, ops) for i in range(len(Q))]) + \
            _quadratic(R, [u[j] - u_ref[j] for j in range(len(R))])

    return cost


def quadratic_terminal_cost(P, q_ref=None, angles=()) -> Callable:
    """A terminal cost ``(q - q_ref)' P (q - q_ref)``, ``cost(q, ops)``; see
    :func:`quadratic_cost`.

    Parameters
    ----------
    P : array_like, shape (n, n)
        Symmetric positive semidefinite weight.
    q_ref : array_like, optional
        The reference (default zero).
    angles : tuple of int
        States that are angles (their error is wrapped).

    Returns
    -------
    callable
        ``cost(q, ops)``.
    """
    P = _weight(P, "P")
    q_ref = np.zeros(len(P)) if q_ref is None else real_array(q_ref, "q_ref", shape=(len(P),))
    angles = _angle_indices(angles, len(P))

    def cost(q, ops=np):
        return _quadratic(P, [_error(q, i, q_ref[i], i in angles, ops) for i in range(len(P))])

    return cost


def _angle_indices(angles, n: int) -> tuple:
    """``angles`` as a tuple of distinct state indices in ``[0, n)``, or a ValueError."""
    try:
        indices = tuple(angles)
    except TypeError:
        raise ValueError(f"angles must be a sequence of state indices; got {short(angles)}"
                         ) from None
    for i in indices:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= int(i) < n:
            raise ValueError(f"angles must hold indices of the {n} states (0 to {n - 1}); got "
                             f"{short(angles)}")
    if len(set(indices)) != len(indices):
        raise ValueError(f"angles must not repeat an index; got {short(angles)}")
    return tuple(int(i) for i in indices)


def _weight(W, name):
    W = np.atleast_2d(real_array(W, name))
    if W.ndim != 2 or W.shape[0] != W.shape[1]:
        raise ValueError(f"{name} must be a square matrix; got shape {W.shape}")
    if not np.allclose(W, W.T):
        raise ValueError(f"{name} must be symmetric")
    if np.min(np.linalg.eigvalsh(W)) < -1e-12:
        raise ValueError(f"{name} must be positive semidefinite")
    return W


def _error(q, i, ref, angle, ops):
    d = q[i] - ref
    if angle:
        return ca.atan2(ca.sin(d), ca.cos(d)) if ops is ca else np.arctan2(np.sin(d), np.cos(d))
    return d


def _quadratic(W, d):
    total = 0
    for i in range(len(d)):
        for j in range(len(d)):
            if W[i, j] != 0:
                total = total + W[i, j] * d[i] * d[j]
    return total
