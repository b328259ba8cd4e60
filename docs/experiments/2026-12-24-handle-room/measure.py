"""The room behind one-piece handles before and after CoACD's cut, at several thresholds (the record's table).

Each handle is built with a known room (m) between the door's face (x = 0) and its bar's back, front at +x.
After the cut, the room is measured by `agent_aware_envs.objects.handle.handle_room` on the convex pieces
themselves (what PhysX collides with) and on the boxes and cylinders the loader fits to them (what the
controller's distance model sees). Usage: python measure.py > measure.log
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests"))
from asset_models import BAR_THICKNESS, bar_handle_mesh, cell_mesh  # noqa: E402

from agent_aware_envs.objects import convex  # noqa: E402
from agent_aware_envs.objects.geometry import primitive_mesh  # noqa: E402
from agent_aware_envs.objects.handle import handle_room  # noqa: E402
from agent_aware_envs.objects.partnet import _fit  # noqa: E402

THRESHOLDS = (0.05, 0.03, 0.02, 0.01)


def knob(stem_length: float) -> trimesh.Trimesh:
    """A mushroom knob, one closed mesh of revolution about x: a 6 mm stem under a 20 mm head."""
    profile = [(0.0, 0.006), (stem_length, 0.006), (stem_length, 0.02), (stem_length + 0.012, 0.02),
               (stem_length + 0.02, 0.012)]
    sides, rings = 24, []
    angles = np.linspace(0, 2 * math.pi, sides, endpoint=False)
    for x, r in profile:
        rings.append(np.stack([np.full(sides, x), r * np.cos(angles), r * np.sin(angles)], axis=1))
    vertices = np.concatenate([*rings, [[0.0, 0, 0], [profile[-1][0], 0, 0]]])
    faces = []
    for k in range(len(profile) - 1):
        for s in range(sides):
            a, b, c, d = (k * sides + s, k * sides + (s + 1) % sides,
                          (k + 1) * sides + s, (k + 1) * sides + (s + 1) % sides)
            faces += [[a, d, b], [a, c, d]]
    first, last = len(profile) * sides, len(profile) * sides + 1
    for s in range(sides):
        faces += [[first, s, (s + 1) % sides], [last, (len(profile) - 1) * sides + (s + 1) % sides,
                                                 (len(profile) - 1) * sides + s]]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def shapes() -> dict[str, tuple[trimesh.Trimesh, float]]:
    """{name: (handle mesh, the room it was built with (m))}, the face at x = 0."""
    made = {}
    for section in ("rod", "square"):
        for depth in (0.04, 0.05, 0.07):
            made[f"{section} bar on posts, {depth * 100:.0f} cm deep"] = (
                bar_handle_mesh(section, depth, 0.3, 0.0, 0.0), depth - BAR_THICKNESS)
    for stem in (0.02, 0.03):
        made[f"knob on a {stem * 100:.0f} cm stem"] = (knob(stem), stem)
    return made


def fused_door(room: float) -> trimesh.Trimesh:
    """A 2 cm door and a square bar on two posts as one closed mesh (the face at x = 0.02)."""
    t, length = 0.02, 0.3
    xs = [0.0, 0.02, 0.02 + room, 0.02 + room + t]
    ys = [-0.3, -length / 2, -length / 2 + t, length / 2 - t, length / 2, 0.3]
    zs = [-0.2, -t / 2, t / 2, 0.2]
    return cell_mesh(xs, ys, zs, lambda i, j, k: i == 0 or (k == 1 and (i == 2 and 1 <= j <= 3 or j in (1, 3))))


def recessed(depth: float) -> trimesh.Trimesh:
    """A 4 cm door with a grip pocket ``depth`` deep, 12 cm wide and 3 cm high, cut into its face (at x = 0.04)."""
    xs = [0.0, 0.04 - depth, 0.04]
    ys = [-0.3, -0.06, 0.06, 0.3]
    zs = [-0.2, 0.1, 0.13, 0.2]
    return cell_mesh(xs, ys, zs, lambda i, j, k: not (i == 1 and j == 1 and k == 1))


def cut(mesh: trimesh.Trimesh, threshold: float) -> tuple[list[np.ndarray], float, int]:
    """The convex pieces' vertices, CoACD's seconds, and how many components it cut."""
    pieces = convex.convex_pieces(mesh, threshold)
    return list(pieces.vertices), pieces.seconds, pieces.decomposed


def fitted(pieces: list[np.ndarray]) -> list[np.ndarray]:
    """The vertices of the box or cylinder the loader fits to each piece."""
    return [primitive_mesh(_fit(v, "piece"))[0].astype(float) for v in pieces]


def pocket_depth(pieces: list[np.ndarray], face: float) -> float:
    """How deep the pocket stays at its middle (y = 0, z = 0.115): the face minus the first solid behind it."""
    from agent_aware_envs.objects.handle import ConvexShape, line_interval

    hits = [line_interval(ConvexShape.hull_of(v), np.array([0.0, 0.0, 0.115]), np.array([1.0, 0.0, 0.0]))
            for v in pieces]
    return face - max(high for _, high in (h for h in hits if h is not None))


def main() -> None:
    """Print both tables."""
    print("| handle | built room (cm) | threshold | pieces | CoACD s | "
          "room, convex pieces (cm) | room, fitted shapes (cm) |")
    print("|---|---|---|---|---|---|---|")
    for name, (mesh, room) in shapes().items():
        for threshold in THRESHOLDS:
            start = time.perf_counter()
            pieces, seconds, decomposed = cut(mesh, threshold)
            seconds = seconds or time.perf_counter() - start
            hull, boxes = handle_room(pieces, 0.0).gap, handle_room(fitted(pieces), 0.0).gap
            print(f"| {name} | {room * 100:.1f} | {threshold:g} | {len(pieces)} | {seconds:.2f} | {hull * 100:.1f} | "
                  f"{boxes * 100:.1f} |", flush=True)
    for room in (0.03, 0.04):
        for threshold in THRESHOLDS:
            pieces, seconds, _ = cut(fused_door(room), threshold)
            bar = [v for v in pieces if v[:, 0].min() >= 0.02 - 1e-3]
            hull, boxes = handle_room(bar, 0.02).gap, handle_room(fitted(bar), 0.02).gap
            print(f"| door and square bar, one mesh | {room * 100:.1f} | {threshold:g} | {len(pieces)} | "
                  f"{seconds:.2f} | {hull * 100:.1f} | {boxes * 100:.1f} |", flush=True)
    print()
    print("| recessed grip | built pocket (cm) | threshold | pieces | CoACD s | "
          "pocket, convex pieces (cm) | pocket, fitted shapes (cm) |")
    print("|---|---|---|---|---|---|---|")
    for depth in (0.02, 0.03):
        for threshold in THRESHOLDS:
            pieces, seconds, _ = cut(recessed(depth), threshold)
            print(f"| 12 x 3 cm pocket | {depth * 100:.1f} | {threshold:g} | {len(pieces)} | {seconds:.2f} | "
                  f"{pocket_depth(pieces, 0.04) * 100:.1f} | {pocket_depth(fitted(pieces), 0.04) * 100:.1f} |",
                  flush=True)


if __name__ == "__main__":
    main()
