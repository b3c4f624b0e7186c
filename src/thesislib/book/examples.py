"""The small worked examples of Chapter 2, computed rather than drawn.

* :func:`parallel_parking` - the car (2.19) moves sideways by arcs only (Figure 2.1).
* :func:`disk_reconfiguration` - rotate, roll, rotate (Example 3, Figure 2.3).
* :func:`turn_decision` and :func:`turn_to_origin` - the discontinuous decision (Figure 2.8).
* :func:`dog_sampled` and :func:`dog_backward` - the dog paradox (Figures 2.9 and 2.10).
* :func:`linear_trajectory` - stability concepts on linear systems (Figure 2.7).
* :func:`flat_cubic_path` - point-to-point planning through the flat output (Figure 2.11).

Piecewise-constant unicycle motions are described by *segments* ``(v, w, duration)`` and
evaluated exactly with :func:`thesislib.models.unicycle_exact`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .._validate import (
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
)
from ..geometry import wrap_angle
from ..models import unicycle_exact

__all__ = [
    "Segment",
    "Manoeuvre",
    "run_segments",
    "parallel_parking",
    "disk_reconfiguration",
    "turn_decision",
    "turn_to_origin",
    "DogRun",
    "dog_sampled",
    "dog_backward",
    "linear_trajectory",
    "FlatPath",
    "flat_cubic_path",
]


@dataclass(frozen=True)
class Segment:
    """Constant unicycle inputs held for a time.

    Attributes
    ----------
    v : float
        Forward speed (m/s).
    w : float
        Turn rate (rad/s).
    duration : float
        How long the inputs are held (s, at least 0).
    """

    v: float
    w: float
    duration: float


@dataclass(frozen=True)
class Manoeuvre:
    """A sampled piecewise-constant motion of the unicycle (2.17).

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Sample times (s).
    q : numpy.ndarray, shape (K, 3)
        Poses at the sample times (headings not wrapped).
    u : numpy.ndarray, shape (K, 2)
        Inputs ``(v, w)`` in force at each sample.
    segments : tuple of Segment
        The segments the motion is made of.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    segments: tuple[Segment, ...]

    @property
    def final(self) -> np.ndarray:
        """The final configuration."""
        return self.q[-1]


def run_segments(q0, segments, samples_per_second: float = 50.0) -> Manoeuvre:
    """Evaluate a sequence of constant-input segments of the unicycle (2.17) exactly.

    Parameters
    ----------
    q0 : array_like, shape (3,)
        Initial pose.
    segments : sequence of Segment
        At least one segment, each with a finite duration of at least 0.
    samples_per_second : float, default 50.0
        Sampling density of the returned motion.

    Returns
    -------
    Manoeuvre
        The motion, evaluated with the closed form :func:`~thesislib.models.unicycle_exact`;
        one sample at rest (``t = [0]``, ``u = [[0, 0]]``) when every duration is 0.

    Raises
    ------
    ValueError
        If ``segments`` is empty or a duration is negative or not finite.
    """
    q = real_array(q0, "q0", shape=(3,))
    segments = tuple(segments)
    if not segments:
        raise ValueError("segments must contain at least one Segment")
    times, states, inputs = [np.array([0.0])], [q[None, :]], []
    t0 = 0.0
    for i, seg in enumerate(segments):
        if not (np.isfinite(seg.duration) and seg.duration >= 0):
            raise ValueError(f"segments[{i}].duration must be finite and >= 0")
        if seg.duration == 0:
            continue
        count = max(2, int(np.ceil(seg.duration * samples_per_second)) + 1)
        tau = np.linspace(0.0, seg.duration, count)[1:]
        arc = unicycle_exact(q, seg.v, seg.w, tau)
        times.append(t0 + tau)
        states.append(arc)
        inputs.append(np.tile([seg.v, seg.w], (tau.size, 1)))
        q, t0 = arc[-1], t0 + seg.duration
    if not inputs:           # every segment lasts 0 s: the unicycle stays where it is, at rest
        return Manoeuvre(np.array([0.0]), q[None, :], np.zeros((1, 2)), segments)
    u = np.vstack(inputs)
    return Manoeuvre(np.concatenate(times), np.vstack(states), np.vstack([u[:1], u]), segments)


