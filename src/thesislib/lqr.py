"""The linear quadratic regulator of Section 3.6: continuous, infinite-horizon and sampled-data.

Cost conventions
----------------
The continuous finite-horizon problem is::

    minimise  1/2 int_0^T (q' Q q + u' R u) dt + 1/2 q(T)' M q(T),   q' = A q + B u,

whose optimal cost is ``1/2 q0' P(0) q0`` with ``P`` from the Riccati ODE (3.22)-(3.23).  The
thesis prints the terminal cost without the factor 1/2 but still ends the Riccati equation at
``P(T) = M``; the two agree only with the 1/2, which this module uses.

The sampled-data problem integrates the *exact* continuous cost of piecewise-constant inputs,
``int_{t_k}^{t_{k+1}} (q' Q q + u' R u) dt = q_k' Q_k q_k + 2 q_k' M_k u_k + u_k' R_k u_k``;
(3.38) prints the cross term without its factor 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_discrete_are

from ._validate import positive_number, real_array, short

__all__ = [
    "check_lq",
    "riccati_ode",
    "care",
    "lqr_cost",
    "simulate_lqr",
    "zero_order_hold",
    "SampledDataLQ",
    "sampled_data_matrices",
    "remove_cross_term",
    "sampled_data_lqr",
]


def check_lq(A, B, Q=None, R=None, q_name: str = "Q", r_name: str = "R"):
    """Validate and convert the data of an LQ problem.

    ``A`` must be square, ``B`` must have as many rows as ``A``, ``Q`` symmetric positive
    semidefinite and ``R`` symmetric positive definite.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m) or (n,)
    Q : array_like, shape (n, n), optional
    R : array_like, shape (m, m), optional
    q_name, r_name : str, default "Q" and "R"
        The names the messages use for ``Q`` and ``R`` (a terminal weight checked as ``Q`` is
        called ``P``).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B)`` followed by ``Q`` and ``R`` when given, as 2-D float arrays.

    Raises
    ------
    ValueError
        Naming the matrix that fails a requirement.
    """
    A = np.atleast_2d(real_array(A, "A", finite=False))
    B = real_array(B, "B", finite=False)
    if B.ndim == 1:
        B = B[:, None]
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be a square matrix; got shape {A.shape}")
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ValueError(f"B must have {A.shape[0]} rows to match A; got shape {B.shape}")
    for name, value in (("A", A), ("B", B)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite")
    out = [A, B]
    if Q is not None:
        Q = np.atleast_2d(real_array(Q, q_name, finite=False))
        _symmetric(Q, q_name, A.shape[0])
        _semidefinite(Q, q_name)
        out.append(Q)
    if R is not None:
        R = np.atleast_2d(real_array(R, r_name, finite=False))
        _symmetric(R, r_name, B.shape[1])
        if np.min(np.linalg.eigvalsh(R)) <= 0:
            raise ValueError(f"{r_name} must be positive definite")
        out.append(R)
    return tuple(out)


def _semidefinite(X, name):
    if np.min(np.linalg.eigvalsh(X)) < -1e-10 * max(1.0, np.abs(X).max()):
        raise ValueError(f"{name} must be positive semidefinite (smallest eigenvalue "
                         f"{np.min(np.linalg.eigvalsh(X)):.3g})")


def _symmetric(X, name, size):
    if X.shape != (size, size):
        raise ValueError(f"{name} must be {size} x {size}; got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(X, X.T, atol=1e-12 * max(1.0, np.abs(X).max())):
        raise ValueError(f"{name} must be symmetric")


def riccati_ode(A, B, Q, R, M, T: float, t_eval=None, rtol: float = 1e-10, atol: float = 1e-12):
    """Integrate the Riccati ODE (3.22) backwards from ``P(T) = M`` (3.23).

    ``-dP/dt = P A + A' P - P B R^{-1} B' P + Q``.

    Parameters
    ----------
    A, B, Q, R : array_like
        The LQ problem (3.20)-(3.21).
    M : array_like, shape (n, n)
        Terminal weight, symmetric positive semidefinite.
    T : float
        Horizon (s).
    t_eval : array_like, optional
        Times in ``[0, T]`` at which to return ``P``; by default the solver's own steps.
    rtol, atol : float, default 1e-10 and 1e-12
        Tolerances of ``scipy.integrate.solve_ivp``.

    Returns
    -------
    t : numpy.ndarray, shape (K,)
        Increasing times.
    P : numpy.ndarray, shape (K, n, n)
        ``P[k] = P(t[k])``, symmetrised.

    Raises
    ------
    ValueError
        If ``A``, ``B``, ``Q``, ``R`` fail :func:`check_lq`, ``M`` is not a symmetric positive
        semidefinite ``n x n`` matrix of finite numbers, ``T`` is not positive or ``t_eval`` has a
        time outside ``[0, T]``.
    RuntimeError
        If ``scipy.integrate.solve_ivp`` fails (its message is included).
    """
    A, B, Q, R = check_lq(A, B, Q, R)
    M = np.atleast_2d(real_array(M, "M", finite=False))
    _symmetric(M, "M", A.shape[0])
    # A terminal weight that is not positive semidefinite can make P(t) escape to infinity in
    # finite time, and the integrator would then grind on: refuse it.
    _semidefinite(M, "M")
    T = positive_number(T, "T")
    n = A.shape[0]
    R_inv_Bt = np.linalg.solve(R, B.T)

    def backwards(s, p):  # s = T - t runs forwards
        P = p.reshape(n, n)
        dP = P @ A + A.T @ P - P @ B @ R_inv_Bt @ P + Q
        return dP.ravel()

    if t_eval is None:
        t_eval = np.linspace(0.0, T, 201)
    else:
        t_eval = real_array(t_eval, "t_eval", ndim=1)
        if np.any(t_eval < 0) or np.any(t_eval > T):
            raise ValueError(f"t_eval must lie in [0, T] = [0, {T}]")
    s_eval = np.sort(T - t_eval)
    solution = solve_ivp(backwards, (0.0, T), M.ravel(), t_eval=s_eval, rtol=rtol, atol=atol,
                         method="LSODA")
    if not solution.success:
        raise RuntimeError(f"the Riccati ODE integration failed: {solution.message}")
    t = T - solution.t[::-1]
    P = solution.y.T[::-1].reshape(-1, n, n)
    return t, 0.5 * (P + np.transpose(P, (0, 2, 1)))


def care(A, B, Q, R):
    """Stabilising solution of the algebraic Riccati equation (3.32) and the gain of (3.31).

    Parameters
    ----------
    A, B, Q, R : array_like
        The LQ problem; ``(A, B)`` stabilisable.

    Returns
    -------
    P : numpy.ndarray, shape (n, n)
    K : numpy.ndarray, shape (m, n)
        ``u = -K q`` with ``K = R^{-1} B' P`` (python-control's ``care``).

    Raises
    ------
    ValueError
        For bad matrices; if ``(A, B)`` is not stabilisable (an eigenvalue of ``A`` with
        ``Re >= 0`` that ``B`` cannot move, by the Hautus test), which the message names; or
        if the Riccati equation has no stabilising solution for another reason (``(Q, A)``
        with an unobservable mode on the imaginary axis).
    """
    A, B, Q, R = check_lq(A, B, Q, R)
    _stabilisable(A, B, lambda lam: lam.real >= -1e-12 * max(1.0, abs(lam)), "Re >= 0",
                  "(A, B)")
    try:
        P, _, K = control.care(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as error:
        raise ValueError(f"the Riccati equation (3.32) has no stabilising solution ({error}): "
                         "(A, B) is stabilisable, so (Q, A) must have an unobservable mode on "
                         "the imaginary axis") from None
    return np.asarray(P), np.asarray(K)


def _stabilisable(A, B, unstable, where: str, pair: str) -> None:
    """Hautus test: every eigenvalue ``lam`` of A with ``unstable(lam)`` has
    ``rank [A - lam I, B] = n``; else a ValueError naming the mode."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if not unstable(lam):
            continue
        pencil = np.hstack([A - lam * np.eye(n), B])
        singular = np.linalg.svd(pencil, compute_uv=False)
        if singular[-1] <= 1e-10 * max(1.0, singular[0]):
            raise ValueError(f"{pair} must be stabilisable: the mode with eigenvalue "
                             f"{complex(lam):.6g} ({where}) cannot be moved by the input "
                             "(Hautus test); no input can stabilise it")


