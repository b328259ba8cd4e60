"""Where a finger hooks a handle: the room between a door's face and the back of its handle's bar.

The room is measured on the convex shapes themselves, not on their bounds, so a bar on two posts whose
posts reach as far forward as the bar, or a bent rod cut into pieces that each hold a bend, gives the
room the finger has. In the object frame (front at +x, the part closed):

1. the handle's footprint across the front (y, z) is sampled by lines along x: :data:`STATIONS` along
   its long side, :data:`ACROSS` across it;
2. each line is clipped by every convex shape (:func:`line_interval`); at one station along the bar,
   the room is the least distance from the face to the first solid any of its lines meets (the bar's
   back-most point there), and the front the most forward solid;
3. the hook goes to the station nearest the footprint's middle whose room is within :data:`ROOM_SLACK`
   of the largest: between two posts, the middle of the bar; on a knob, beside its stem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

STATIONS = 61
"""Lines along the handle's long side."""
ACROSS = 21
"""Lines across the handle at each station."""
ROOM_SLACK = 0.002
"""A station whose room is within this (m) of the largest is as good a place for the hook."""


@dataclass(frozen=True)
class ConvexShape:
    """A convex solid as half-spaces: the points ``x`` with ``normals @ x <= offsets``.

    Attributes:
        normals: (F, 3) outward unit normals of the hull's faces.
        offsets: (F,) each face's distance along its normal from the origin.
    """

    normals: np.ndarray
    offsets: np.ndarray

    @classmethod
    def hull_of(cls, vertices: np.ndarray) -> ConvexShape:
        """The convex hull of ``vertices`` (V, 3)."""
        hull = trimesh.Trimesh(np.asarray(vertices, float)).convex_hull
        normals = np.asarray(hull.face_normals)
        return cls(normals, np.einsum("ij,ij->i", normals, hull.triangles[:, 0]))


def line_interval(shape: ConvexShape, point: np.ndarray, direction: np.ndarray) -> tuple[float, float] | None:
    """The parameters (t0, t1) where the line ``point + t direction`` is inside ``shape``; None where it misses."""
    rates, heights = shape.normals @ direction, shape.offsets - shape.normals @ point
    parallel = np.abs(rates) < 1e-12
    if np.any(heights[parallel] < -1e-9):
        return None
    limits = heights[~parallel] / rates[~parallel]
    entering = rates[~parallel] < 0
    low = float(limits[entering].max()) if entering.any() else -np.inf
    high = float(limits[~entering].min()) if (~entering).any() else np.inf
    return (low, high) if low < high else None


@dataclass(frozen=True)
class HandleRoom:
    """Where the finger hooks a handle (object frame, front at +x, closed).

    Attributes:
        gap: the room (m) between the face and the bar's back at the hook; 0 where nothing stands off the face.
        hook: (3,) the hook point, in the middle of that room.
        front: (3,) the handle's front in front of the hook point.
        entry: (3,) the direction the finger enters the room along: down across a horizontal bar, sideways across
            an upright one.
    """

    gap: float
    hook: np.ndarray
    front: np.ndarray
    entry: tuple[float, float, float]


def _station(shapes: list[ConvexShape], face: float, across: np.ndarray) -> tuple[float, float, float] | None:
    """(room, front x, middle across) at one station, from lines through ``across`` (N, 3) points at x = 0."""
    backs, fronts, hits = [], [], []
    for point in across:
        intervals = [i for i in (line_interval(s, point, np.array([1.0, 0.0, 0.0])) for s in shapes) if i is not None]
        if intervals:
            backs.append(min(low for low, _ in intervals))
            fronts.append(max(high for _, high in intervals))
            hits.append(point)
    if not hits:
        return None
    middle = (hits[0] + hits[-1]) / 2
    return max(min(backs) - face, 0.0), max(fronts), middle


def handle_room(handle: list[np.ndarray], face: float) -> HandleRoom:
    """The room behind a handle made of the convex pieces ``handle`` before a face at x = ``face``.

    ``handle``: each piece's (V, 3) vertices.
    """
    shapes = [ConvexShape.hull_of(v) for v in handle]
    points = np.concatenate(handle)
    low, high = points.min(0), points.max(0)
    long_axis = 1 if high[1] - low[1] >= high[2] - low[2] else 2
    cross_axis = 3 - long_axis
    stations = []
    for a in np.linspace(low[long_axis], high[long_axis], STATIONS + 2)[1:-1]:
        across = np.zeros((ACROSS, 3))
        across[:, long_axis] = a
        across[:, cross_axis] = np.linspace(low[cross_axis], high[cross_axis], ACROSS + 2)[1:-1]
        found = _station(shapes, face, across)
        if found is not None:
            stations.append((a, *found))
    entry = (0.0, 0.0, -1.0) if long_axis == 1 else (0.0, -1.0, 0.0)
    if not stations:  # no line met the handle (a sliver thinner than the lines' spacing): its front, no room
        front = np.array([high[0], *((low[1:] + high[1:]) / 2)])
        return HandleRoom(0.0, front, front, entry)
    best = max(room for _, room, _, _ in stations)
    middle = (low[long_axis] + high[long_axis]) / 2
    _, room, front_x, point = min((s for s in stations if s[1] >= best - ROOM_SLACK), key=lambda s: abs(s[0] - middle))
    hook = point.copy()
    hook[0] = face + room / 2 if room > 0 else front_x
    front = point.copy()
    front[0] = front_x
    return HandleRoom(float(room), hook, front, entry)
