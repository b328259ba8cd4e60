"""Articulated models in the forms third-party models come in, made here with trimesh and plain XML.

Each is a model directory (``mobility.urdf``, ``meta.json``, meshes) that also loads as a bare URDF:

- ``primitive_oven``: every collision a URDF primitive (boxes for a body with a cavity, a box door,
  a cylinder handle bar on box posts, a sphere knob); front +x; the handle on a link of its own
  named ``door_handle``;
- ``cavity_oven``: the body one non-convex mesh with a cavity (CoACD cuts it), a flat control
  panel (a single quad), an empty ``world`` and ``base`` above a chain of turned fixed joints
  that leaves the front at -y and the bottom hinge's axis at +x, joint ``<dynamics>``, and a
  door mesh whose bar handle has no name (it is found as what stands off the door);
- ``basket_dishwasher``: a door and two sliding baskets (three movable joints), front -y;
- ``bar_oven_40``, ``bar_oven_50``, ``bar_oven_70``: a bottom-hinged door whose handle is one watertight,
  non-convex mesh, a bar on two posts standing 4, 5 and 7 cm off the door (:data:`BAR_HANDLES`): a bent
  round rod named ``handle`` on the door link, a square-section bar on a link of its own named
  ``door_handle``, and a bent rod without a name;
- ``handle_link_oven``: the door and its bar one watertight mesh on a link named ``handle_link`` (the door is
  its own handle), with an empty link beside it.

Run as a script to write them: ``python tests/asset_models.py DIR``.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

MODELS = ("primitive_oven", "cavity_oven", "basket_dishwasher", "bar_oven_40", "bar_oven_50", "bar_oven_70",
          "handle_link_oven")
CATEGORY = {"primitive_oven": "oven", "cavity_oven": "oven", "basket_dishwasher": "dishwasher", "bar_oven_40": "oven",
            "bar_oven_50": "oven", "bar_oven_70": "oven", "handle_link_oven": "oven"}
GAP = 0.002
"""Between a closed door and its body (m)."""
BAR_THICKNESS = 0.015
"""A one-piece handle's bar and posts, across (m): a rod's diameter, a square bar's side."""
BAR_HANDLES = {"bar_oven_40": ("rod", 0.04, "handle"), "bar_oven_50": ("square", 0.05, "door_handle link"),
               "bar_oven_70": ("rod", 0.07, "no name")}
"""The one-piece bar handles: (section, depth from the door's face to the bar's front (m), how it is named)."""
HANDLE_ROOM = {"primitive_oven": 0.038, "cavity_oven": 0.035, "basket_dishwasher": 0.035,
               **{name: depth - BAR_THICKNESS for name, (_, depth, _) in BAR_HANDLES.items()},
               "handle_link_oven": 0.035}
"""The room each model was built with between its door's face and the back of its handle's bar (m)."""


def cell_mesh(xs, ys, zs, filled) -> trimesh.Trimesh:
    """One closed mesh of the filled cells of a grid: cell (i, j, k) spans xs[i]..xs[i+1] and so on.

    ``filled(i, j, k)`` says which cells are solid; the mesh is their union's boundary, so it can hold a cavity.
    """
    shape = (len(xs) - 1, len(ys) - 1, len(zs) - 1)
    full = np.zeros(shape, bool)
    for index in itertools.product(*map(range, shape)):
        full[index] = filled(*index)
    grid = (xs, ys, zs)
    vertices, faces = [], []
    for index in zip(*np.nonzero(full), strict=True):
        for axis, side in itertools.product(range(3), (0, 1)):
            neighbour = list(index)
            neighbour[axis] += 1 if side else -1
            if 0 <= neighbour[axis] < shape[axis] and full[tuple(neighbour)]:
                continue  # an inner face
            a, b = (axis + 1) % 3, (axis + 2) % 3
            corners = []
            for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                corner = list(index)
                corner[axis] += side
                corner[a] += da
                corner[b] += db
                corners.append([grid[d][corner[d]] for d in range(3)])
            start = len(vertices)
            vertices += corners
            # (a, b, axis) is right-handed: counter-clockwise about +axis on the far side, clockwise on the near one
            order = ((0, 1, 2), (0, 2, 3)) if side else ((0, 2, 1), (0, 3, 2))
            faces += [[start + i for i in triangle] for triangle in order]
    mesh = trimesh.Trimesh(np.array(vertices, float), np.array(faces), process=True)
    mesh.merge_vertices()
    return mesh


