"""The functions of ``ops`` that :class:`~thesislib.models.KinematicModel` documents.

A model (and a cost) is one Python function handed ``numpy``, ``casadi`` or ``sympy`` as
``ops``.  The table of supported functions is read from the model's docstring, so the test
checks what a reader is told: each function marked for a back-end exists there under that
name and agrees with :mod:`math` (the independent reference) on numbers, on CasADi SX and MX
symbols and on SymPy symbols; each marked "no" is indeed missing (so the table is updated when
a back-end gains one); and a model and a cost built from the listed functions give the same
values on every back-end they are allowed on.
"""

from __future__ import annotations

import inspect
import math
import re

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from thesislib.models import KinematicModel, cost_interval

BACKENDS = {"NumPy": np, "CasADi": ca, "SymPy": sp}


def _table() -> dict[str, dict[str, bool]]:
    """``name -> {back-end: supported}`` from the table in KinematicModel's docstring."""
    doc = inspect.getdoc(KinematicModel)
    rows = [line for line in doc.splitlines() if line.strip().startswith("``")]
    header = next(i for i, line in enumerate(rows) if line.split()[-3:] == list(BACKENDS))
    table = {}
    for line in rows[header + 1:]:
        *_, numpy_, casadi_, sympy_ = line.split()
        flags = dict(zip(BACKENDS, (numpy_, casadi_, sympy_), strict=True))
        if not set(flags.values()) <= {"yes", "no"}:
            break
        for name in re.findall(r"``(\w+)``", line):
            table[name] = {backend: flag == "yes" for backend, flag in flags.items()}
    return table


TABLE = _table()

# the independent reference of each function, and points inside its domain
_GENERAL = (-1.3, -0.4, 0.0, 0.7, 1.2)
_UNIT = (-0.9, -0.3, 0.0, 0.5, 0.95)
_POSITIVE = (0.05, 0.5, 1.0, 2.5, 7.0)
_PAIRS = ((1.0, 2.0), (1.0, -2.0), (-1.0, -2.0), (-1.0, 2.0), (0.5, 0.0), (-0.3, -0.3))
REFERENCE = {
    "sin": (math.sin, _GENERAL), "cos": (math.cos, _GENERAL), "tan": (math.tan, _GENERAL),
    "asin": (math.asin, _UNIT), "acos": (math.acos, _UNIT), "atan": (math.atan, _GENERAL),
    "atan2": (math.atan2, _PAIRS),
    "sinh": (math.sinh, _GENERAL), "cosh": (math.cosh, _GENERAL), "tanh": (math.tanh, _GENERAL),
    "exp": (math.exp, _GENERAL), "log": (math.log, _POSITIVE), "sqrt": (math.sqrt, _POSITIVE),
    "fmax": (max, _PAIRS), "fmin": (min, _PAIRS), "fabs": (math.fabs, _GENERAL),
}


def test_the_documented_table_is_read():
    # the parse above must find the table the docstring shows, not an empty or partial one
    assert {"sin", "cos", "tan", "atan2", "sqrt", "pi", "fmax"} <= set(TABLE)
    assert all(TABLE[name] == {"NumPy": True, "CasADi": True, "SymPy": True}
               for name in ("sin", "cos", "tan"))
    assert set(TABLE) - {"pi"} == set(REFERENCE), "a listed function has no reference here"


def _on_casadi(function, points, symbol) -> list[float]:
    arity = len(points[0]) if isinstance(points[0], tuple) else 1
    x = symbol.sym("x", arity)
    f = ca.Function("f", [x], [function(*[x[i] for i in range(arity)])])
    return [float(f(point if arity > 1 else [point])) for point in points]


def _on_sympy(function, points) -> list[float]:
    arity = len(points[0]) if isinstance(points[0], tuple) else 1
    symbols = sp.symbols(f"x0:{arity}", real=True)
    expression = function(*symbols)
    assert expression.free_symbols, "the SymPy form must stay symbolic before substitution"
    values = []
    for point in points:
        point = point if arity > 1 else (point,)
        exact = expression.subs({s: sp.Float(v, 30) for s, v in zip(symbols, point,
                                                                     strict=True)})
        values.append(float(exact.evalf(20)))
    return values


