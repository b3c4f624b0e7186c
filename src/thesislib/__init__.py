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
plotting
    One house style for every figure and glyphs for the vehicles.
"""

__version__ = "0.1.0"