def parallel_parking(lateral_offset: float = 0.8, turning_radius: float = 1.5,
                     speed: float = 0.5, forward_after: float = 0.0) -> Manoeuvre:
    """Parallel parking of the car (2.19) starting at the origin with heading 0.

    Reverse along an arc of radius ``R`` turning one way, then along an arc of the same
    radius turning the other way, each through the angle ``alpha`` with
    ``2 R (1 - cos alpha) = lateral_offset``: the car ends with its initial heading, displaced
    sideways by ``lateral_offset`` (to its right) and backwards by ``2 R sin alpha``.  An
    optional straight forward segment follows.

    Parameters
    ----------
    lateral_offset : float, default 0.8
        Sideways displacement (m), in ``(0, 4 R]``.
    turning_radius : float, default 1.5
        Radius ``R`` (m) of both arcs.
    speed : float, default 0.5
        Magnitude of the forward speed (m/s).
    forward_after : float, default 0.0
        Length (m) of the final forward segment.

    Returns
    -------
    Manoeuvre
        The motion sampled by :func:`run_segments`.

    Raises
    ------
    ValueError
        If ``lateral_offset`` exceeds ``4 R`` (two arcs cannot reach it) or an argument is
        not positive.
    """
    lateral_offset = positive_number(lateral_offset, "lateral_offset")
    turning_radius = positive_number(turning_radius, "turning_radius")
    speed = positive_number(speed, "speed")
    forward_after = nonnegative_number(forward_after, "forward_after")
    if lateral_offset > 4 * turning_radius:
        raise ValueError("lateral_offset must lie in (0, 4 turning_radius]")
    alpha = float(np.arccos(1.0 - lateral_offset / (2.0 * turning_radius)))
    arc_time = alpha * turning_radius / speed
    curvature = 1.0 / turning_radius
    # Reversing (v < 0) with curvature c turns at theta' = v c: c < 0 first raises theta.
    segments = [
        Segment(-speed, -speed * -curvature, arc_time),
        Segment(-speed, -speed * curvature, arc_time),
        Segment(speed, 0.0, forward_after / speed),
    ]
    return run_segments([0.0, 0.0, 0.0], segments)


def disk_reconfiguration(q_initial, q_final, speed: float = 1.0,
                         turn_rate: float = 1.0) -> Manoeuvre:
    """Example 3: rotate towards the goal, roll straight to it, rotate to the final heading.

    Each rotation takes the shorter way; the constraint (2.9) holds throughout because every
    segment is a motion of the unicycle (2.17).

    Parameters
    ----------
    q_initial, q_final : array_like, shape (3,)
        Initial and final pose of the disk.
    speed : float, default 1.0
        Rolling speed (m/s).
    turn_rate : float, default 1.0
        Turning speed (rad/s) of the rotations on the spot.

    Returns
    -------
    Manoeuvre
        The motion sampled by :func:`run_segments`.

    Raises
    ------
    ValueError
        If ``q_initial`` or ``q_final`` is not three finite numbers, or ``speed`` or ``turn_rate``
        not a positive number.
    """
    qi = real_array(q_initial, "q_initial", shape=(3,))
    qf = real_array(q_final, "q_final", shape=(3,))
    speed, turn_rate = positive_number(speed, "speed"), positive_number(turn_rate, "turn_rate")
    delta = qf[:2] - qi[:2]
    distance = float(np.hypot(*delta))
    heading = float(np.arctan2(delta[1], delta[0])) if distance > 0 else qi[2]

    def rotation(angle):
        return Segment(0.0, np.sign(angle) * turn_rate, abs(angle) / turn_rate)

    first = wrap_angle(heading - qi[2])
    last = wrap_angle(qf[2] - heading)
    segments = [rotation(first), Segment(speed, 0.0, distance / speed), rotation(last)]
    return run_segments(qi, segments)