def _on_numpy(function, points) -> list[float]:
    if isinstance(points[0], tuple):
        columns = np.array(points).T
        return function(*columns).tolist()        # elementwise on arrays, as model.f is
    return function(np.array(points)).tolist()


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_each_listed_function_exists_and_agrees_with_math(name):
    reference, points = REFERENCE[name]
    expected = [reference(*p) if isinstance(p, tuple) else reference(p) for p in points]
    for backend, supported in TABLE[name].items():
        module = BACKENDS[backend]
        if not supported:
            assert not hasattr(module, name), \
                f"{backend} now has {name}: mark it 'yes' in KinematicModel's table"
            continue
        assert callable(getattr(module, name, None)), f"{backend} has no {name}"
        function = getattr(module, name)
        if backend == "NumPy":
            results = {"NumPy arrays": _on_numpy(function, points)}
        elif backend == "CasADi":
            results = {"CasADi SX": _on_casadi(function, points, ca.SX),
                       "CasADi MX": _on_casadi(function, points, ca.MX)}
        else:
            results = {"SymPy": _on_sympy(function, points)}
        for where, values in results.items():
            np.testing.assert_allclose(values, expected, rtol=1e-13, atol=1e-15,
                                       err_msg=f"ops.{name} on {where}")


def test_pi_and_abs_on_every_backend():
    assert all(TABLE["pi"].values())
    for module in BACKENDS.values():
        assert float(module.pi) == math.pi
    x = ca.SX.sym("x")
    assert float(ca.Function("f", [x], [abs(x)])(-0.75)) == 0.75
    y = sp.Symbol("y", real=True)
    assert abs(y) == sp.Abs(y) and float(abs(y).subs(y, -0.75)) == 0.75
    assert abs(np.array([-0.75, 0.5])).tolist() == [0.75, 0.5]


def _everything_rhs(q, u, ops, gain):
    """A made-up model that calls every function the table allows on all three back-ends."""
    x, y, theta = q
    v, w = u
    return [
        v * ops.cos(theta) + ops.asin(ops.tanh(x) / 2) + ops.acos(ops.tanh(y) / 2) - ops.pi / 2,
        v * ops.sin(theta) * ops.exp(-gain * x**2) + ops.atan2(y, 1 + x**2) + ops.atan(w),
        w * ops.tan(theta / 4) + ops.sqrt(1 + y**2) * ops.log(2 + ops.cosh(x) - ops.sinh(0 * y)),
    ]


def test_a_model_built_from_the_listed_functions_agrees_on_numpy_casadi_and_sympy():
    everywhere = [name for name, flags in TABLE.items() if all(flags.values())]
    source = inspect.getsource(_everything_rhs)
    assert all(f"ops.{name}" in source for name in everywhere), "the model must call them all"
    model = KinematicModel("everything", ("x", "y", "theta"), ("v", "w"), _everything_rhs,
                           parameters=(("gain", 0.3),))
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.0, 1.0, (3, 6))
    u = rng.uniform(-1.0, 1.0, (2, 6))
    on_numpy = model.f(q, u)
    on_casadi = np.column_stack([np.asarray(model.casadi_function()(q[:, k], u[:, k])).ravel()
                                 for k in range(6)])
    qs, us = model.symbols()
    symbolic = model.f_sympy()
    on_sympy = np.column_stack([
        [float(entry.subs(dict(zip([*qs, *us], [*q[:, k], *u[:, k]], strict=True))))
         for entry in symbolic] for k in range(6)])
    np.testing.assert_allclose(on_casadi, on_numpy, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(on_sympy, on_numpy, rtol=1e-12, atol=1e-14)


def test_a_cost_with_the_numpy_and_casadi_functions_agrees():
    two_backends = [name for name, flags in TABLE.items() if flags["NumPy"] and flags["CasADi"]
                    and not flags["SymPy"]]
    assert two_backends, "the table lists no function for costs only"

    def cost(q, u, ops):
        # a hinge on the distance to a disc and a capped control effort
        clearance = ops.sqrt((q[0] - 1.0) ** 2 + q[1] ** 2) - 0.5
        return ops.fmax(0.2 - clearance, 0.0) ** 2 + ops.fmin(ops.fabs(u[0]), 0.8) + u[1] ** 2

    source = inspect.getsource(cost)
    assert all(f"ops.{name}" in source for name in two_backends), "the cost must call them all"
    rng = np.random.default_rng(11)
    q_sym, u_sym = ca.SX.sym("q", 3), ca.SX.sym("u", 2)
    on_casadi = ca.Function("L", [q_sym, u_sym], [cost(q_sym, u_sym, ca)])
    for _ in range(20):
        q, u = rng.uniform(-1.5, 1.5, 3), rng.uniform(-1.5, 1.5, 2)
        assert float(on_casadi(q, u)) == pytest.approx(float(cost(q, u, np)), rel=1e-14,
                                                      abs=1e-15)
    # and the library's one interval integrates it: a unicycle at rest accrues L(q0, 0) h
    from thesislib.models import unicycle

    q0 = np.array([1.2, 0.1, 0.0])
    _, accrued = cost_interval(unicycle, cost, 0.5, substeps=3)(q0, [0.0, 0.0])
    assert float(accrued) == pytest.approx(0.5 * float(cost(q0, np.zeros(2), np)), rel=1e-12)