def lqr_cost(P0, q0) -> float:
    """Optimal cost ``1/2 q0' P(0) q0`` of (3.26)/(3.33).

    Parameters
    ----------
    P0 : array_like, shape (n, n)
        ``P(0)``.
    q0 : array_like, shape (n,)
        Initial state.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``P0`` is not a finite square matrix or ``q0`` not a finite vector of its size.
    """
    P0 = np.atleast_2d(real_array(P0, "P0"))
    if P0.ndim != 2 or P0.shape[0] != P0.shape[1]:
        raise ValueError(f"P0 must be a square matrix; got shape {P0.shape}")
    q0 = real_array(q0, "q0", shape=(P0.shape[0],))
    return 0.5 * float(q0 @ P0 @ q0)


def simulate_lqr(A, B, Q, R, q0, t, gains):
    """Simulate ``u = -K(t) q`` and integrate ``1/2 (q'Qq + u'Ru)`` along the closed loop.

    Parameters
    ----------
    A, B, Q, R : array_like
        The LQ problem.
    q0 : array_like, shape (n,)
        Initial state.
    t : array_like, shape (K,)
        Increasing output times (s).
    gains : array_like, shape (K, m, n) or (m, n)
        Gains at the times ``t`` (linearly interpolated between them) or one constant gain.

    Returns
    -------
    states : numpy.ndarray, shape (K, n)
    cost : float
        The running cost integrated over ``[t[0], t[-1]]``.

    Raises
    ------
    ValueError
        For bad matrices, a ``q0`` of the wrong size, gains of the wrong shape, or times that
        are not finite and strictly increasing (a decreasing ``t`` would integrate the cost
        backwards, to a negative number).
    """
    A, B, Q, R = check_lq(A, B, Q, R)
    n, m = B.shape
    t = real_array(t, "t", ndim=1)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError(f"t must hold at least two strictly increasing times; got {short(t)}")
    q0 = real_array(q0, "q0", shape=(n,))
    gains = real_array(gains, "gains")
    if gains.shape not in ((m, n), (len(t), m, n)):
        raise ValueError(f"gains must have shape ({m}, {n}) or ({len(t)}, {m}, {n}); got "
                         f"{gains.shape}")

    def gain(s):
        if gains.ndim == 2:
            return gains
        flat = gains.reshape(len(t), -1)
        return np.array([np.interp(s, t, flat[:, j]) for j in range(flat.shape[1])]).reshape(
            gains.shape[1:])

    def rhs(s, x):
        q = x[:n]
        u = -gain(s) @ q
        return np.r_[A @ q + B @ u, 0.5 * (q @ Q @ q + u @ R @ u)]

    solution = solve_ivp(rhs, (t[0], t[-1]), np.r_[q0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12)
    return solution.y[:n].T, float(solution.y[n, -1])


def zero_order_hold(A, B, h: float):
    """Exact zero-order-hold discretisation: ``A_d = e^{A h}``, ``B_d = int_0^h e^{A s} ds B``,
    from one matrix exponential of ``[[A, B], [0, 0]] h``.

    This is what (3.36)-(3.37) compute and what (7.14) stands for (the printed (7.14) is
    ``I + A h`` without the identity); the path-following MPC (6.19) and the formation layer
    (7.13) both discretise with it.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    h : float
        The hold time (s).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``A_d`` of shape ``(n, n)`` and ``B_d`` of shape ``(n, m)``.

    Raises
    ------
    ValueError
        For bad matrices or hold time, or an ``h`` so long that ``e^{A h}`` overflows.
    """
    A, B = np.atleast_2d(real_array(A, "A")), real_array(B, "B")
    if B.ndim == 1:
        B = B[:, None]
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"A must be square and B must have {n} rows; got {A.shape}, {B.shape}")
    h = positive_number(h, "h")
    m = B.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    with np.errstate(over="ignore", invalid="ignore"):
        E = expm(block * h)
    if not np.all(np.isfinite(E)):
        raise ValueError(f"h={h} is too long for A: e^(A h) overflows (largest Re of an "
                         f"eigenvalue of A is {np.max(np.linalg.eigvals(A).real):.3g}); "
                         "take a shorter hold time")
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class SampledDataLQ:
    """Exact discretisation of the LQ problem for inputs held over ``h`` (3.34)-(3.38).

    ``q_{k+1} = Ad q_k + Bd u_k`` with ``Ad = e^{Ah}`` (3.36) and ``Bd = Z(h) B`` (3.37); the
    cost over one interval is ``q'Qk q + 2 q'Mk u + u'Rk u``.

    Attributes
    ----------
    h : float
        Sampling period (s).
    Ad, Bd : numpy.ndarray
        Discrete dynamics.
    Qk, Rk, Mk : numpy.ndarray
        Weights of the interval cost (3.38).
    """

    h: float
    Ad: np.ndarray
    Bd: np.ndarray
    Qk: np.ndarray
    Rk: np.ndarray
    Mk: np.ndarray


