"""Optimal reorganisation of a vehicle formation (Chapter 8), a package split by its parts.

N holonomic vehicles at ``starts`` move at constant speed, each along a straight segment, to
N distinct points chosen among the M >= N ``targets``, and stay there once they arrive.  The
dynamic programme of Section 8.3 allocates vehicle ``i`` at stage ``i``; a state is
``(i, V, S)`` with ``S`` the set of targets available to vehicles ``1..i`` (a bit set held in
an integer, Section 8.4.2) and ``V`` their speed indices (a base-k numeral, Section 8.4.1).

* Without separation the recursion (8.2) is exact: with the largest travel time as objective,
  ``f(i, S) = min_{j in S} max(d_ij / v_i, f(i - 1, S \\ {j}))``.
* With a separation ``epsilon`` the recursion (8.6) rejects a move ``i -> j`` that comes within
  ``epsilon`` of the *stored best* sub-allocation of the vehicles before it (the collision
  recursion (8.5), Algorithm 3).  Every solution it returns is collision-free, but it need
  not be optimal.

Exact methods that do not need the DP's exponential state space: without a separation the
problem is a linear (total time, total distance) or bottleneck (largest time) assignment
problem, polynomial (``method="assignment"``); with one it is a 0-1 program with one binary
per move and an exclusion per pair of conflicting moves, solved by HiGHS (``method="milp"``).
``method="exhaustive"`` and ``method="branch_and_bound"`` are the references for small N.

Pairwise collisions are decided exactly: the relative motion of two vehicles is piecewise
linear in time (each moves, then waits), so the closest approach on each piece is the
minimum of a quadratic.

A path that meets an obstacle at rest (any of :mod:`thesislib.obstacles`: a rectangle, a
disc) goes around it by the construction of Section 8.3.3 (a segment to a point ``Q`` beyond a
vertex of its bounding box, then a circular arc to the target), checked against the obstacle
exactly.

The parts, by job:

* ``thesislib.reorg.encoding``: bit sets and the sequence numerals of Algorithms 1-4;
* ``thesislib.reorg.paths``: :class:`Motion`, :func:`closest_approach`,
  :func:`straight_closest_approaches`, :func:`obstacle_path`, :func:`motion_meets`;
* ``thesislib.reorg.problem``: :class:`Reorganization`, :class:`ReorgStatus`, the
  instance and its conflicts, :func:`random_instance`, :func:`dp_state_estimate`;
* ``thesislib.reorg.solvers``: the DP, exhaustive search, branch and bound, assignment
  and MILP behind :func:`reorganize`;
* ``thesislib.reorg.execution``: the plan executed by unicycles, :func:`execute`.

Every name is also importable from here (``thesislib.reorg.reorganize``).
"""

from __future__ import annotations

from .encoding import bits_to_set, decode_sequence, encode_sequence, set_bits, split_sequence
from .execution import EXECUTION_MODES, Execution, execute, execute_many
from .paths import (
    Motion,
    ObstaclePath,
    closest_approach,
    motion_meets,
    obstacle_path,
    straight_closest_approaches,
)
from .problem import (
    MAX_STATES,
    OBJECTIVES,
    Reorganization,
    ReorgStatus,
    dp_state_estimate,
    random_instance,
)
from .solvers import METHODS, reorganize

__all__ = [
    "set_bits",
    "bits_to_set",
    "encode_sequence",
    "decode_sequence",
    "split_sequence",
    "Motion",
    "closest_approach",
    "motion_meets",
    "ObstaclePath",
    "obstacle_path",
    "ReorgStatus",
    "Reorganization",
    "MAX_STATES",
    "dp_state_estimate",
    "METHODS",
    "reorganize",
    "straight_closest_approaches",
    "random_instance",
    "EXECUTION_MODES",
    "Execution",
    "execute",
    "execute_many",
    "OBJECTIVES",
]
