"""Costs and terminal sets of the sampled-data MPC (4.2), for any vehicle model.

:func:`quadratic_cost` and :func:`quadratic_terminal_cost` build the usual ``L`` and ``W``;
:class:`BoxTerminalSet` is a box S; :class:`TerminalSet` is what
:class:`~thesislib.mpc.SampledDataMPC` needs of any S.  All follow the library's ``ops``
convention: ``cost(q, u, ops)``, ``cost(q, ops)``, with ``ops`` the module (``numpy`` or
``casadi``) to compute with.

Angles are read from the model: give ``model=`` and the errors of the states the model names
as angles (:attr:`~thesislib.models.KinematicModel.angles`) are wrapped to ``(-pi, pi]`` by
:func:`~thesislib.geometry.wrap_angle`, so that a turn by ``2 pi`` costs nothing; the model
also fixes the sizes the weights and references must have.  ``angles=`` names them by hand
(for a cost built without a model).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from .._validate import real_array, short
from ..geometry import wrap_angle
from ..models import KinematicModel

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
    angles : tuple of int, optional
        States that are angles: their difference to the centre is wrapped to ``(-pi, pi]``.
        Default: the ``model``'s angles, or none without a model.
    model : KinematicModel, optional
        The vehicle: its ``angles`` are the box's, and the centre must have its ``n`` entries.

    Raises
    ------
    ValueError
        For a centre or half-widths of the wrong size, a half-width that is not positive, bad
        angle indices, or angles that contradict the model's.

    Examples
    --------
    >>> from thesislib import models
    >>> S = BoxTerminalSet((0.0, 0.0, 0.0), (0.1, 0.1, 0.2), model=models.unicycle)
    >>> S.angles, S.contains([0.05, 0.0, 2 * math.pi + 0.1])
    ((2,), True)
    """

    centre: tuple
    half_widths: tuple
    angles: tuple | None = None
    model: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        centre = real_array(self.centre, "centre", ndim=1)
        widths = real_array(self.half_widths, "half_widths", shape=(len(centre),), finite=False)
        if np.any(widths <= 0):
            raise ValueError(f"half_widths must be positive; got {self.half_widths}")
        object.__setattr__(self, "angles", _model_angles(self.angles, self.model, len(centre),
                                                        "centre"))
        object.__setattr__(self, "centre", tuple(centre.tolist()))
        object.__setattr__(self, "half_widths", tuple(widths.tolist()))

    def _offsets(self, q, ops):
        out = []
        angles = self.angles or ()
        for i, (c, w) in enumerate(zip(self.centre, self.half_widths, strict=True)):
            if math.isinf(w):
                continue
            d = q[i] - c
            if i in angles:
                d = wrap_angle(d if ops is ca else float(d), ops)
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


def quadratic_cost(Q, R, q_ref=None, u_ref=None, angles=None, model=None) -> Callable:
    """A running cost ``(q - q_ref)' Q (q - q_ref) + (u - u_ref)' R (u - u_ref)``.

    Parameters
    ----------
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive semidefinite control weight.
    q_ref, u_ref : array_like, optional
        The references (default zero).
    angles : tuple of int, optional
        States that are angles: their error is wrapped (:func:`~thesislib.geometry.wrap_angle`)
        so that a turn by ``2 pi`` costs nothing.  Default: the ``model``'s angles, or none
        without a model.
    model : KinematicModel, optional
        The vehicle the cost is for: its ``angles`` are wrapped, and ``Q`` and ``R`` must be
        ``n x n`` and ``m x m`` for it.

    Returns
    -------
    callable
        ``cost(q, u, ops)`` in the library's ``ops`` convention.

    Raises
    ------
    ValueError
        For a weight that is not a symmetric positive semidefinite matrix, a reference or a
        weight of the wrong size (for the model too), bad angle indices, or angles that
        contradict the model's.

    Examples
    --------
    >>> import numpy as np
    >>> L = quadratic_cost(np.eye(3), 0.1 * np.eye(2))
    >>> float(L(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0]), np))
    1.1

    With the model, its heading is wrapped (a full turn costs nothing):

    >>> from thesislib import models
    >>> L = quadratic_cost(np.eye(3), np.eye(2), model=models.unicycle)
    >>> round(float(L(np.array([0.0, 0.0, 2 * np.pi]), np.zeros(2), np)), 12)
    0.0
    """
    Q, R = _weight(Q, "Q"), _weight(R, "R")
    if model is not None:
        _check_model(model)
        if len(R) != model.m:
            raise ValueError(f"R must be {model.m} x {model.m} for {model.name} ({model.m} "
                             f"controls); got shape {R.shape}")
    q_ref = np.zeros(len(Q)) if q_ref is None else real_array(q_ref, "q_ref", shape=(len(Q),))
    u_ref = np.zeros(len(R)) if u_ref is None else real_array(u_ref, "u_ref", shape=(len(R),))
    angles = _model_angles(angles, model, len(Q), "Q")

    def cost(q, u, ops=np):
        return _quadratic(Q, [_error(q, i, q_ref[i], i in angles, ops) for i in range(len(Q))]) + \
            _quadratic(R, [u[j] - u_ref[j] for j in range(len(R))])

    return cost