def tube_mesh(path, radius: float, sides: int = 16) -> trimesh.Trimesh:
    """A closed tube of ``radius`` along the polyline ``path`` (N, 3), capped at both ends: a bent rod."""
    path = np.asarray(path, float)
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    normal = np.cross(tangents[0], [0.0, 0.0, 1.0])
    if np.linalg.norm(normal) < 1e-6:
        normal = np.cross(tangents[0], [0.0, 1.0, 0.0])
    angles = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    rings = []
    for point, tangent in zip(path, tangents, strict=True):
        # the ring's frame carried along the path, so the tube does not twist
        normal = normal - np.dot(normal, tangent) * tangent
        normal /= np.linalg.norm(normal)
        binormal = np.cross(tangent, normal)
        rings.append(point + radius * (np.cos(angles)[:, None] * normal + np.sin(angles)[:, None] * binormal))
    n = len(path)
    faces = []
    for k, s in itertools.product(range(n - 1), range(sides)):
        a, b, c, d = k * sides + s, k * sides + (s + 1) % sides, (k + 1) * sides + s, (k + 1) * sides + (s + 1) % sides
        faces += [[a, b, d], [a, d, c]]
    start, end = n * sides, n * sides + 1
    for s in range(sides):
        faces += [[start, (s + 1) % sides, s], [end, (n - 1) * sides + s, (n - 1) * sides + (s + 1) % sides]]
    mesh = trimesh.Trimesh(np.concatenate([*rings, path[:1], path[-1:]]), np.array(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def bar_handle_mesh(section: str, depth: float, length: float, face_x: float, z: float) -> trimesh.Trimesh:
    """A one-piece handle: a bar along y on two posts standing ``depth`` off the face at x = ``face_x``.

    ``section`` "rod": a round rod bent into the shape; "square": square bars (the union of grid cells).
    """
    t = BAR_THICKNESS
    if section == "square":
        xs = [face_x, face_x + depth - t, face_x + depth]
        ys = [-length / 2, -length / 2 + t, length / 2 - t, length / 2]
        return cell_mesh(xs, ys, [z - t / 2, z + t / 2], lambda i, j, k: i == 1 or j != 1)
    r, bend = t / 2, t
    bar_x = face_x + depth - r
    corners = [(bar_x - bend + bend * math.sin(a), sign * (length / 2 - bend + bend * math.cos(a)), z)
               for sign in (-1, 1) for a in np.linspace(0, math.pi / 2, 7)]
    left, right = corners[:7], corners[7:][::-1]
    path = [(x, -length / 2, z) for x in np.linspace(face_x, bar_x - bend, 4)[:-1]] + left + right + \
        [(x, length / 2, z) for x in np.linspace(bar_x - bend, face_x, 4)[1:]]
    return tube_mesh(path, r)


def box_mesh(centre, size) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=size, transform=trimesh.transformations.translation_matrix(centre))


class Urdf:
    """A URDF written element by element."""

    def __init__(self, name: str):
        self.robot = ET.Element("robot", name=name)

    def link(self, name: str, *collisions) -> None:
        """A link with collisions given as (element name, geometry tag, geometry attributes, xyz, rpy)."""
        link = ET.SubElement(self.robot, "link", name=name)
        for element_name, tag, attributes, xyz, rpy in collisions:
            for kind in ("visual", "collision"):
                element = ET.SubElement(link, kind, name=element_name) if element_name else ET.SubElement(link, kind)
                ET.SubElement(element, "origin", xyz=_text(xyz), rpy=_text(rpy))
                ET.SubElement(ET.SubElement(element, "geometry"), tag, **attributes)

    def joint(self, name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None,
              limits=None, dynamics=None) -> None:
        joint = ET.SubElement(self.robot, "joint", name=name, type=kind)
        ET.SubElement(joint, "origin", xyz=_text(xyz), rpy=_text(rpy))
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        if axis is not None:
            ET.SubElement(joint, "axis", xyz=_text(axis))
        if limits is not None:
            ET.SubElement(joint, "limit", lower=str(limits[0]), upper=str(limits[1]), effort="10", velocity="1")
        if dynamics is not None:
            ET.SubElement(joint, "dynamics", damping=str(dynamics[0]), friction=str(dynamics[1]))

    def write(self, path: Path) -> None:
        ET.indent(self.robot)
        ET.ElementTree(self.robot).write(path, encoding="utf-8", xml_declaration=True)


def _text(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _box(size, xyz=(0, 0, 0), name=""):
    return name, "box", dict(size=_text(size)), xyz, (0, 0, 0)


def _mesh(filename, xyz=(0, 0, 0), name=""):
    return name, "mesh", dict(filename=filename), xyz, (0, 0, 0)


def _shell(width, depth, height, wall, open_side: str):
    """Five boxes around a cavity open on ``open_side`` ("+x" or "-y"): (size, centre) of each."""
    w, d, h, t = width, depth, height, wall
    if open_side == "+x":  # x is depth, y width
        return [((t, w, h), (-d / 2 + t / 2, 0, 0)), ((d, w, t), (0, 0, h / 2 - t / 2)),
                ((d, w, t), (0, 0, -h / 2 + t / 2)), ((d, t, h), (0, w / 2 - t / 2, 0)),
                ((d, t, h), (0, -w / 2 + t / 2, 0))]
    return [((w, t, h), (0, d / 2 - t / 2, 0)), ((w, d, t), (0, 0, h / 2 - t / 2)), ((w, d, t), (0, 0, -h / 2 + t / 2)),
            ((t, d, h), (w / 2 - t / 2, 0, 0)), ((t, d, h), (-w / 2 + t / 2, 0, 0))]


def primitive_oven(directory: Path) -> None:
    width, depth, height, wall = 0.6, 0.5, 0.45, 0.02
    urdf = Urdf("primitive_oven")
    body = [_box(size, centre, f"wall_{k}")
            for k, (size, centre) in enumerate(_shell(width, depth, height, wall, "+x"))]
    body.append(("knob", "sphere", dict(radius="0.02"), (depth / 2 - 0.05, 0.2, height / 2 + 0.02), (0, 0, 0)))
    urdf.link("body", *body)
    door_t = 0.02
    # the door's frame on the hinge: the front face's edge at y = -width / 2
    urdf.link("door", _box((door_t, width - 0.004, height - 0.004), (door_t / 2, width / 2, 0), "door_panel"))
    bar_x, bar_y, bar_length = door_t + 0.05, width - 0.08, 0.25
    urdf.link("door_handle",
              ("bar", "cylinder", dict(radius="0.012", length=str(bar_length)), (bar_x, bar_y, 0), (0, 0, 0)),
              _box((0.05, 0.02, 0.02), (door_t + 0.025, bar_y, bar_length / 2 - 0.015), "post_top"),
              _box((0.05, 0.02, 0.02), (door_t + 0.025, bar_y, -bar_length / 2 + 0.015), "post_bottom"))
    # a door hinged on its -y edge swings out toward +x for a positive turn about -z
    urdf.joint("hinge", "revolute", "body", "door", xyz=(depth / 2 + GAP, -width / 2, 0), axis=(0, 0, -1),
               limits=(0, 1.5707963))
    urdf.joint("handle_mount", "fixed", "door", "door_handle")
    urdf.write(directory / "mobility.urdf")


def cavity_oven(directory: Path) -> None:
    width, depth, height, wall = 0.6, 0.5, 0.42, 0.02
    meshes = directory / "meshes"
    meshes.mkdir(exist_ok=True)
    # modelled front +x; the fixed joints turn it by -90 deg about z, so the front ends at -y
    xs = [-depth / 2, -depth / 2 + wall, depth / 2]
    ys = [-width / 2, -width / 2 + wall, width / 2 - wall, width / 2]
    zs = [-height / 2, -height / 2 + wall, height / 2 - wall, height / 2]
    cell_mesh(xs, ys, zs, lambda i, j, k: not (i == 1 and j == 1 and k == 1)).export(meshes / "body.obj")
    # a control panel on the top, one quad: no thickness at all
    top = height / 2 + 0.001
    quad = np.array([[-depth / 2, -width / 2, top], [0.0, -width / 2, top], [0.0, width / 2, top],
                     [-depth / 2, width / 2, top]])
    trimesh.Trimesh(quad, [[0, 1, 2], [0, 2, 3]], process=False).export(meshes / "panel.obj")
    door_t = 0.02
    bar_x, bar_z, bar_length = door_t + 0.045, height - 0.06, 0.35
    door = trimesh.util.concatenate([
        box_mesh((door_t / 2, 0, height / 2), (door_t, width - 0.004, height - 0.004)),
        box_mesh((bar_x, 0, bar_z), (0.02, bar_length, 0.02)),
        box_mesh((door_t + 0.0225, bar_length / 2 - 0.01, bar_z), (0.045, 0.02, 0.02)),
        box_mesh((door_t + 0.0225, -bar_length / 2 + 0.01, bar_z), (0.045, 0.02, 0.02)),
    ])
    door.export(meshes / "door.obj")
    urdf = Urdf("cavity_oven")
    urdf.link("world")
    urdf.link("base")
    urdf.link("mount")
    urdf.link("body", _mesh("meshes/body.obj"), _mesh("meshes/panel.obj"))
    urdf.link("door", _mesh("meshes/door.obj"))
    urdf.joint("world_to_base", "fixed", "world", "base")
    urdf.joint("base_to_mount", "fixed", "base", "mount", xyz=(0.1, 0.0, 0.0), rpy=(0, 0, -math.pi))
    urdf.joint("mount_to_body", "fixed", "mount", "body", xyz=(0.0, 0.05, 0.0), rpy=(0, 0, math.pi / 2))
    # bottom hinge at the front's lower edge; a positive turn about +y swings the door out toward the front
    urdf.joint("door_hinge", "revolute", "body", "door", xyz=(depth / 2 + GAP, 0, -height / 2), axis=(0, 1, 0),
               limits=(0, 1.5707963), dynamics=(1.5, 0.8))
    urdf.write(directory / "mobility.urdf")


def basket_dishwasher(directory: Path) -> None:
    width, depth, height, wall = 0.6, 0.55, 0.7, 0.02
    urdf = Urdf("basket_dishwasher")
    urdf.link("tub", *[_box(size, centre, f"tub_{k}") for k, (size, centre) in
                       enumerate(_shell(width, depth, height, wall, "-y"))])
    door_t = 0.03
    # the door's frame on its bottom hinge at the front (-y) lower edge
    urdf.link("door", _box((width - 0.004, door_t, height - 0.004), (0, -door_t / 2, height / 2), "door_panel"),
              _box((0.4, 0.02, 0.02), (0, -door_t - 0.045, height - 0.05), "handle_bar"),
              _box((0.02, 0.045, 0.02), (0.19, -door_t - 0.0225, height - 0.05), "handle_post_right"),
              _box((0.02, 0.045, 0.02), (-0.19, -door_t - 0.0225, height - 0.05), "handle_post_left"))
    for k, z in enumerate((-0.15, 0.12)):
        urdf.link(f"basket_{k}", _box((width - 2 * wall - 0.02, depth - 0.08, 0.12), (0, 0, 0), f"basket_{k}"))
        urdf.joint(f"basket_{k}_slide", "prismatic", "tub", f"basket_{k}", xyz=(0, 0, z), axis=(0, -1, 0),
                   limits=(0, 0.35))
    # a positive turn about +x swings the door's top out toward -y
    urdf.joint("door_hinge", "revolute", "tub", "door", xyz=(0, -depth / 2 - GAP, -height / 2), axis=(1, 0, 0),
               limits=(0, 1.5707963))
    urdf.write(directory / "mobility.urdf")


def _bottom_hinged_oven(urdf: Urdf, width: float, depth: float, height: float) -> None:
    """The body of an oven whose door hinges at the front's lower edge (front +x), as boxes around a cavity."""
    urdf.link("body", *[_box(size, centre, f"wall_{k}") for k, (size, centre) in
                        enumerate(_shell(width, depth, height, 0.02, "+x"))])


def _bar_oven(directory: Path) -> None:
    section, depth, naming = BAR_HANDLES[directory.name]
    width, body_depth, height, door_t = 0.6, 0.5, 0.45, 0.02
    meshes = directory / "meshes"
    meshes.mkdir(exist_ok=True)
    box_mesh((door_t / 2, 0, height / 2), (door_t, width - 0.004, height - 0.004)).export(meshes / "door.obj")
    bar_handle_mesh(section, depth, 0.3, door_t, height - 0.06).export(meshes / "handle.obj")
    urdf = Urdf(directory.name)
    _bottom_hinged_oven(urdf, width, body_depth, height)
    door = [_mesh("meshes/door.obj", name="door_panel")]
    if naming == "door_handle link":
        urdf.link("door", *door)
        urdf.link("door_handle", _mesh("meshes/handle.obj", name="grip"))
        urdf.joint("handle_mount", "fixed", "door", "door_handle")
    else:
        urdf.link("door", *door, _mesh("meshes/handle.obj", name="handle" if naming == "handle" else ""))
    # a positive turn about +y swings the door's top out toward the front
    urdf.joint("hinge", "revolute", "body", "door", xyz=(body_depth / 2 + GAP, 0, -height / 2), axis=(0, 1, 0),
               limits=(0, 1.5707963))
    urdf.write(directory / "mobility.urdf")


bar_oven_40 = bar_oven_50 = bar_oven_70 = _bar_oven


def handle_link_oven(directory: Path) -> None:
    width, body_depth, height, door_t = 0.6, 0.5, 0.45, 0.02
    room, t, length = HANDLE_ROOM["handle_link_oven"], BAR_THICKNESS, 0.3
    meshes = directory / "meshes"
    meshes.mkdir(exist_ok=True)
    # the door panel and a square bar on two posts, one closed mesh (the posts grow out of the panel)
    xs = [0.0, door_t, door_t + room, door_t + room + t]
    ys = [-width / 2 + 0.002, -length / 2, -length / 2 + t, length / 2 - t, length / 2, width / 2 - 0.002]
    zs = [0.002, height - 0.07, height - 0.05, height - 0.002]
    cell_mesh(xs, ys, zs, lambda i, j, k: i == 0 or (k == 1 and (i == 2 and 1 <= j <= 3 or j in (1, 3)))
              ).export(meshes / "door.obj")
    urdf = Urdf("handle_link_oven")
    _bottom_hinged_oven(urdf, width, body_depth, height)
    urdf.link("handle_link", _mesh("meshes/door.obj"))
    urdf.link("handle_link_child")
    urdf.joint("hinge", "revolute", "body", "handle_link", xyz=(body_depth / 2 + GAP, 0, -height / 2), axis=(0, 1, 0),
               limits=(0, 1.5707963))
    urdf.joint("handle_link_fixed", "fixed", "handle_link", "handle_link_child")
    urdf.write(directory / "mobility.urdf")


def write_models(root: Path) -> dict[str, Path]:
    """Every model into ``root/<name>``; returns {name: directory}."""
    made = {}
    for name in MODELS:
        directory = Path(root) / name
        directory.mkdir(parents=True, exist_ok=True)
        globals()[name](directory)
        category = CATEGORY[name]
        (directory / "meta.json").write_text(json.dumps(
            {"model_cat": {"oven": "Oven", "dishwasher": "Dishwasher"}[category], "model_id": name}))
        made[name] = directory
    return made


if __name__ == "__main__":
    for name, path in write_models(Path(sys.argv[1])).items():
        print(f"{name} ({CATEGORY[name]}): {path}")