def sampled_data_matrices(A, B, Q, R, h: float) -> SampledDataLQ:
    """Compute (3.36)-(3.38) exactly with Van Loan's block matrix exponential.

    With the augmented state ``(q, u)``, ``Fa = [[A, B], [0, 0]]`` and ``Qa = diag(Q, R)``,
    ``expm([[-Fa', Qa], [0, Fa]] h) = [[., G12], [0, G22]]`` gives ``G22 = e^{Fa h}`` (hence
    ``Ad`` and ``Bd``) and ``G22' G12 = int_0^h e^{Fa' t} Qa e^{Fa t} dt``, the block matrix
    ``[[Qk, Mk], [Mk', Rk]]``.

    Parameters
    ----------
    A, B, Q, R : array_like
        The continuous LQ problem.
    h : float
        Sampling period (s).

    Returns
    -------
    SampledDataLQ

    Raises
    ------
    ValueError
        If ``A``, ``B``, ``Q``, ``R`` fail :func:`check_lq` or ``h`` is not a positive number.
    """
    A, B, Q, R = check_lq(A, B, Q, R)
    h = positive_number(h, "h")
    n, m = B.shape
    Fa = np.zeros((n + m, n + m))
    Fa[:n, :n], Fa[:n, n:] = A, B
    Qa = np.zeros((n + m, n + m))
    Qa[:n, :n], Qa[n:, n:] = Q, R
    size = n + m
    block = np.zeros((2 * size, 2 * size))
    block[:size, :size] = -Fa.T
    block[:size, size:] = Qa
    block[size:, size:] = Fa
    G = expm(block * h)
    G22, G12 = G[size:, size:], G[:size, size:]
    W = G22.T @ G12
    W = 0.5 * (W + W.T)
    return SampledDataLQ(h=float(h), Ad=G22[:n, :n], Bd=G22[:n, n:], Qk=W[:n, :n],
                         Rk=W[n:, n:], Mk=W[:n, n:])


