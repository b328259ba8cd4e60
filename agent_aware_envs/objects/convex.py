"""Convex pieces of a model's collision geometry, made once per mesh and cached.

PhysX collides with convex shapes only, and the controller's distance model with boxes and
cylinders fitted to convex shapes. :func:`convex_pieces` turns one collision mesh into
convex pieces:

1. the mesh is split into its connected components;
2. a component that is flat (thinner than :data:`FLAT_BELOW`, a panel) becomes a box
   :data:`THIN_PANEL` thick, so it still blocks;
3. a component that is convex as it is (:func:`_convex`) becomes its hull;
4. any other component (a body with a cavity, a bar on two posts) is cut
   into convex pieces by CoACD (``pip install coacd``, ManiSkill's choice for PartNet-Mobility), at a
   concavity ``threshold``; a small part (a handle, a knob: under :data:`SMALL_PART` across) at the
   finer of that and :data:`SMALL_PART_THRESHOLD`, so the room a finger hooks into stays empty.

The pieces are written as one OBJ file each under :func:`cache_dir`, keyed by the
mesh's content and the threshold, with how long CoACD took: a model is cut once per
machine, and later loads read the files.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

COACD_THRESHOLD = 0.05
"""CoACD's concavity threshold (its default): lower cuts finer, into more pieces, and takes longer."""
CONVEX_TOLERANCE = 0.02
"""A closed component whose convex hull exceeds its volume by at most this share is convex; an open one whose
vertices lie no deeper inside its hull than this share of the hull's size."""
SMALL_PART = 0.4
"""A component whose bounds' diagonal is under this (m) is a small part, cut finer."""
SMALL_PART_THRESHOLD = 0.02
"""CoACD's threshold for a small part at most: CoACD measures concavity relative to the part's size, and at its
default 0.05 a bent-rod handle 4 cm deep kept 2.3 of its 2.5 cm of room (at 0.02: all of it, in 2.2 s;
``docs/experiments/2026-12-24-handle-room.md``)."""
FLAT_BELOW = 0.001
"""A component thinner than this (m) along its thinnest direction is a flat panel."""
THIN_PANEL = 0.004
"""Thickness (m) of the box a flat panel becomes."""
CACHE_ENV = "AAE_CACHE_DIR"
"""Names the cache folder; default ``~/.cache/agent-aware-envs``."""
_LAYOUT = "3"
"""Part of every cache key: a change to how pieces are made makes new entries."""


def cache_dir() -> Path:
    """The folder the convex pieces are cached in: ``$AAE_CACHE_DIR/convex`` (default ``~/.cache/agent-aware-envs``)."""
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "agent-aware-envs") / "convex"


@dataclass(frozen=True)
class ConvexPieces:
    """A collision mesh as convex pieces.

    Attributes:
        files: one OBJ file per piece (the mesh's frame), in the cache.
        vertices: each piece's vertices (V, 3), the mesh's frame.
        components: connected components of the mesh.
        decomposed: components CoACD cut.
        flat: components (or CoACD pieces) made thin boxes.
        seconds: CoACD's time on this mesh when it was first cut (0 where nothing was cut).
        cached: whether the pieces were read from the cache.
    """

    files: tuple[Path, ...]
    vertices: tuple[np.ndarray, ...]
    components: int
    decomposed: int
    flat: int
    seconds: float
    cached: bool


