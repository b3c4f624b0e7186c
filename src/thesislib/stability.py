"""The stability condition SC5a of Chapter 4 for the unicycle design of Section 6.2.

SC5a asks that, inside the terminal set S, the auxiliary law decreases the terminal cost at
least as fast as the running cost accumulates::

    grad W(q) . f(q, k_aux(q)) + L(q) <= 0    for q in S (where grad W exists).

:func:`sc5a_margin` evaluates the left-hand side; :func:`sample_terminal_set` draws states of
S outside the target set Sigma, where the condition matters.
"""

from __future__ import annotations

import numpy as np

from .feedback import KAuxParameters, TargetSet, heading_to_origin, k_aux
from .geometry import wrap_angle
from .models import unicycle
from .ocp import running_cost

__all__ = ["terminal_cost_gradient", "sc5a_margin", "sample_terminal_set"]


def terminal_cost_gradient(q) -> np.ndarray:
    """grad W of (6.9): ``(x r + x theta^2 / r, y r + y theta^2 / r, theta |theta| + 2 r theta)``.

    Defined for ``r = ||(x, y)|| > 0``.
    """
    x, y, theta = np.asarray(q, dtype=float)
    r = np.hypot(x, y)
    if r == 0:
        raise ValueError("grad W is not defined at r = 0")
    return np.array([x * r + x * theta**2 / r, y * r + y * theta**2 / r,
                     theta * abs(theta) + 2 * r * theta])


def sc5a_margin(q, terminal_weight: float = 1.0,
                kaux_parameters: KAuxParameters = KAuxParameters()) -> float:
    """``c grad W(q) . f(q, k_aux(q)) + L(q)`` with the terminal cost ``c W``; SC5a holds at
    ``q`` when this is ``<= 0``."""
    q = np.asarray(q, dtype=float)
    u = k_aux(q, kaux_parameters)
    return float(terminal_weight * terminal_cost_gradient(q) @ unicycle.f(q, u)
                 + running_cost(q))


def sample_terminal_set(count: int, heading_tolerance: float, radius_max: float = 3.0,
                        target: TargetSet = TargetSet(), seed: int = 0) -> np.ndarray:
    """Seeded states of S outside Sigma: positions uniform in the disc of radius
    ``radius_max`` (without the origin), headings within ``heading_tolerance`` of phi(x, y).

    Returns an array ``(count, 3)``.
    """
    if int(count) != count or count < 1:
        raise ValueError(f"count must be a positive integer; got {count}")
    if not heading_tolerance >= 0:
        raise ValueError(f"heading_tolerance must be non-negative; got {heading_tolerance}")
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < count:
        r = radius_max * np.sqrt(rng.uniform(1e-8, 1.0))
        angle = rng.uniform(-np.pi, np.pi)
        x, y = r * np.cos(angle), r * np.sin(angle)
        a = rng.uniform(-heading_tolerance, heading_tolerance) if heading_tolerance else 0.0
        q = np.array([x, y, wrap_angle(heading_to_origin(x, y) + a)])
        if not target.contains(q):
            states.append(q)
    return np.array(states)