def remove_cross_term(data: SampledDataLQ):
    """The equivalent problem (3.40) without the cross term.

    With ``u = v - Rk^{-1} Mk' q`` the stage cost becomes ``q' Q~ q + v' Rk v`` and the
    dynamics ``q+ = A~ q + Bd v``, with ``A~ = Ad - Bd Rk^{-1} Mk'`` and
    ``Q~ = Qk - Mk Rk^{-1} Mk'``.

    Parameters
    ----------
    data : SampledDataLQ
        The discretised problem.

    Returns
    -------
    A_tilde : numpy.ndarray, shape (n, n)
    Q_tilde : numpy.ndarray, shape (n, n)
    L : numpy.ndarray, shape (m, n)
        ``u = v - L q``.
    """
    L = np.linalg.solve(data.Rk, data.Mk.T)
    A_tilde = data.Ad - data.Bd @ L
    Q_tilde = data.Qk - data.Mk @ L
    return A_tilde, 0.5 * (Q_tilde + Q_tilde.T), L


def sampled_data_lqr(A, B, Q, R, h: float):
    """Optimal sampled-data LQR: gain ``K`` (``u_k = -K q_k``) and the matrix Pi of (3.41).

    Solves the Riccati equation (3.41) of the problem without cross term, then maps the gain
    back: ``K = (Rk + Bd' Pi Bd)^{-1} Bd' Pi A~ + Rk^{-1} Mk'``.

    Parameters
    ----------
    A, B, Q, R : array_like
        The continuous LQ problem.
    h : float
        Sampling period (s).

    Returns
    -------
    K : numpy.ndarray, shape (m, n)
    Pi : numpy.ndarray, shape (n, n)
        The optimal cost of the continuous cost with held inputs is ``q0' Pi q0``.
    data : SampledDataLQ
        The discretised problem.

    Raises
    ------
    ValueError
        For bad input; if the sampled pair ``(Ad, Bd)`` is not stabilisable (an eigenvalue of
        ``Ad`` with ``|lambda| >= 1`` that ``Bd`` cannot move, by the Hautus test: ``(A, B)``
        is not stabilisable, or ``h`` is pathological), which the message names; or if the
        Riccati equation (3.41) has no stabilising solution for another reason.
    """
    data = sampled_data_matrices(A, B, Q, R, h)
    A_tilde, Q_tilde, L = remove_cross_term(data)
    _stabilisable(data.Ad, data.Bd, lambda lam: abs(lam) >= 1 - 1e-12, "|lambda| >= 1",
                  "the sampled pair (Ad, Bd)")
    try:
        Pi = solve_discrete_are(A_tilde, data.Bd, Q_tilde, data.Rk)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ValueError(f"the Riccati equation (3.41) has no stabilising solution ({error}): "
                         "(Ad, Bd) is stabilisable, so (Q~, A~) must have an unobservable mode "
                         "on the unit circle") from None
    K_tilde = np.linalg.solve(data.Rk + data.Bd.T @ Pi @ data.Bd, data.Bd.T @ Pi @ A_tilde)
    return K_tilde + L, 0.5 * (Pi + Pi.T), data
