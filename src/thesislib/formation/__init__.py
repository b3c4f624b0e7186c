"""Two-layer MPC control of a vehicle formation (Chapter 7): a package split by its parts.

* ``thesislib.formation.tree`` - the formation as a directed tree rooted at a reference
  vehicle (Section 7.4.3, Figure 7.2): :class:`Edge`, :class:`Formation` (its desired
  positions, and :meth:`Formation.targets`, the vehicles' places in the world for a pose of the
  reference, e.g. the targets of a reorganisation), :func:`v_formation_offsets`.
* ``thesislib.formation.relative`` - the relative models (Section 7.4.2):
  :func:`relative_pose` (Figure 7.1), :func:`relative_dynamics` and the linearisation (7.13)
  :func:`linearized_relative_model`, discretised by :func:`zero_order_hold` into (7.14).
* ``thesislib.formation.formation_layer`` - the **formation layer** (Section 7.5.2): per
  vehicle, the constrained LQ problem (7.22)-(7.26) solved offline as an explicit
  piecewise-affine law (7.27) (:func:`formation_laws`, :class:`VehicleLaw`) and applied by
  lookup within the remaining share (30 %) of the wheel limits.
* ``thesislib.formation.trajectory_layer`` - the **trajectory layer** (Section 7.5.1):
  the Chapter 6 stabilising MPC, run centrally for the reference vehicle with the wheel-speed
  model (7.6)-(7.8), the costs (7.18)-(7.19), the horizon (7.20) and the terminal set (7.21),
  restricted to a share (70 %) of the wheel limits; any
  :class:`~thesislib.obstacles.Obstacle` becomes a constraint on the formation's slots
  (:class:`TrajectoryLayer`, :func:`formation_slots`).
* ``thesislib.formation.loop`` - the integrated loop (Section 7.5.3): :func:`simulate`
  with its :class:`LoopOptions`, the result :class:`FormationRun`, what passes between the
  vehicles (:func:`transmitted_bytes`) and the placement helpers.

Conventions (the thesis mixes them, see the book's deviations page): the relative pose of
vehicle ``i`` is ``z^i = (R(theta_r)' (p_i - p_r), theta_i - theta_r)``; an edge stores the
desired position of the *child relative to its parent*; the formation error of a vehicle is
``e = z^child - z^parent - (offset, 0)``, the third entry the heading difference to the
parent.  The formation layer's input is the pair of wheel-speed corrections ``(du1, du2)``; in
the variables of (7.13), ``v_l = du1 + du2`` and ``v_w = du1 - du2``.
"""

from .formation_layer import FormationLayerDesign, VehicleLaw, formation_laws
from .loop import (
    FormationRun,
    LoopOptions,
    VehicleRun,
    fitted_reference,
    scattered_placement,
    simulate,
    transmitted_bytes,
)
from .relative import (
    WHEEL_TO_SPEEDS,
    linearized_relative_model,
    relative_dynamics,
    relative_pose,
    zero_order_hold,
)
from .trajectory_layer import TrajectoryLayer, TrajectoryLayerDesign, formation_slots
from .tree import REFERENCE, Edge, Formation, v_formation_offsets

__all__ = [
    "REFERENCE",
    "Edge",
    "Formation",
    "v_formation_offsets",
    "relative_pose",
    "relative_dynamics",
    "linearized_relative_model",
    "WHEEL_TO_SPEEDS",
    "zero_order_hold",
    "FormationLayerDesign",
    "VehicleLaw",
    "formation_laws",
    "TrajectoryLayerDesign",
    "TrajectoryLayer",
    "LoopOptions",
    "VehicleRun",
    "FormationRun",
    "scattered_placement",
    "formation_slots",
    "fitted_reference",
    "simulate",
    "transmitted_bytes",
]