def _frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Principal axes of ``points`` (N, 3): (centre (3,), axes (3, 3) as columns, extents (3,)), thinnest last."""
    centre = points.mean(axis=0)
    _, _, rows = np.linalg.svd(points - centre, full_matrices=False)
    axes = rows.T
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    local = (points - centre) @ axes
    low, high = local.min(axis=0), local.max(axis=0)
    return centre + axes @ ((low + high) / 2), axes, high - low


def thin_box(points: np.ndarray) -> trimesh.Trimesh:
    """The box around flat ``points`` (N, 3), :data:`THIN_PANEL` thick across their plane."""
    centre, axes, extents = _frame(points)
    extents = np.maximum(extents, [THIN_PANEL, THIN_PANEL, THIN_PANEL])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = axes, centre
    return trimesh.creation.box(extents=extents, transform=pose)


def is_flat(points: np.ndarray) -> bool:
    """Whether ``points`` (N, 3) lie within :data:`FLAT_BELOW` of one plane (or a line, or a point)."""
    return len(points) < 4 or float(_frame(points)[2][2]) < FLAT_BELOW


def _solid(vertices: np.ndarray) -> tuple[trimesh.Trimesh, bool]:
    """A convex piece from a convex point set: its hull, or a thin box where it is flat; and whether it was flat."""
    if is_flat(vertices):
        return thin_box(vertices), True
    return trimesh.Trimesh(vertices).convex_hull, False


def _convex(component: trimesh.Trimesh, hull: trimesh.Trimesh) -> bool:
    """Whether a component is convex as it is.

    A closed one is when its hull's volume exceeds its own by at most :data:`CONVEX_TOLERANCE`; an open one (a
    triangle soup, as scanned or exported meshes often are) when none of its vertices lies inside its hull by more
    than :data:`CONVEX_TOLERANCE` of the hull's size (a cavity's inner walls do).
    """
    if component.is_watertight:
        return hull.volume - abs(component.volume) <= CONVEX_TOLERANCE * hull.volume
    normals, offsets = np.asarray(hull.face_normals), np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
    depth = -(np.asarray(component.vertices) @ normals.T - offsets).max(axis=1)  # how far inside each vertex lies
    return float(depth.max()) <= CONVEX_TOLERANCE * float(np.linalg.norm(hull.extents))


def _key(mesh: trimesh.Trimesh, threshold: float) -> str:
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    digest.update(f"{threshold!r} {_LAYOUT}".encode())
    return digest.hexdigest()[:32]


def _cut(component: trimesh.Trimesh, threshold: float) -> list[np.ndarray]:
    """CoACD's convex pieces (vertex arrays) of one component."""
    try:
        import coacd
    except ImportError:
        raise ImportError("a non-convex collision mesh is cut into convex pieces by CoACD: pip install coacd") from None
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(component.vertices), np.asarray(component.faces)),
                            threshold=threshold, seed=0)
    return [np.asarray(vertices) for vertices, _ in parts]


def convex_pieces(mesh: trimesh.Trimesh, threshold: float = COACD_THRESHOLD) -> ConvexPieces:
    """The convex pieces of collision mesh ``mesh`` (see the module docstring), from the cache where it has them."""
    folder = cache_dir() / _key(mesh, threshold)
    if (folder / "index.json").is_file():
        return _read(folder, cached=True)
    solids, decomposed, flat, seconds = [], 0, 0, 0.0
    components = mesh.split(only_watertight=False) or [mesh]
    for component in components:
        points = np.asarray(component.vertices)
        if is_flat(points):
            solids.append(thin_box(points))
            flat += 1
            continue
        hull = component.convex_hull
        if _convex(component, hull):
            solids.append(hull)
            continue
        start = time.perf_counter()
        small = float(np.linalg.norm(np.ptp(points, axis=0))) < SMALL_PART
        cut = _cut(component, min(threshold, SMALL_PART_THRESHOLD) if small else threshold)
        seconds += time.perf_counter() - start
        decomposed += 1
        for vertices in cut:
            solid, was_flat = _solid(vertices)
            solids.append(solid)
            flat += was_flat
    # written to a private folder, then renamed into place: a worker reading the cache never sees half an entry
    staging = folder.with_name(f"{folder.name}.{os.getpid()}.tmp")
    staging.mkdir(parents=True, exist_ok=True)
    names = [f"piece-{k:03d}.obj" for k in range(len(solids))]
    for name, solid in zip(names, solids, strict=True):
        solid.export(staging / name)
    (staging / "index.json").write_text(json.dumps(dict(files=names, components=len(components), decomposed=decomposed,
                                                        flat=flat, seconds=seconds, threshold=threshold)))
    try:
        staging.rename(folder)
    except OSError:  # another process cached the same mesh meanwhile: keep its entry
        for path in staging.iterdir():
            path.unlink()
        staging.rmdir()
    return _read(folder, cached=False)


def _read(folder: Path, cached: bool) -> ConvexPieces:
    """A cache entry; the vertices as the files hold them, so a first load and a later one see the same pieces."""
    record = json.loads((folder / "index.json").read_text())
    files = tuple(folder / name for name in record["files"])
    vertices = tuple(np.asarray(trimesh.load(f, force="mesh", process=False).vertices) for f in files)
    return ConvexPieces(files, vertices, record["components"], record["decomposed"], record["flat"], record["seconds"],
                        cached)
