"""The formation tree (Section 7.4.3, Figure 7.2): vehicles, their parents and desired offsets.

The formation is a directed tree rooted at a (fictitious) reference vehicle: every other
vehicle has one parent and a desired position relative to it, measured in the frame of the
reference vehicle (``z1`` along its heading, ``z2`` to its left, Figure 7.1).
:meth:`Formation.targets` places the formation in the world, e.g. to give the targets of a
reorganisation (:func:`thesislib.reorg.reorganize`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import positive_integer, positive_number, real_array, real_number
from ..geometry import rotation_matrix

__all__ = [
    "REFERENCE",
    "Edge",
    "Formation",
    "v_formation_offsets",
]

#: Default name of the root of the formation tree.
REFERENCE = "ref"


@dataclass(frozen=True)
class Edge:
    """A connection of the formation tree.

    Parameters
    ----------
    parent, child : str
        Vehicle names; ``parent`` may be the reference vehicle.
    offset : (2,) sequence
        Desired position of ``child`` relative to ``parent`` in the reference vehicle's frame
        (m): ``offset[0]`` along the reference heading, ``offset[1]`` to its left.
    margin : (2,) sequence
        Half-widths of the box (7.25): ``|z^child - z^parent - offset| <= margin`` entrywise,
        i.e. the minimum and maximum distance to the parent along each axis (m).

    Raises
    ------
    ValueError
        If a vehicle name is empty or not a string, ``offset`` or ``margin`` is not two
        finite numbers, or a margin is not positive.
    """

    parent: str
    child: str
    offset: tuple = (0.0, 0.0)
    margin: tuple = (0.5, 0.5)

    def __post_init__(self):
        for name in ("parent", "child"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{name} must be a non-empty vehicle name")
        offset = real_array(self.offset, "offset", shape=(2,))
        margin = real_array(self.margin, "margin", shape=(2,))
        if np.any(margin <= 0):
            raise ValueError(f"margin must be two positive numbers; got {self.margin!r}")
        object.__setattr__(self, "offset", tuple(float(v) for v in offset))
        object.__setattr__(self, "margin", tuple(float(v) for v in margin))


@dataclass(frozen=True)
class Formation:
    """A formation: ``vehicles`` connected by ``edges`` into a tree rooted at ``reference``.

    Validation: every edge names known vehicles (or the reference as a parent), every vehicle
    has exactly one parent, following parents from any vehicle reaches the reference (no
    cycles), and no two vehicles have one desired position.  Each failure raises
    ``ValueError`` naming the vehicle.

    Attributes
    ----------
    vehicles : tuple of str
        Vehicle names, distinct.
    edges : tuple of Edge
        One edge per vehicle, from its parent.
    reference : str, default "ref"
        Name of the (fictitious) reference vehicle at the root.

    Raises
    ------
    ValueError
        If ``vehicles`` is not a sequence of distinct non-empty names or lists the
        reference, an edge is not an :class:`Edge` or names an unknown vehicle, a vehicle
        has no parent or two, the edges form a cycle, or two vehicles have one desired
        position.
    """

    vehicles: tuple
    edges: tuple
    reference: str = REFERENCE
    _parent_edges: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if isinstance(self.vehicles, str) or not all(isinstance(v, str) and v for v in self.vehicles):
            raise ValueError(f"vehicles must be a sequence of non-empty names, e.g. ('A', 'B'); "
                             f"got {self.vehicles!r}")
        if isinstance(self.edges, Edge) or isinstance(self.edges, str):
            raise ValueError(f"edges must be a sequence of Edge objects; got {self.edges!r}")
        vehicles = tuple(self.vehicles)
        edges = tuple(self.edges)
        object.__setattr__(self, "vehicles", vehicles)
        object.__setattr__(self, "edges", edges)
        if not vehicles:
            raise ValueError("vehicles must name at least one vehicle")
        if len(set(vehicles)) != len(vehicles):
            raise ValueError(f"vehicles must be distinct; got {vehicles}")
        if self.reference in vehicles:
            raise ValueError(f"the reference {self.reference!r} must not be listed in vehicles")
        known = set(vehicles)
        parents: dict[str, Edge] = {}
        for edge in edges:
            if not isinstance(edge, Edge):
                raise ValueError(f"edges must be Edge objects; got {edge!r}")
            if edge.child not in known:
                raise ValueError(f"edges: unknown vehicle {edge.child!r} (vehicles are {vehicles})")
            if edge.parent not in known and edge.parent != self.reference:
                raise ValueError(f"edges: unknown vehicle {edge.parent!r} (vehicles are {vehicles})")
            if edge.child in parents:
                raise ValueError(f"edges: vehicle {edge.child!r} has two parents, "
                                 f"{parents[edge.child].parent!r} and {edge.parent!r}")
            parents[edge.child] = edge
        for vehicle in vehicles:
            if vehicle not in parents:
                raise ValueError(f"edges: vehicle {vehicle!r} has no parent")
            seen, node = {vehicle}, vehicle
            while node != self.reference:
                node = parents[node].parent
                if node in seen:
                    raise ValueError(f"edges: cycle through vehicle {vehicle!r}; the formation "
                                     "must be a tree rooted at the reference")
                seen.add(node)
        object.__setattr__(self, "_parent_edges", parents)
        # (the reference is fictitious: a vehicle may hold its place)
        places = {v: self.desired_position(v) for v in vehicles}
        names = list(places)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if np.linalg.norm(places[a] - places[b]) <= 1e-9 * (
                        1.0 + np.linalg.norm(places[a])):
                    raise ValueError(f"edges: {a!r} and {b!r} have one place in the formation "
                                     f"({places[a].tolist()}); two vehicles cannot hold one "
                                     "place: give the edges distinct offsets")

    def edge(self, vehicle: str) -> Edge:
        """The edge from ``vehicle``'s parent to ``vehicle``.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        Edge

        Raises
        ------
        ValueError
            If ``vehicle`` is not a vehicle of the formation.
        """
        self._check(vehicle)
        return self._parent_edges[vehicle]

    def parent(self, vehicle: str) -> str:
        """The parent ``P_i`` of ``vehicle``.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        str
            A vehicle or the reference.

        Raises
        ------
        ValueError
            If ``vehicle`` is not a vehicle of the formation.
        """
        return self.edge(vehicle).parent

    def children(self, vehicle: str) -> tuple:
        """The vehicles whose parent is ``vehicle``.

        Parameters
        ----------
        vehicle : str
            A vehicle or the reference.

        Returns
        -------
        tuple of str

        Raises
        ------
        ValueError
            If ``vehicle`` is neither a vehicle of the formation nor the reference.
        """
        if vehicle != self.reference:
            self._check(vehicle)
        return tuple(v for v in self.vehicles if self._parent_edges[v].parent == vehicle)

    def depth(self, vehicle: str) -> int:
        """Number of edges between ``vehicle`` and the reference.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        int

        Raises
        ------
        ValueError
            If ``vehicle`` is not a vehicle of the formation.
        """
        self._check(vehicle)
        depth, node = 0, vehicle
        while node != self.reference:
            node, depth = self._parent_edges[node].parent, depth + 1
        return depth

    @property
    def order(self) -> tuple:
        """The vehicles root first: every parent comes before its children."""
        return tuple(sorted(self.vehicles, key=lambda v: (self.depth(v), self.vehicles.index(v))))

    def desired_position(self, vehicle: str) -> np.ndarray:
        """Desired position of ``vehicle`` in the reference vehicle's frame.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        numpy.ndarray, shape (2,)
            The sum of the offsets along its path to the root.

        Raises
        ------
        ValueError
            If ``vehicle`` is neither a vehicle of the formation nor the reference.
        """
        if vehicle == self.reference:
            return np.zeros(2)
        edge = self.edge(vehicle)
        return self.desired_position(edge.parent) + np.asarray(edge.offset)

    def desired_positions(self) -> np.ndarray:
        """Desired positions of ``vehicles``, in that order.

        Returns
        -------
        numpy.ndarray, shape (M, 2)
        """
        return np.array([self.desired_position(v) for v in self.vehicles])

    def targets(self, pose) -> np.ndarray:
        """World positions of the vehicles' places when the reference vehicle is at ``pose``.

        The place of vehicle ``i`` is ``p + R(theta) c_i``, with ``c_i`` its desired position
        (:meth:`desired_position`) in the reference vehicle's frame: the formation moved to
        ``(x, y)`` and turned by ``theta``.  These are the targets a reorganisation into this
        formation drives to (:func:`thesislib.reorg.reorganize`).

        Parameters
        ----------
        pose : array_like, shape (3,)
            The reference vehicle's world pose ``(x, y, theta)`` (m, m, rad).

        Returns
        -------
        numpy.ndarray, shape (M, 2)
            One row per vehicle, in the order of ``vehicles``.

        Raises
        ------
        ValueError
            If ``pose`` is not three finite numbers.

        Examples
        --------
        >>> Formation.diamond(spacing=2.0).targets((16.0, 0.0, 0.0)).tolist()
        [[16.0, 0.0], [14.0, 2.0], [14.0, -2.0], [12.0, 0.0]]
        >>> turned = Formation.diamond(spacing=1.0).targets((1.0, 2.0, np.pi))
        >>> bool(np.allclose(turned, [[1.0, 2.0], [2.0, 1.0], [2.0, 3.0], [3.0, 2.0]]))
        True
        """
        pose = real_array(pose, "pose", shape=(3,))
        return pose[:2] + self.desired_positions() @ rotation_matrix(pose[2]).T

    def _check(self, vehicle: str) -> None:
        if vehicle not in self._parent_edges:
            raise ValueError(f"vehicle: unknown vehicle {vehicle!r} (vehicles are {self.vehicles})")

    @classmethod
    def diamond(cls, spacing: float = 1.0, margin: float = 0.5) -> Formation:
        """Four vehicles in a diamond behind the reference, a tree of depth three.

        The leader ``L`` sits on the reference, the wings ``A`` (left) and ``B`` (right) at
        ``(-spacing, +-spacing)`` from ``L``, and the tail ``C`` at ``(-spacing, -spacing)`` from
        ``A``.

        Parameters
        ----------
        spacing : float, default 1.0
            Distance (m) along each axis between a vehicle and its parent.
        margin : float, default 0.5
            Half-width (m) of every vehicle's distance box (7.25).

        Returns
        -------
        Formation

        Raises
        ------
        ValueError
            If ``spacing`` or ``margin`` is not a positive number.
        """
        s = positive_number(spacing, "spacing")
        m = (positive_number(margin, "margin"),) * 2
        return cls(vehicles=("L", "A", "B", "C"), edges=(
            Edge(REFERENCE, "L", (0.0, 0.0), m), Edge("L", "A", (-s, s), m),
            Edge("L", "B", (-s, -s), m), Edge("A", "C", (-s, -s), m)))

    @classmethod
    def v_shape(cls, n_vehicles: int = 5, spacing: float = 1.0, half_angle: float = np.pi / 6,
                margin: float = 0.5) -> Formation:
        """A V of ``n_vehicles``.

        The leader ``L`` sits on the reference and the followers on two arms (positions of
        :func:`v_formation_offsets`), each arm a chain in which every follower's parent is the
        vehicle ahead of it on the same arm.

        Parameters
        ----------
        n_vehicles : int, default 5
            Number of vehicles, the leader included.
        spacing : float, default 1.0
            Distance (m) between neighbours on an arm.
        half_angle : float, default pi/6
            Opening of each arm (rad).
        margin : float, default 0.5
            Half-width (m) of every vehicle's distance box (7.25).

        Returns
        -------
        Formation

        Raises
        ------
        ValueError
            If ``n_vehicles`` is not a positive integer, ``spacing`` or ``margin`` not a
            positive number, or ``half_angle`` outside ``(0, pi/2)``.
        """
        margin = positive_number(margin, "margin")
        positions = v_formation_offsets(n_vehicles, spacing, half_angle)
        names = ["L"] + [f"{'left' if k % 2 else 'right'}{(k + 1) // 2}"
                         for k in range(1, len(positions))]
        edges = [Edge(REFERENCE, "L", (0.0, 0.0), (margin, margin))]
        for k in range(1, len(positions)):
            parent = 0 if k <= 2 else k - 2
            offset = positions[k] - positions[parent]
            edges.append(Edge(names[parent], names[k], tuple(offset), (margin, margin)))
        return cls(vehicles=tuple(names), edges=tuple(edges))


def v_formation_offsets(n_vehicles: int, spacing: float = 1.0,
                        half_angle: float = np.pi / 6) -> np.ndarray:
    """Desired positions of a V formation in the leader's frame.

    The leader sits at the origin heading along +x; follower ``k`` (``k = 1, 2, ...``) sits on
    the arm ``(-1)^k`` (left, right, left, ...) at distance ``ceil(k / 2) * spacing`` from the
    leader, the arms opening backwards at ``half_angle`` from the -x axis.

    Parameters
    ----------
    n_vehicles : int
        Number of vehicles, the leader included.
    spacing : float, default 1.0
        Distance (m) between neighbours on an arm.
    half_angle : float, default pi/6
        Opening of each arm from the -x axis (rad).

    Returns
    -------
    numpy.ndarray, shape (n_vehicles, 2)

    Raises
    ------
    ValueError
        If ``n_vehicles`` is not a positive integer, ``spacing`` not a positive number, or
        ``half_angle`` outside ``(0, pi/2)``.
    """
    n_vehicles = positive_integer(n_vehicles, "n_vehicles")
    spacing = positive_number(spacing, "spacing")
    half_angle = real_number(half_angle, "half_angle")
    if not 0 < half_angle < np.pi / 2:
        raise ValueError(f"half_angle must lie in (0, pi/2); got {half_angle}")
    offsets = np.zeros((int(n_vehicles), 2))
    for k in range(1, int(n_vehicles)):
        rank, side = (k + 1) // 2, (1 if k % 2 else -1)
        offsets[k] = rank * spacing * np.array([-np.cos(half_angle), side * np.sin(half_angle)])
    return offsets


