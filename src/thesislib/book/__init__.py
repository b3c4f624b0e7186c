"""The book's own tooling: what the notebooks of this reproduction use and a reuser of the
library does not need.  The reusable modules of :mod:`thesislib` never import this package
(``tests/test_import_graph.py`` checks it).

Modules
-------
report
    The claims ledger (a claim, its thesis value, the check, the verdict) and its tables and
    MyST-NB glue.
examples
    The small worked examples of Chapter 2: parallel parking, the disk reconfiguration, the
    discontinuous decision, the dog paradox, stability curves and flat-output planning.
studies
    The seeded studies of Chapter 9 (obstacles, noise, model errors, delays).
peers
    The thesis' test problem stated in other tools (rockit, do-mpc, GEKKO, dymos, SciPy).
"""

__all__: list[str] = []