def quadratic_terminal_cost(P, q_ref=None, angles=None, model=None) -> Callable:
    """A terminal cost ``(q - q_ref)' P (q - q_ref)``, ``cost(q, ops)``; see
    :func:`quadratic_cost`.

    Parameters
    ----------
    P : array_like, shape (n, n)
        Symmetric positive semidefinite weight.
    q_ref : array_like, optional
        The reference (default zero).
    angles : tuple of int, optional
        States that are angles (their error is wrapped).  Default: the ``model``'s angles, or
        none without a model.
    model : KinematicModel, optional
        The vehicle: its ``angles`` are wrapped, and ``P`` must be ``n x n`` for it.

    Returns
    -------
    callable
        ``cost(q, ops)``.

    Raises
    ------
    ValueError
        As :func:`quadratic_cost`.
    """
    P = _weight(P, "P")
    q_ref = np.zeros(len(P)) if q_ref is None else real_array(q_ref, "q_ref", shape=(len(P),))
    angles = _model_angles(angles, model, len(P), "P")

    def cost(q, ops=np):
        return _quadratic(P, [_error(q, i, q_ref[i], i in angles, ops) for i in range(len(P))])

    return cost


def _model_angles(angles, model, n: int, name: str) -> tuple:
    """The indices of the angles among ``n`` states: ``angles`` if given, else the model's.

    The one reading of "which states are angles" of the costs and terminal sets.

    Parameters
    ----------
    angles : sequence of int or None
        Indices given by hand, or None.
    model : KinematicModel or None
        The vehicle, whose ``angles`` are the default and whose ``n`` the size must match.
    n : int
        Number of states of the weight or set.
    name : str
        What has the ``n`` entries (for the error message).

    Returns
    -------
    tuple of int

    Raises
    ------
    ValueError
        For indices outside ``[0, n)``, repeated or not integers, a model that is not a
        :class:`~thesislib.models.KinematicModel`, ``n`` other than the model's number of
        states, or ``angles`` other than the model's.
    """
    if model is None:
        return () if angles is None else _angle_indices(angles, n)
    _check_model(model)
    if n != model.n:
        raise ValueError(f"{name} must have {model.n} rows for {model.name} ({model.n} states); "
                         f"got {n}")
    if angles is None:
        return tuple(model.angles)
    indices = _angle_indices(angles, n)
    if set(indices) != set(model.angles):
        raise ValueError(f"angles={indices} contradicts the model, whose angles are "
                         f"{tuple(model.angles)}: give one or the other")
    return indices


def _check_model(model) -> None:
    if not isinstance(model, KinematicModel):
        raise ValueError(f"model must be a KinematicModel; got {short(model)}")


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
    return wrap_angle(d, ops) if angle else d


def _quadratic(W, d):
    total = 0
    for i in range(len(d)):
        for j in range(len(d)):
            if W[i, j] != 0:
                total = total + W[i, j] * d[i] * d[j]
    return total
