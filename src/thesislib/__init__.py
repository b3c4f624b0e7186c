"""thesislib: the small shared library behind the executable reproduction of

A. C. D. Caldeira Matos, *Optimization and control of nonholonomic vehicles and vehicles
formations*, PhD thesis, Universidade do Porto, 2011.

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
examples
    The small worked examples of Chapter 2: parallel parking, the disk reconfiguration, the
    discontinuous decision, the dog paradox, stability curves and flat-output planning.
feedback, ocp, mpc, stability
    k_aux and bang-bang feedbacks, direct methods (Chapter 5), the sampled-data MPC loop and
    its optimisers, the stabilising MPC of Chapter 6 and its stability check.
optimal, lqr, explicit
    Example 4 of Chapter 3, LQR and sampled-data LQR, the condensed constrained LQR and its
    explicit piecewise-affine solution (Chapters 3-4).
pathfollow
    Path following with a linear time-varying MPC (Chapter 6).
formation
    The formation tree, the relative models (7.13)-(7.14), the explicit formation laws and the
    two-layer control loop of Chapter 7.
reorg
    Optimal reorganisation of formations by dynamic programming (Chapter 8).
plotting, report
    One house style for every figure and glyphs for the vehicles; Markdown tables.
"""

__version__ = "0.1.0"