def turn_decision(q, min_radius: float) -> str:
    """The discontinuous decision of Figure 2.8 for a car with minimum turning radius.

    Turning left is kept when the origin lies outside the left turning circle (an arc of
    radius ``min_radius`` followed by a straight line then reaches it); otherwise the car
    must turn right, away from the origin.

    Parameters
    ----------
    q : array_like, shape (3,)
        Pose of the car.
    min_radius : float
        Minimum turning radius (m).

    Returns
    -------
    str
        ``"left"`` or ``"right"``.

    Raises
    ------
    ValueError
        If ``q`` is not three finite numbers or ``min_radius`` not a positive number.
    """
    x, y, theta = real_array(q, "q", shape=(3,))
    min_radius = positive_number(min_radius, "min_radius")
    centre_left = np.array([x - min_radius * np.sin(theta), y + min_radius * np.cos(theta)])
    return "left" if np.hypot(*centre_left) >= min_radius else "right"


def turn_to_origin(q0, min_radius: float, speed: float = 1.0) -> Manoeuvre:
    """Arc of radius ``min_radius`` (side from :func:`turn_decision`), then straight to 0.

    Parameters
    ----------
    q0 : array_like, shape (3,)
        Initial pose of the car.
    min_radius : float
        Minimum turning radius (m).
    speed : float, default 1.0
        Forward speed (m/s).

    Returns
    -------
    Manoeuvre
        The motion sampled by :func:`run_segments`.

    Raises
    ------
    ValueError
        If the origin lies inside both turning circles, so no arc-line path reaches it.
    """
    q0 = real_array(q0, "q0", shape=(3,))
    side = 1.0 if turn_decision(q0, min_radius) == "left" else -1.0
    x, y, theta = q0
    centre = np.array([x - side * min_radius * np.sin(theta), y + side * min_radius * np.cos(theta)])
    distance = float(np.hypot(*centre))
    if distance < min_radius:
        raise ValueError("the origin lies inside both turning circles: no arc-line path")
    # Tangent points seen from the origin, and the heading of the car on the circle there.
    gamma = np.arctan2(-centre[1], -centre[0])
    best: tuple[np.ndarray, float] | None = None
    for sign in (1.0, -1.0):
        psi = gamma + sign * np.arccos(min_radius / distance)
        point = centre + min_radius * np.array([np.cos(psi), np.sin(psi)])
        heading = psi + side * np.pi / 2
        if np.dot(-point, [np.cos(heading), np.sin(heading)]) > 0:
            best = (point, heading)
    assert best is not None  # one of the two tangents is always traversed towards the origin
    point, heading = best
    turn = np.mod(side * (heading - theta), 2 * np.pi)
    w = side * speed / min_radius
    segments = [Segment(speed, w, turn * min_radius / speed),
                Segment(speed, 0.0, float(np.hypot(*point)) / speed)]
    return run_segments(q0, segments)


@dataclass(frozen=True)
class DogRun:
    """Positions of the runner, the cyclist and the dog on a common line, against time.

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Times (s).
    runner, cyclist, dog : numpy.ndarray, shape (K,)
        Positions (m) at those times.
    """

    t: np.ndarray
    runner: np.ndarray
    cyclist: np.ndarray
    dog: np.ndarray


