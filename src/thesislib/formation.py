"""Formation geometry (Chapter 7).

So far this module holds the V shape used for Figure 1.1; the formation tree, the relative
models and the two-layer loop of Chapter 7 belong here too.
"""

from __future__ import annotations

import numpy as np

__all__ = ["v_formation_offsets"]


def v_formation_offsets(n_vehicles: int, spacing: float = 1.0,
                        half_angle: float = np.pi / 6) -> np.ndarray:
    """Desired positions of a V formation in the leader's frame, shape ``(n_vehicles, 2)``.

    The leader sits at the origin heading along +x; follower ``k`` (``k = 1, 2, ...``) sits on
    the arm ``(-1)^k`` (left, right, left, ...) at distance ``ceil(k / 2) * spacing`` from the
    leader, the arms opening backwards at ``half_angle`` from the -x axis.
    """
    if int(n_vehicles) != n_vehicles or n_vehicles < 1:
        raise ValueError(f"n_vehicles must be a positive integer; got {n_vehicles}")
    if not spacing > 0:
        raise ValueError(f"spacing must be positive; got {spacing}")
    if not 0 < half_angle < np.pi / 2:
        raise ValueError(f"half_angle must lie in (0, pi/2); got {half_angle}")
    offsets = np.zeros((int(n_vehicles), 2))
    for k in range(1, int(n_vehicles)):
        rank, side = (k + 1) // 2, (1 if k % 2 else -1)
        offsets[k] = rank * spacing * np.array([-np.cos(half_angle), side * np.sin(half_angle)])
    return offsets
