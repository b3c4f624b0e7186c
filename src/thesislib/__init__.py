"""thesislib: the small shared library behind the executable reproduction of

A. C. D. Caldeira Matos, *Optimization and control of nonholonomic vehicles and vehicles
formations*, PhD thesis, Universidade do Porto, 2011.

The main entry points are importable from the package itself::

    from thesislib import SampledDataMPC, quadratic_cost, run_mpc, unicycle

Modules
-------
models
    The vehicle models of the thesis, each defined once and evaluated with NumPy, CasADi or
    SymPy; a fixed-step RK4 simulator for piecewise-constant controls.
geometry
    Angle wrapping, headings, rotations and the closest point of a parameterised path.
lie
    Symbolic Lie brackets, the accessibility distribution and the nonholonomy degree, the
    Kalman rank, and integrability tests for Pfaffian constraints (Chapter 2).
tracking
    The trajectory-tracking error (2.39), its dynamics (2.42) and linearisation (2.44).
lyapunov
    Lyapunov's direct method computed: V' in SymPy, global certificates, level-set estimates of
    the region of attraction, and the bounds of Theorem 6 and Lemma 11 for tracking (Chapter 2).
feedback, nlp, ocp, mpc, unicycle_mpc, stability
    k_aux and bang-bang feedbacks, the NLP solvers (IPOPT, FATROP, SQP), direct methods
    (Chapter 5), the sampled-data MPC loop for any vehicle (a package: costs, controller,
    loop), the unicycle's MPC designs of Chapters 5, 6 and 9 on top of it, and the stability
    conditions of Chapter 6.
optimal, lqr, explicit
    Example 4 of Chapter 3, LQR and sampled-data LQR, the condensed constrained LQR and its
    explicit piecewise-affine solution (Chapters 3-4).
pathfollow
    Path following with a linear time-varying MPC (Chapter 6).
formation
    The formation tree, the relative models (7.13)-(7.14), the explicit formation laws and the
    two-layer control loop of Chapter 7.
reorg
    Optimal reorganisation of formations by dynamic programming (Chapter 8), and its execution
    by unicycles.
plotting
    One house style for every figure and glyphs for the vehicles.
book
    The book's own tooling, which the modules above never import: the claims ledger
    (``book.report``), Chapter 2's worked examples (``book.examples``), Chapter 9's studies
    (``book.studies``) and the tool comparison (``book.peers``).
"""

from .explicit import condensed_qp, solve_explicit, solve_online
from .feedback import KAuxParameters, TargetSet, k_aux, k_aux_law
from .formation import Edge, Formation, formation_laws, transmitted_bytes
from .formation import simulate as simulate_formation
from .geometry import closest_point, rotation_matrix, wrap_angle
from .lqr import care, riccati_ode, sampled_data_lqr, zero_order_hold
from .lyapunov import level_set_estimate, lie_derivative
from .models import (
    KinematicModel,
    car_curvature,
    car_like,
    double_integrator,
    simulate,
    simulate_feedback,
    unicycle,
    wheel_speed_robot,
)
from .mpc import (
    BoxTerminalSet,
    MPCResult,
    Optimizer,
    Plan,
    SampledDataMPC,
    quadratic_cost,
    quadratic_terminal_cost,
    run_mpc,
)
from .obstacles import Disc, Obstacle, Rectangle, as_obstacles
from .ocp import DirectMethod, solve_direct
from .pathfollow import Path, PathFollowingMPC, figure_eight, follow
from .reorg import execute as execute_reorganization
from .reorg import reorganize
from .unicycle_mpc import HeadingTerminalSet, StabilizingDesign, stabilize, stabilizer

__version__ = "0.2.0"

__all__ = [
    "BoxTerminalSet",
    "DirectMethod",
    "Disc",
    "Edge",
    "Formation",
    "HeadingTerminalSet",
    "KAuxParameters",
    "KinematicModel",
    "MPCResult",
    "Obstacle",
    "Optimizer",
    "Path",
    "PathFollowingMPC",
    "Plan",
    "Rectangle",
    "SampledDataMPC",
    "StabilizingDesign",
    "TargetSet",
    "car_curvature",
    "car_like",
    "care",
    "closest_point",
    "condensed_qp",
    "double_integrator",
    "execute_reorganization",
    "figure_eight",
    "follow",
    "formation_laws",
    "k_aux",
    "k_aux_law",
    "level_set_estimate",
    "lie_derivative",
    "quadratic_cost",
    "quadratic_terminal_cost",
    "reorganize",
    "riccati_ode",
    "rotation_matrix",
    "run_mpc",
    "sampled_data_lqr",
    "simulate",
    "simulate_feedback",
    "simulate_formation",
    "solve_direct",
    "solve_explicit",
    "solve_online",
    "stabilize",
    "stabilizer",
    "transmitted_bytes",
    "unicycle",
    "wheel_speed_robot",
    "wrap_angle",
    "zero_order_hold",
    "as_obstacles",
    "__version__",
]