def dog_sampled(delta: float, t_final: float = 1.0, speed: float = 1.0,
                samples_per_interval: int = 8) -> DogRun:
    """The dog of Figure 2.10: its decision is taken at ``t_i = i delta`` and held (CLSS).

    At each sampling instant the dog turns forward if it is at or behind the runner, turns
    back if it is at or ahead of the cyclist, and otherwise keeps its direction.  The runner
    moves at ``speed``, the cyclist at twice and the dog at three times that speed.

    Parameters
    ----------
    delta : float
        Sampling period (s).
    t_final : float, default 1.0
        Length of the run (s).
    speed : float, default 1.0
        Speed of the runner (m/s).
    samples_per_interval : int, default 8
        Samples per sampling period in the returned run.

    Returns
    -------
    DogRun

    Raises
    ------
    ValueError
        For bad input, or more than ``1e7`` samples (a ``delta`` far below ``t_final``).
    """
    delta, t_final = positive_number(delta, "delta"), positive_number(t_final, "t_final")
    speed = positive_number(speed, "speed")
    samples_per_interval = positive_integer(samples_per_interval, "samples_per_interval")
    if t_final / delta * samples_per_interval > 1e7:
        raise ValueError(f"t_final / delta * samples_per_interval = "
                         f"{t_final / delta * samples_per_interval:.3g} samples is more than "
                         "1e7: take a larger delta or fewer samples_per_interval")
    n_intervals = int(np.ceil(t_final / delta - 1e-12))
    times, dog = [0.0], [0.0]
    position, direction = 0.0, 1.0
    for i in range(n_intervals):
        t_i = i * delta
        if position <= speed * t_i:  # at t = 0 it is at both: it starts forward
            direction = 1.0
        elif position >= 2 * speed * t_i:
            direction = -1.0
        tau = np.linspace(0.0, min(delta, t_final - t_i), samples_per_interval + 1)[1:]
        times.extend(t_i + tau)
        dog.extend(position + 3 * speed * direction * tau)
        position = dog[-1]
    t = np.array(times)
    return DogRun(t, speed * t, 2 * speed * t, np.array(dog))


def dog_backward(final_position: float, t_final: float = 1.0, speed: float = 1.0,
                 moving_forward: bool = True, t_min: float = 1e-6) -> DogRun:
    """A dog trajectory of the continuous-time rule that ends at ``final_position``.

    Integrating backwards from ``t_final`` the dog meets the runner and the cyclist at times
    that shrink geometrically to zero (each forward leg doubles the time, each backward leg
    multiplies it by 5/4), so every final position between the runner and the cyclist is
    reached from the same initial data: the paradox of Figure 2.9.

    Parameters
    ----------
    final_position : float
        Where the dog is at ``t_final``; between the runner and the cyclist.
    t_final : float, default 1.0
        Final time (s).
    speed : float, default 1.0
        Speed of the runner (m/s).
    moving_forward : bool, default True
        Direction of the dog at ``t_final``.
    t_min : float, default 1e-6
        The backward integration stops below this time (the meetings accumulate at 0).

    Returns
    -------
    DogRun
        The meetings as samples, in increasing time, from ``t = 0``.

    Raises
    ------
    ValueError
        If ``final_position`` does not lie between the runner and the cyclist.
    """
    final_position = real_number(final_position, "final_position")
    t_final, speed = positive_number(t_final, "t_final"), positive_number(speed, "speed")
    t_min = positive_number(t_min, "t_min")
    lo, hi = speed * t_final, 2 * speed * t_final
    if not (lo <= final_position <= hi):
        raise ValueError(f"final_position must lie between the runner ({lo}) and the cyclist ({hi})")
    v = speed
    # Last meeting before t_final: with the runner if the dog ends moving forward.
    if moving_forward:
        t_meet = (3 * v * t_final - final_position) / (2 * v)
        at_runner = True
    else:
        t_meet = (final_position + 3 * v * t_final) / (5 * v)
        at_runner = False
    times, dog = [t_final], [final_position]
    t = t_meet
    while t > t_min:
        if t < times[-1]:  # a final position on the runner or the cyclist is itself a meeting
            times.append(t)
            dog.append((v if at_runner else 2 * v) * t)
        t = t * 4 / 5 if at_runner else t / 2
        at_runner = not at_runner
    times.append(0.0)
    dog.append(0.0)
    order = np.argsort(times)
    instants = np.array(times)[order]
    return DogRun(instants, v * instants, 2 * v * instants, np.array(dog)[order])


def linear_trajectory(A, x0, t) -> np.ndarray:
    """Solution ``x(t) = exp(A t) x0`` of ``x' = A x``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    x0 : array_like, shape (n,)
    t : float or array_like, shape (K,)
        Times (s).

    Returns
    -------
    numpy.ndarray, shape (K, n)

    Raises
    ------
    ValueError
        If ``A`` or ``x0`` holds a non-finite or non-real entry, ``A`` is not square or ``x0`` does
        not have one entry per row of ``A``.
    """
    A = np.atleast_2d(real_array(A, "A"))
    x0 = real_array(x0, "x0")
    if A.ndim != 2 or A.shape[0] != A.shape[1] or x0.shape != (A.shape[0],):
        raise ValueError("A must be square and x0 must have one entry per row of A")
    return np.array([expm(A * tk) @ x0 for tk in np.atleast_1d(t)])


@dataclass(frozen=True)
class FlatPath:
    """A point-to-point plan of :func:`flat_cubic_path`.

    Attributes
    ----------
    s : numpy.ndarray, shape (K,)
        Path parameter in ``[0, 1]``.
    q : numpy.ndarray, shape (K, 3)
        Poses along the path (headings unwrapped).
    v, w : numpy.ndarray, shape (K,)
        Geometric inputs (2.36) and (2.38) with ``s`` as time.
    """

    s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    w: np.ndarray


def flat_cubic_path(q_start, q_goal, k: float = 5.0, samples: int = 201) -> FlatPath:
    """Cubic Cartesian polynomials through the flat output (x, y), after [SSVO09].

    ``x(s) = s^3 x_f - (s-1)^3 x_i + a_x s^2 (s-1) + b_x s (s-1)^2`` (likewise ``y``) with
    ``a = k (cos, sin)(theta_f) - 3 p_f`` and ``b = k (cos, sin)(theta_i) + 3 p_i``, so that
    the path leaves ``q_start`` and enters ``q_goal`` with their headings (``k > 0``).
    The geometric inputs follow from (2.36) and (2.38) with ``s`` as time.

    Parameters
    ----------
    q_start, q_goal : array_like, shape (3,)
        End poses.
    k : float, default 5.0
        Speed of the path at both ends; larger values keep the end headings longer.
    samples : int, default 201
        Number of samples of ``s``.

    Returns
    -------
    FlatPath

    Raises
    ------
    ValueError
        For bad input, or if the path has a cusp at a sample (the speed vanishes, to within
        ``1e-8`` of its largest value): there ``w`` of (2.38) is undefined.
    """
    qi = real_array(q_start, "q_start", shape=(3,))
    qf = real_array(q_goal, "q_goal", shape=(3,))
    k = positive_number(k, "k")
    samples = positive_integer(samples, "samples")
    s = np.linspace(0.0, 1.0, samples)
    a = k * np.array([np.cos(qf[2]), np.sin(qf[2])]) - 3 * qf[:2]
    b = k * np.array([np.cos(qi[2]), np.sin(qi[2])]) + 3 * qi[:2]
    S = s[:, None]
    p = S**3 * qf[:2] - (S - 1) ** 3 * qi[:2] + a * S**2 * (S - 1) + b * S * (S - 1) ** 2
    dp = 3 * S**2 * qf[:2] - 3 * (S - 1) ** 2 * qi[:2] + a * (3 * S**2 - 2 * S) + b * (
        3 * S**2 - 4 * S + 1)
    ddp = 6 * S * qf[:2] - 6 * (S - 1) * qi[:2] + a * (6 * S - 2) + b * (6 * S - 4)
    speed2 = np.sum(dp**2, axis=1)
    v = np.sqrt(speed2)
    cusp = v <= 1e-8 * np.max(v)
    if np.any(cusp):
        raise ValueError(f"the path from q_start to q_goal with k={k} has a cusp (the speed "
                         f"vanishes) at s = {s[np.argmax(cusp)]:.6g}, where (2.38) divides by "
                         "zero: choose another k or other poses")
    w = (ddp[:, 1] * dp[:, 0] - ddp[:, 0] * dp[:, 1]) / speed2
    theta = np.unwrap(np.arctan2(dp[:, 1], dp[:, 0]))
    return FlatPath(s, np.column_stack([p, theta]), v, w)
