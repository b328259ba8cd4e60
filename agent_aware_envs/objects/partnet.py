"""Objects in the PartNet-Mobility layout: export procedural ones, load any model directory or URDF.

A model directory holds ``mobility.urdf`` (ManiSkill's convex-decomposed variant
``mobility_cvx.urdf`` is preferred when present), ``meta.json`` (``model_cat``: the
category), ``semantics.txt`` (one line per link: link name, joint kind ``hinge`` /
``slider`` / ``static`` / ..., part label) and the meshes under ``textured_objs/``.

:func:`load_object` turns one into an :class:`ObjectSpec` for any task: it picks the
movable joint (door: revolute, drawer: prismatic; ``joint=`` names one where several
match), freezes every other joint (the links below the chosen joint move with it,
all others become the fixed base), scales the model, and fits each collision mesh
with a box or a cylinder: the primitives the simulator builds and the controller's
distance model uses. :func:`export_object` writes a procedural object in the layout,
with an ``aae.json`` beside it that keeps what the layout has no place for (handle
point and hook, joint physics, placement), so the object loads back as it was.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import trimesh

from agent_aware_envs.objects.convex import COACD_THRESHOLD, convex_pieces
from agent_aware_envs.objects.geometry import (
    CYLINDER_SECTIONS,
    Box,
    Cylinder,
    MeshFile,
    Primitive,
    bounds,
    frame_with_x_axis,
    primitive_mesh,
    rotation_about,
    rpy_matrix,
    transform,
)
from agent_aware_envs.objects.handle import handle_room
from agent_aware_envs.objects.physics import JointPhysics
from agent_aware_envs.objects.procedural import (
    CATEGORIES,
    PRISMATIC_PHYSICS,
    REVOLUTE_PHYSICS,
    REVOLUTE_RANGE,
    JointSpec,
    ObjectSpec,
)

URDF_NAMES = ("mobility_cvx.urdf", "mobility.urdf")
"""Looked for in this order in a model directory."""
CATEGORY_NAMES = {"oven": "Oven", "dishwasher": "Dishwasher", "safe": "Safe", "table": "Table",
                  "washing_machine": "WashingMachine"}
"""Our categories by their PartNet-Mobility ``model_cat``."""
MOVABLE_LABELS = {"revolute": ("door", "rotation_door", "lid"), "prismatic": ("drawer", "translation_door")}
"""Part labels (``semantics.txt``) that a task may move, per joint type."""
DOOR_OR_DRAWER = ("revolute", "prismatic")
"""The joints a table's task may move; every other category moves a door (revolute)."""
CENTER_Z = {"oven": (0.75, 0.95), "dishwasher": (0.75, 0.95)}
"""Placement of the object's centre (m) where not standing on the floor (paper appendix)."""
PAPER_SCALE_JITTER = {"oven": (0.9, 1.1), "dishwasher": (0.9, 1.1)}
"""Per-episode factor on :data:`PAPER_SCALE` (the paper's 45-55% for ovens and dishwashers)."""
PAPER_SCALE = {"oven": 0.5, "dishwasher": 0.5, "safe": 0.5, "washing_machine": 0.5, "table": 1.0}
"""Bounding-sphere radius (m) of a PartNet-Mobility model once placed: the paper scales the unit-sphere-normalized
models by 45-55% (ovens, dishwashers; here the middle), 50% (safes, washing machines), 100% (tables)."""
CYLINDER_VOLUME_RATIO = (0.74, 0.83)
"""A mesh filling this share of its bounding box, with two equal sides, is a cylinder (pi / 4 = 0.785)."""


ASSET_SOURCES = ("procedural", "partnet")
PAPER_SPLITS = {"train": ("oven", "dishwasher"), "test": ("safe", "table", "washing_machine")}
"""The paper trains on ovens and dishwashers and tests on the other three categories."""
WHERE2ACT_TEST_IDS = json.loads((Path(__file__).parent / "data" / "where2act_test_ids.json").read_text())["ids"]
"""PartNet-Mobility ids of Where2Act's test split in the paper's test categories (safe 29, table 95, washing
machine 16); its source is in the file."""
SPLIT_NAMES = ("all", *PAPER_SPLITS, "where2act_test")
"""``asset_ids=`` names: every usable model found of the task's category ("all"; "train" / "test": only if
the category belongs to that split of the paper's), or the Where2Act test ids of it that are found."""


class AssetError(ValueError):
    """A model directory or URDF that cannot become an object; the message names the file and the problem."""


# ---------------------------------------------------------------------------- export


def _numbers(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _write_mesh(path: Path, primitive: Primitive, offset: np.ndarray) -> None:
    vertices, triangles = primitive_mesh(primitive)
    trimesh.Trimesh(vertices - offset, triangles, process=False).export(path)


def export_object(spec: ObjectSpec, directory: str | Path, model_id: str) -> Path:
    """Write ``spec`` as a PartNet-Mobility model directory ``directory/model_id``; returns it."""
    root = Path(directory) / str(model_id)
    (root / "textured_objs").mkdir(parents=True, exist_ok=True)
    robot = ET.Element("robot", name=f"aae_{spec.category}_{model_id}")
    ET.SubElement(robot, "link", name="base")
    files: dict[str, list[str]] = {"base": [], "movable": [], "handle": []}
    links = (("link_1", spec.base_parts, "base", np.zeros(3)),
             ("link_0", spec.movable_parts + spec.handle_parts, "movable", np.asarray(spec.joint.origin)))
    count = 0
    for link_name, parts, role, offset in links:
        link = ET.SubElement(robot, "link", name=link_name)
        for part in parts:
            name = f"original-{count}.obj"
            count += 1
            # meshes in the link frame (the movable link's frame sits on the joint), as PartNet-Mobility's are
            _write_mesh(root / "textured_objs" / name, part, offset)
            files["handle" if part in spec.handle_parts else role].append(name)
            for tag in ("visual", "collision"):
                element = ET.SubElement(link, tag, name=part.name or role)
                ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
                ET.SubElement(ET.SubElement(element, "geometry"), "mesh", filename=f"textured_objs/{name}")
    fixed = ET.SubElement(robot, "joint", name="joint_1", type="fixed")
    ET.SubElement(fixed, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(fixed, "child", link="link_1")
    ET.SubElement(fixed, "parent", link="base")
    joint = ET.SubElement(robot, "joint", name="joint_0", type=spec.joint.type)
    ET.SubElement(joint, "origin", xyz=_numbers(spec.joint.origin), rpy="0 0 0")
    ET.SubElement(joint, "axis", xyz=_numbers(spec.joint.axis))
    ET.SubElement(joint, "child", link="link_0")
    ET.SubElement(joint, "parent", link="link_1")
    ET.SubElement(joint, "limit", lower=f"{spec.joint.limits[0]:.9g}", upper=f"{spec.joint.limits[1]:.9g}")
    ET.indent(robot)
    ET.ElementTree(robot).write(root / "mobility.urdf", encoding="utf-8", xml_declaration=True)
    kind, label = ("hinge", "door") if spec.joint.type == "revolute" else ("slider", "drawer")
    (root / "semantics.txt").write_text(f"link_0 {kind} {label}\nlink_1 static {spec.category}_body\n")
    (root / "meta.json").write_text(json.dumps({"model_cat": CATEGORY_NAMES[spec.category], "model_id": str(model_id),
                                                "source": "agent-aware-envs procedural generator"}, indent=2))
    extra = dict(
        handle_objs=files["handle"], handle_point=list(spec.handle_point), handle_normal=list(spec.handle_normal),
        hook_point=list(spec.hook_point), hook_direction=list(spec.hook_direction),
        center_z_range=list(spec.center_z_range),
        physics=spec.physics.as_json(),
        params=spec.params, scale=1.0,
    )
    (root / "aae.json").write_text(json.dumps(extra, indent=2, default=float))
    return root


# ---------------------------------------------------------------------------- where models are


def asset_roots() -> list[Path]:
    """Folders searched for model directories ``<root>/<id>``, in search order.

    They are ``$AAE_ASSET_DIR``, then ManiSkill's ``$MS_ASSET_DIR/partnet_mobility/dataset`` (``MS_ASSET_DIR``
    defaults to ``~/.maniskill/data``).
    """
    roots = []
    if os.environ.get("AAE_ASSET_DIR"):
        roots.append(Path(os.environ["AAE_ASSET_DIR"]))
    ms = Path(os.environ.get("MS_ASSET_DIR") or Path.home() / ".maniskill" / "data")
    roots.append(ms / "partnet_mobility" / "dataset")
    return roots


def find_model(asset_id: str) -> Path:
    """The directory of model ``asset_id`` under :func:`asset_roots`."""
    for root in asset_roots():
        if (root / str(asset_id)).is_dir():
            return root / str(asset_id)
    raise AssetError(f"asset id {asset_id!r} not found; looked in {[str(r / str(asset_id)) for r in asset_roots()]} "
                     "(set AAE_ASSET_DIR, or MS_ASSET_DIR for ManiSkill's PartNet-Mobility copy)")


def list_models() -> list[tuple[str, str, Path]]:
    """(asset id, category or the reason it is not usable, directory) of every model directory found."""
    found = []
    for root in asset_roots():
        if not root.is_dir():
            continue
        for directory in sorted(p for p in root.iterdir() if p.is_dir()):
            try:
                find_urdf(directory)
                category = read_category(directory)
            except AssetError as error:
                category = f"unusable: {str(error).split(': ', 1)[-1]}"
            found.append((directory.name, category, directory))
    return found


def models_of_split(split: str, category: str) -> list[Path]:
    """The model directories found (:func:`list_models`) of ``category`` for ``asset_ids=split``.

    ``split``: one of :data:`SPLIT_NAMES`.
    """
    if split not in SPLIT_NAMES:
        raise AssetError(f"unknown split {split!r}; valid: {list(SPLIT_NAMES)}")
    if split == "where2act_test":
        if category not in WHERE2ACT_TEST_IDS:
            raise AssetError(f"Where2Act's test split has no {category} models (it has {sorted(WHERE2ACT_TEST_IDS)})")
        found = []
        for asset_id in WHERE2ACT_TEST_IDS[category]:
            try:
                found.append(find_model(asset_id))
            except AssetError:  # a user's copy may hold only some of them
                continue
        if not found:
            raise AssetError(f"none of Where2Act's {len(WHERE2ACT_TEST_IDS[category])} {category} test ids found; "
                             f"looked in {[str(r) for r in asset_roots()]}")
        return found
    if split != "all" and category not in PAPER_SPLITS[split]:
        other = next(name for name, members in PAPER_SPLITS.items() if category in members)
        raise AssetError(f"{category} is in the paper's {other!r} split, not {split!r}")
    found = [path for _, found_category, path in list_models() if found_category == category]
    if not found:
        raise AssetError(f"no {category} models found for split {split!r}; looked in {[str(r) for r in asset_roots()]}")
    return found


# ---------------------------------------------------------------------------- load


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF ``<joint>`` as the loader reads it.

    Attributes:
        name: the joint's name.
        type: URDF's ``type``: ``revolute``, ``continuous``, ``prismatic``, ``fixed``...
        parent, child: the links it joins.
        origin: (4, 4) the child's frame in the parent's with the joint at zero.
        axis: (3,) the joint's axis in that frame (URDF's default ``1 0 0`` where absent).
        limits: (lower, upper) of ``<limit>``, or None without one.
        dynamics: (damping, friction) of ``<dynamics>``, or None without one.
    """

    SCHEMA: ClassVar[int] = 1
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float] | None = None
    dynamics: tuple[float, float] | None = None

    @property
    def movable(self) -> bool:
        """Whether the joint moves its child (revolute, continuous or prismatic)."""
        return self.type in ("revolute", "continuous", "prismatic")

    @property
    def kind(self) -> str:
        """The task's kind of joint: ``prismatic`` (a drawer) or ``revolute`` (a door; continuous joints too)."""
        return "prismatic" if self.type == "prismatic" else "revolute"

    def to_json(self) -> dict:
        """A JSON-ready dict, with the schema version."""
        return dict(schema=self.SCHEMA, name=self.name, type=self.type, parent=self.parent, child=self.child,
                    origin=np.asarray(self.origin).tolist(), axis=np.asarray(self.axis).tolist(),
                    limits=None if self.limits is None else list(self.limits),
                    dynamics=None if self.dynamics is None else list(self.dynamics))

    @classmethod
    def from_json(cls, data: dict) -> UrdfJoint:
        """The joint :meth:`to_json` wrote."""
        if data.get("schema") != cls.SCHEMA:
            raise ValueError(f"a URDF joint of schema {data.get('schema')!r}; this version reads {cls.SCHEMA}")
        return cls(data["name"], data["type"], data["parent"], data["child"], np.array(data["origin"], dtype=float),
                   np.array(data["axis"], dtype=float), None if data["limits"] is None else tuple(data["limits"]),
                   None if data["dynamics"] is None else tuple(data["dynamics"]))


def _joint(path: Path, joint) -> UrdfJoint:
    """A ``<joint>`` element as a :class:`UrdfJoint`."""
    parent, child = joint.find("parent"), joint.find("child")
    if parent is None or child is None:
        raise AssetError(f"{path}: joint {joint.get('name')!r} lacks a <parent> or <child>")
    axis, limit, dynamics = joint.find("axis"), joint.find("limit"), joint.find("dynamics")
    return UrdfJoint(
        name=joint.get("name"), type=joint.get("type"), parent=parent.get("link"), child=child.get("link"),
        origin=_origin(joint),
        axis=np.array([float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()]),
        limits=None if limit is None or limit.get("lower") is None else (float(limit.get("lower")),
                                                                         float(limit.get("upper"))),
        dynamics=None if dynamics is None else (float(dynamics.get("damping", 0.0)),
                                                float(dynamics.get("friction", 0.0))),
    )


def _origin(element) -> np.ndarray:
    origin = element.find("origin") if element is not None else None
    if origin is None:
        return np.eye(4)
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return transform(xyz, rpy_matrix(*rpy))


def _mesh_file(path: Path, link, element) -> tuple[Path, np.ndarray, np.ndarray]:
    """(resolved file, (4, 4) pose in the link, scale (3,)) of a URDF element's ``<geometry><mesh>``."""
    mesh = element.find("geometry/mesh")
    file = (path.parent / mesh.get("filename", "")).resolve()
    if not file.is_file():
        raise AssetError(f"{path}: link {link.get('name')!r} needs mesh {file}, which does not exist")
    return file, _origin(element), np.array([float(v) for v in mesh.get("scale", "1 1 1").split()])


def _floats(path: Path, link, shape, name: str, count: int) -> list[float]:
    try:
        values = [float(v) for v in shape.get(name, "").split()]
    except ValueError:
        values = []
    if len(values) != count or min(values) <= 0:
        raise AssetError(f"{path}: link {link.get('name')!r}: <{shape.tag} {name}={shape.get(name)!r}> needs "
                         f"{count} positive number{'s' if count > 1 else ''}")
    return values


def _geometry_mesh(path: Path, link, element) -> tuple[trimesh.Trimesh, np.ndarray, str]:
    """A collision element's geometry as a triangle mesh in its own frame (its scale applied).

    Returns the mesh, the element's (4, 4) pose in the link and the mesh file's name ("" for a box, cylinder or
    sphere).
    """
    geometry = element.find("geometry")
    shape = None if geometry is None or len(geometry) == 0 else geometry[0]
    kind = None if shape is None else shape.tag
    if kind == "mesh":
        file, pose, scale = _mesh_file(path, link, element)
        try:
            mesh = trimesh.load(file, force="mesh")
        except Exception as error:  # trimesh raises many kinds on a bad file
            raise AssetError(f"{file}: unreadable mesh ({error})") from None
        if len(mesh.vertices) < 3 or len(mesh.faces) == 0:
            raise AssetError(f"{file}: a mesh with {len(mesh.vertices)} vertices and {len(mesh.faces)} faces has no "
                             "surface")
        mesh.apply_transform(np.diag([*scale, 1.0]))
        return mesh, pose, file.name
    if kind == "box":
        return trimesh.creation.box(extents=_floats(path, link, shape, "size", 3)), _origin(element), ""
    if kind == "cylinder":
        (radius,), (length,) = _floats(path, link, shape, "radius", 1), _floats(path, link, shape, "length", 1)
        # URDF cylinders stand along z, as trimesh builds them
        return trimesh.creation.cylinder(radius=radius, height=length, sections=CYLINDER_SECTIONS), _origin(element), ""
    if kind == "sphere":
        (radius,) = _floats(path, link, shape, "radius", 1)
        return trimesh.creation.icosphere(subdivisions=2, radius=radius), _origin(element), ""
    raise AssetError(f"{path}: link {link.get('name')!r} has a <{kind}> {element.tag}; URDF geometry is a <box>, "
                     "<cylinder>, <sphere> or <mesh>")


def _read_urdf(path: Path) -> tuple[dict, dict, list[UrdfJoint]]:
    """The collision geometry, visual meshes and joints of a URDF, as (links, visuals, joints).

    ``links`` is {name: [(mesh in the element's frame, (4, 4) pose in the link, element name, mesh file name)]}
    of collision geometry (boxes, cylinders and spheres as meshes), ``visuals`` is {name: [(mesh path, pose,
    scale)]} of visual meshes, and ``joints`` is [:class:`UrdfJoint`].
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise AssetError(f"{path}: malformed URDF ({error})") from None
    if root.tag != "robot":
        raise AssetError(f"{path}: not a URDF (root element <{root.tag}>, expected <robot>)")
    links, visuals = {}, {}
    for link in root.iter("link"):
        visuals[link.get("name")] = [_mesh_file(path, link, v) for v in link.findall("visual")
                                     if v.find("geometry/mesh") is not None]
        # PartNet-Mobility names its visuals ("handle-12"), not always the collisions that share their meshes
        visual_names = {v.find("geometry/mesh").get("filename"): v.get("name") for v in link.findall("visual")
                        if v.find("geometry/mesh") is not None and v.get("name")}
        geometry = []
        for collision in link.findall("collision"):
            mesh, pose, file_name = _geometry_mesh(path, link, collision)
            source = collision.find("geometry/mesh")
            name = collision.get("name") or (visual_names.get(source.get("filename"), "") if source is not None else "")
            geometry.append((mesh, pose, name, file_name))
        links[link.get("name")] = geometry
    joints = [_joint(path, joint) for joint in root.iter("joint")]
    return links, visuals, joints


def _semantics(directory: Path) -> dict[str, tuple[str, str]]:
    path = directory / "semantics.txt"
    if not path.is_file():
        return {}
    labels = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        words = line.split()
        if not words:
            continue
        if len(words) != 3:
            raise AssetError(f"{path}:{number}: expected 'link_name joint_kind label', got {line!r}")
        labels[words[0]] = (words[1], words[2])
    return labels


def find_urdf(directory: str | Path) -> Path:
    """The model's URDF in ``directory`` (see :data:`URDF_NAMES`)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise AssetError(f"{directory}: no such model directory")
    for name in URDF_NAMES:
        if (directory / name).is_file():
            return directory / name
    raise AssetError(f"{directory}: no {' or '.join(URDF_NAMES)} in it")


def read_category(directory: str | Path) -> str:
    """Our category of a model directory, from its ``meta.json`` ``model_cat``."""
    directory = Path(directory)
    give = f"give one of {', '.join(CATEGORIES)} (--category, or category= in Python)"
    if not directory.exists():
        raise AssetError(f"{directory}: no such model directory or URDF file")
    if directory.is_file():
        raise AssetError(f"{directory}: a bare URDF names no category; {give}")
    path = directory / "meta.json"
    if not path.is_file():
        raise AssetError(f"{path}: missing (it names the model's category); {give}")
    try:
        name = json.loads(path.read_text()).get("model_cat")
    except json.JSONDecodeError as error:
        raise AssetError(f"{path}: malformed JSON ({error})") from None
    ours = {v: k for k, v in CATEGORY_NAMES.items()}
    if name not in ours:
        raise AssetError(f"{path}: unknown category {name!r}; known: {sorted(ours)}")
    return ours[name]


def _pick_joint(path: Path, movable: list[UrdfJoint], labels, category: str, joint_name: str | None,
                sizes: dict[str, float]) -> tuple[UrdfJoint, str]:
    """The joint the task moves, and why it was chosen.

    ``sizes``: each movable joint's moving geometry (the volume of its bounds). Where several joints may move, the
    category decides (a door for every category but tables, which move a door or a drawer), then the part labels,
    then the largest moving part.
    """
    if joint_name is not None:
        chosen = [j for j in movable if j.name == joint_name]
        if not chosen:
            raise AssetError(f"{path}: no movable joint {joint_name!r}; movable joints: {[j.name for j in movable]}")
        return chosen[0], "named by asset_joint="
    if not movable:
        raise AssetError(f"{path}: no movable (revolute, continuous or prismatic) joint")
    wanted = DOOR_OR_DRAWER if category == "table" else ("revolute",)
    candidates = [j for j in movable if j.kind in wanted]
    if not candidates:
        raise AssetError(f"{path}: a {category} moves a door (a revolute joint); movable joints: "
                         f"{[(j.name, j.type) for j in movable]}; name another with asset_joint=")
    labelled = [j for j in candidates if labels.get(j.child, ("", ""))[1] in MOVABLE_LABELS[j.kind]]
    candidates = labelled or candidates
    if len(candidates) == 1:
        return candidates[0], "the only candidate" if len(movable) == 1 else f"the only {'/'.join(wanted)} joint"
    ranked = sorted(candidates, key=lambda j: -sizes[j.name])
    if math.isclose(sizes[ranked[0].name], sizes[ranked[1].name], rel_tol=0.01):
        raise AssetError(f"{path}: joints {[j.name for j in ranked[:2]]} move parts of the same size; choose one "
                         "with asset_joint=")
    return ranked[0], f"the largest moving part of {len(candidates)} {'/'.join(wanted)} joints"


def _sphere_radius(points: np.ndarray) -> float:
    """Radius of the sphere about the middle of the bounds of ``points`` (N, 3) that holds them all."""
    centre = (points.min(0) + points.max(0)) / 2
    return float(np.linalg.norm(points - centre, axis=1).max())


def _aligned(rotation: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box's axes (columns) and half extents reordered so its x axis is the one nearest the object's +x, then y."""
    order = [int(np.argmax(np.abs(rotation[0])))]
    rest = [k for k in range(3) if k != order[0]]
    order.append(max(rest, key=lambda k: abs(rotation[1, k])))
    order.append(next(k for k in range(3) if k not in order))
    axes = rotation[:, order] * np.sign(rotation[[0, 1, 2], order] + 1e-12)
    axes[:, 2] = np.cross(axes[:, 0], axes[:, 1])
    return axes, half[order]


def _fit(vertices: np.ndarray, name: str) -> Primitive:
    """A box (oriented bounding box), or a cylinder where the mesh looks like one, around a convex piece's vertices.

    A box's x axis is the one nearest the object's +x (the front: a panel's outer face is its +x face).
    """
    mesh = trimesh.Trimesh(vertices, process=False).convex_hull
    box = mesh.bounding_box_oriented
    extents, pose = np.asarray(box.primitive.extents), np.asarray(box.primitive.transform)
    ratio = mesh.volume / max(np.prod(extents), 1e-12)
    # two equal sides and the right share of the box: a cylinder along the third
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        if math.isclose(extents[others[0]], extents[others[1]], rel_tol=0.05) and \
                CYLINDER_VOLUME_RATIO[0] <= ratio <= CYLINDER_VOLUME_RATIO[1]:
            direction = pose[:3, axis]
            direction = direction * np.sign(direction[np.argmax(np.abs(direction))])
            # the generators' roll about the axis (frame_with_x_axis), so bounds come out the same
            rotation = frame_with_x_axis(direction)
            return Cylinder(float(extents[others].mean() / 2), float(extents[axis] / 2),
                            transform(pose[:3, 3], rotation), name)
    axes, half = _aligned(pose[:3, :3], extents / 2)
    return Box(tuple(float(h) for h in half), transform(pose[:3, 3], axes), name)


FRONTS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}
"""The ``asset_front=`` values: the model's side (in its own frame) that faces the robot once placed."""


def _opening(kind: str, origin: np.ndarray, axis: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """Where the moving part goes as the joint opens: a drawer along its axis, a door's middle about the hinge."""
    if kind == "prismatic":
        return axis
    centre = (moving.min(0) + moving.max(0)) / 2
    return np.cross(axis, centre - origin)


def _front(path: Path, joint_name: str, opening: np.ndarray, front: str | None) -> tuple[str, float]:
    """The model's front (a key of :data:`FRONTS`) and the turn about z (rad) that brings it to +x.

    Found from ``opening`` (where the part moves as it opens), or ``front`` where given.
    """
    if front is None:
        horizontal = np.linalg.norm(opening[:2])
        if horizontal < 0.5 * np.linalg.norm(opening):
            raise AssetError(f"{path}: cannot tell the front: joint {joint_name!r} moves its part toward "
                             f"{np.round(opening / np.linalg.norm(opening), 2).tolist()} as it opens, mostly "
                             f"{'up' if opening[2] > 0 else 'down'}; name the side that faces the robot with "
                             f"asset_front= (one of {list(FRONTS)})")
        front = ("+x" if opening[0] > 0 else "-x") if abs(opening[0]) >= abs(opening[1]) else \
            ("+y" if opening[1] > 0 else "-y")
    elif front not in FRONTS:
        raise AssetError(f"{path}: unknown front {front!r}; valid fronts: {list(FRONTS)}")
    x, y = FRONTS[front]
    return front, -math.atan2(y, x)


def _handle(parts: dict[str, list[Primitive]], named: bool) -> dict:
    """The handle's front point and normal, and the hook point and entry direction behind it (front at +x, closed).

    The handle is the named one or, where none is named, what stands off the movable part's face; without one, the
    front of the movable part's middle. Moves stand-off parts from ``parts["movable"]`` to ``parts["handle"]``. The
    room behind the handle is measured on the shapes the controller sees
    (:func:`~agent_aware_envs.objects.handle.handle_room`).
    """
    movable = parts["movable"]
    panel = max(movable or parts["handle"], key=lambda p: np.prod(np.ptp(p.corners(), axis=0)))
    face = float(panel.corners()[:, 0].max())
    if not named:
        standing = [p for p in movable if p is not panel and p.corners()[:, 0].min() >= face - 1e-3]
        parts["handle"] += standing
        parts["movable"] = [p for p in movable if not any(p is s for s in standing)]
    if not parts["handle"]:
        low, high = bounds(parts["movable"])
        point = np.array([high[0], (low[1] + high[1]) / 2, (low[2] + high[2]) / 2])
        return dict(found="none", point=point, normal=(1.0, 0.0, 0.0), hook=point, entry=(0.0, 0.0, -1.0), gap=0.0)
    room = handle_room([primitive_mesh(p)[0].astype(float) for p in parts["handle"]], face)
    return dict(found="by name" if named else "standing off the face", point=room.front, normal=(1.0, 0.0, 0.0),
                hook=room.hook, entry=room.entry, gap=room.gap)


@dataclass(frozen=True)
class _Source:
    """What a model is read from: its URDF, category, exporter's extras (``aae.json``) and part labels."""

    path: Path
    urdf: Path
    directory: Path
    category: str
    extra: dict
    labels: dict


def _source(source: str | Path, category: str | None) -> _Source:
    """The URDF and category of a model directory or a bare URDF, checked."""
    source = Path(source)
    if source.is_dir():
        urdf, directory = find_urdf(source), source
        category = read_category(source) if category is None else category
    elif source.is_file():
        urdf, directory = source, source.parent
        if category is None:
            raise AssetError(f"{source}: a bare URDF needs category= (one of {list(CATEGORIES)})")
    else:
        raise AssetError(f"{source}: no such model directory or URDF file")
    if category not in CATEGORIES:
        raise AssetError(f"{source}: unknown category {category!r}; valid categories: {list(CATEGORIES)}")
    extra_path = directory / "aae.json"
    extra = json.loads(extra_path.read_text()) if source.is_dir() and extra_path.is_file() else {}
    return _Source(source, urdf, directory, category, extra, _semantics(directory) if source.is_dir() else {})


@dataclass(frozen=True)
class _LinkTree:
    """Each link's pose in the root frame with every joint at zero, and the joint each link hangs from."""

    poses: dict[str, np.ndarray]
    parents: dict[str, UrdfJoint]

    def below(self, link: str, joint: UrdfJoint) -> bool:
        """Whether ``link`` moves with ``joint``."""
        while link in self.parents:
            if self.parents[link] is joint:
                return True
            link = self.parents[link].parent
        return False


def _link_tree(urdf: Path, links: dict, joints: list[UrdfJoint]) -> _LinkTree:
    """The links' poses at zero (all frozen there but the chosen joint, whose zero is "closed"), from the one root."""
    children = {j.child for j in joints}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise AssetError(f"{urdf}: expected one root link, found {roots}")
    poses, parents = {roots[0]: np.eye(4)}, {}
    pending = list(joints)
    while pending:
        ready = [j for j in pending if j.parent in poses]
        if not ready:
            raise AssetError(f"{urdf}: joints {[j.name for j in pending]} hang off no link of the tree")
        for j in ready:
            poses[j.child], parents[j.child] = poses[j.parent] @ j.origin, j
            pending.remove(j)
    return _LinkTree(poses, parents)


@dataclass(frozen=True)
class _Piece:
    """One convex piece of a model's collision geometry: its vertices (V, 3) in the root frame, where it came from."""

    vertices: np.ndarray
    name: str
    link: str
    named_handle: bool
    file: Path
    pose: np.ndarray


def _convex_parts(links: dict, tree: _LinkTree, extra: dict, threshold: float) -> tuple[list[_Piece], dict]:
    """Every collision element cut into convex pieces (:func:`convex_pieces`), and counts of what was made."""
    handle_files = set(extra.get("handle_objs", ()))
    pieces, made = [], dict(components=0, decomposed=0, flat=0, seconds=0.0, cached=0, meshes=0)
    for link, geometry in links.items():
        for mesh, pose, name, file_name in geometry:
            world = tree.poses[link] @ pose
            convex = convex_pieces(mesh, threshold)
            made["meshes"] += 1
            made["cached"] += convex.cached
            for key in ("components", "decomposed", "flat", "seconds"):
                made[key] += getattr(convex, key)
            # PartNet-Mobility names a handle's meshes "handle-<id>"; the exporter lists its own; others name the link
            named_handle = file_name in handle_files or "handle" in name.lower() or "handle" in link.lower()
            pieces += [_Piece(vertices @ world[:3, :3].T + world[:3, 3], name, link, named_handle, file, world)
                       for file, vertices in zip(convex.files, convex.vertices, strict=True)]
    return pieces, made


def _chosen_joint(model: _Source, links: dict, joints: list[UrdfJoint], tree: _LinkTree, pieces: list[_Piece],
                  joint: str | None) -> tuple[UrdfJoint, str, dict[str, str]]:
    """The joint the task moves, why (:func:`_pick_joint`), and each link's role (``movable`` or ``base``)."""
    movable = [j for j in joints if j.movable]
    sizes = {}
    for j in movable:
        points = [p.vertices for p in pieces if tree.below(p.link, j)]
        sizes[j.name] = float(np.prod(np.ptp(np.concatenate(points), axis=0))) if points else 0.0
    chosen, why = _pick_joint(model.urdf, movable, model.labels, model.category, joint, sizes)
    roles = {link: "movable" if tree.below(link, chosen) else "base" for link in links}
    if not any(roles[p.link] == "movable" for p in pieces):
        raise AssetError(f"{model.urdf}: the moving joint {chosen.name!r} carries no collision geometry")
    if not any(roles[p.link] == "base" for p in pieces):
        raise AssetError(f"{model.urdf}: nothing stays fixed "
                         f"(no collision geometry off the moving joint {chosen.name!r})")
    return chosen, why, roles


def _joint_frame(urdf: Path, chosen: UrdfJoint, tree: _LinkTree) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The chosen joint's (4, 4) frame and (3,) axis in the root frame and its (lower, upper), opening positive."""
    frame = tree.poses[chosen.parent] @ chosen.origin
    axis = frame[:3, :3] @ (chosen.axis / np.linalg.norm(chosen.axis))
    if chosen.limits is None and chosen.kind == "prismatic":
        raise AssetError(f"{urdf}: prismatic joint {chosen.name!r} has no <limit lower= upper=>: its travel is unknown")
    lower, upper = chosen.limits if chosen.limits is not None else (0.0, REVOLUTE_RANGE)
    if abs(lower) > abs(upper):  # the part opens toward negative values: turn the axis so opening is positive
        axis, lower, upper = -axis, -upper, -lower
    return frame, axis, lower, upper


@dataclass(frozen=True)
class _Placement:
    """How a model is placed: turned about z to face +x (``turn``), then scaled (``scale``)."""

    facing: str
    turn: np.ndarray
    scale: float
    jitter: tuple[float, float] | None
    scale_from: str

    @property
    def scaling(self) -> np.ndarray:
        """(4, 4) the scale alone."""
        return np.diag([self.scale, self.scale, self.scale, 1.0])

    @property
    def placed(self) -> np.ndarray:
        """(4, 4) the root frame to the placed one."""
        return self.scaling @ self.turn


def _placement(model: _Source, chosen: UrdfJoint, frame: np.ndarray, axis: np.ndarray, pieces: list[_Piece],
               roles: dict[str, str], scale: float | None, front: str | None) -> _Placement:
    """The turn that brings the front (found or given) to +x, as the generators' objects face, and the scale."""
    moving = np.concatenate([p.vertices for p in pieces if roles[p.link] == "movable"])
    facing, yaw = _front(model.urdf, chosen.name, _opening(chosen.kind, frame[:3, 3], axis, moving), front)
    turn = transform(rotation=rotation_about(np.array([0.0, 0.0, 1.0]), yaw))
    jitter, scale_from = None, "given"
    if scale is None:
        if "scale" in model.extra or not model.path.is_dir():
            scale = float(model.extra.get("scale", 1.0))
            scale_from = "aae.json" if "scale" in model.extra else "life-size, as a bare URDF is taken"
        else:
            everything = np.concatenate([p.vertices for p in pieces])
            scale = PAPER_SCALE[model.category] / _sphere_radius(everything)
            jitter = PAPER_SCALE_JITTER.get(model.category)
            scale_from = f"the paper's: a {PAPER_SCALE[model.category]:g} m bounding sphere"
    return _Placement(facing, turn, scale, jitter, scale_from)


def _fitted_parts(pieces: list[_Piece], roles: dict[str, str], placed: np.ndarray) -> tuple[dict, dict]:
    """The controller's boxes and cylinders, by role (base, movable, handle), and the handle (:func:`_handle`)."""
    parts: dict[str, list[Primitive]] = {"base": [], "movable": [], "handle": []}
    # a part whose every piece is named a handle (a door link called "handle_link") is its own handle: its bar is
    # found from the geometry
    own_handle = all(p.named_handle for p in pieces if roles[p.link] == "movable")
    for p in pieces:
        role = "handle" if p.named_handle and not own_handle and roles[p.link] == "movable" else roles[p.link]
        parts[role].append(_fit(p.vertices @ placed[:3, :3].T, p.name or role))
    handle = _handle(parts, named=bool(parts["handle"]))
    if own_handle and handle["found"] != "none":
        handle["found"] += " (the moving part is named as its own handle)"
    return parts, handle


def _mesh_files(pieces: list[_Piece], visuals: dict, tree: _LinkTree, roles: dict[str, str],
                placement: _Placement) -> tuple[list[MeshFile], list[MeshFile]]:
    """The simulator's collision pieces and visual meshes, placed."""
    placed, unscaled = placement.placed, np.linalg.inv(placement.scaling)

    def scaled(file, world, mesh_scale, part):
        return MeshFile(str(file), placed @ world @ unscaled, tuple(float(v) for v in mesh_scale * placement.scale),
                        part)

    collision = [scaled(p.file, p.pose, np.ones(3), roles[p.link]) for p in pieces]
    visual = [scaled(file, tree.poses[link] @ pose, mesh_scale, roles[link])
              for link, meshes in visuals.items() for file, pose, mesh_scale in meshes]
    return collision, visual


def _centred(parts: dict, collision: list[MeshFile], visual: list[MeshFile], frame: np.ndarray, handle: dict):
    """Everything moved so the object frame is the middle of the bounds, as the generators' is."""
    centre = np.mean(bounds(parts["base"] + parts["movable"] + parts["handle"]), axis=0)
    shift = transform(-centre)
    parts = {role: [p.moved(shift) for p in items] for role, items in parts.items()}
    handle = dict(handle, point=handle["point"] - centre, hook=handle["hook"] - centre)
    return parts, [m.moved(shift) for m in collision], [m.moved(shift) for m in visual], shift @ frame, handle


def _joint_spec(kind: str, frame: np.ndarray, axis: np.ndarray, lower: float, upper: float, scale: float) -> JointSpec:
    """The task's joint: a door's range the paper's 90 degrees at most, a drawer's travel scaled."""
    if kind == "revolute" and upper - lower > REVOLUTE_RANGE - 1e-3:
        upper = lower + REVOLUTE_RANGE  # the paper's 90 deg range (a URDF's "1.5708" counts as 90 deg)
    elif kind == "prismatic":
        lower, upper = lower * scale, upper * scale
    return JointSpec(kind, frame[:3, 3], axis, (float(lower), float(upper)))


def _ordered(parts: dict, kind: str) -> dict:
    """The movable pieces in the oracle's order: a door's largest piece first, a drawer's front-most one."""
    movable = sorted(parts["movable"], key=lambda p: -np.prod(np.ptp(p.corners(), axis=0)))
    if kind == "prismatic":
        movable.sort(key=lambda p: p.corners()[:, 0].max())
    return dict(parts, movable=movable)


def load_object(source: str | Path, category: str | None = None, *, joint: str | None = None,
                scale: float | None = None, front: str | None = None, threshold: float = COACD_THRESHOLD) -> ObjectSpec:
    """An :class:`ObjectSpec` from a model directory (PartNet-Mobility layout) or a single URDF file.

    Args:
        source: the directory, or a URDF (a user's own model).
        category: our category; default: the directory's ``meta.json`` (required for a bare URDF).
        joint: the name of the joint to move where the default pick (:func:`_pick_joint`) is not the one wanted.
        scale: length factor applied to the model. Default: the exporter's (``aae.json``, 1: its objects
            are life-size); for another model directory the paper's (:data:`PAPER_SCALE` of the model
            normalized to a unit bounding sphere; ``params["scale_jitter"]`` then holds the range an env
            draws a further factor from per episode); for a bare URDF 1 (a CAD model is life-size).
        front: the model's side that faces the robot (a key of :data:`FRONTS`); default: the side the chosen
            part opens toward.
        threshold: CoACD's concavity threshold for non-convex collision meshes
            (:mod:`~agent_aware_envs.objects.convex`).

    ``params["asset"]`` says what was understood: the joint and why, the frozen joints, the front, the handle,
    the convex pieces and the time their decomposition took, and where the joint physics came from.
    """
    model = _source(source, category)
    links, visuals, joints = _read_urdf(model.urdf)
    tree = _link_tree(model.urdf, links, joints)
    pieces, made = _convex_parts(links, tree, model.extra, threshold)
    chosen, why, roles = _chosen_joint(model, links, joints, tree, pieces, joint)
    frame, axis, lower, upper = _joint_frame(model.urdf, chosen, tree)
    placement = _placement(model, chosen, frame, axis, pieces, roles, scale, front)
    parts, handle = _fitted_parts(pieces, roles, placement.placed)
    collision, visual = _mesh_files(pieces, visuals, tree, roles, placement)
    frame, axis = placement.placed @ frame, placement.turn[:3, :3] @ axis
    if not model.extra:  # a model of unknown origin
        parts, collision, visual, frame, handle = _centred(parts, collision, visual, frame, handle)
    joint_spec = _joint_spec(chosen.kind, frame, axis, lower, upper, placement.scale)
    parts = _ordered(parts, chosen.kind)
    physics, physics_from = _physics(chosen, model.extra)
    asset = dict(scale_from=placement.scale_from, joint=chosen.name, joint_type=chosen.kind, joint_choice=why,
                 frozen=[j.name for j in joints if j.movable and j is not chosen], front=placement.facing,
                 front_given=front is not None, handle=handle["found"], handle_gap=handle["gap"],
                 pieces={role: len(items) for role, items in parts.items()}, physics=physics_from,
                 **{f"convex_{key}": value for key, value in made.items()}, convex_threshold=threshold)
    return _spec(model, parts, handle, joint_spec, physics, collision, visual, dict(
        model.extra.get("params", {}), source=str(model.path), scale=placement.scale, scale_jitter=placement.jitter,
        asset=asset))


def _spec(model: _Source, parts: dict, handle: dict, joint: JointSpec, physics: JointPhysics,
          collision: list[MeshFile], visual: list[MeshFile], params: dict) -> ObjectSpec:
    """The :class:`ObjectSpec`, validated; the exporter's extras override the found handle and placement."""
    extra = model.extra
    low, high = bounds(parts["base"] + parts["movable"] + parts["handle"])
    floor = (high[2] - low[2]) / 2
    spec = ObjectSpec(
        category=model.category, params=params,
        base_parts=tuple(parts["base"]), movable_parts=tuple(parts["movable"]), handle_parts=tuple(parts["handle"]),
        handle_point=np.asarray(extra.get("handle_point", handle["point"]), dtype=float),
        handle_normal=np.asarray(extra.get("handle_normal", handle["normal"]), dtype=float),
        hook_point=np.asarray(extra.get("hook_point", handle["hook"]), dtype=float),
        hook_direction=np.asarray(extra.get("hook_direction", handle["entry"]), dtype=float),
        joint=joint, physics=physics,
        center_z_range=tuple(extra.get("center_z_range", CENTER_Z.get(model.category, (floor, floor)))),
        collision_meshes=tuple(collision), visual_meshes=tuple(visual),
    )
    try:
        spec.validate()
    except ValueError as error:
        raise AssetError(f"{model.path}: {error}") from None
    return spec


def _physics(joint: UrdfJoint, extra: dict) -> tuple[JointPhysics, str]:
    """The joint's resistance, and where it came from: the exporter's, the URDF's ``<dynamics>``, or the defaults.

    A URDF's ``damping`` (N m s/rad, or N s/m for a slider) and ``friction`` (N m, or N) are this suite's viscous
    damping and Coulomb friction as they are; whether the part is counterbalanced is the default preset's.
    """
    default = REVOLUTE_PHYSICS if joint.kind == "revolute" else PRISMATIC_PHYSICS
    if "physics" in extra:
        return JointPhysics.from_json(extra["physics"]), "aae.json"
    if joint.dynamics is None:
        return default, "calibrated defaults"
    damping, friction = joint.dynamics
    if damping < 0 or friction < 0:
        raise AssetError(f"joint {joint.name!r}: <dynamics damping={damping} friction={friction}> must not be negative")
    return JointPhysics(friction, damping, default.counterbalanced), "URDF <dynamics>"


@functools.cache
def cached_object(source: str, category: str | None, joint: str | None, front: str | None = None,
                  threshold: float = COACD_THRESHOLD) -> ObjectSpec:
    """:func:`load_object`, once per set of arguments in a process: an env reloads its models every reset."""
    return load_object(source, category, joint=joint, front=front, threshold=threshold)


def scaled_object(spec: ObjectSpec, factor: float) -> ObjectSpec:
    """``spec`` with every length times ``factor`` (about the object frame's origin)."""
    def primitive(p: Primitive) -> Primitive:
        pose = p.pose.copy()
        pose[:3, 3] *= factor
        if isinstance(p, Box):
            return Box(tuple(factor * h for h in p.half_size), pose, p.name)
        return Cylinder(factor * p.radius, factor * p.half_length, pose, p.name)

    def mesh(m: MeshFile) -> MeshFile:
        pose = m.pose.copy()
        pose[:3, 3] *= factor
        return MeshFile(m.path, pose, tuple(factor * v for v in m.scale), m.part)

    joint = spec.joint
    limits = joint.limits if joint.type == "revolute" else tuple(factor * v for v in joint.limits)
    return dataclasses.replace(
        spec, params=dict(spec.params, scale=spec.params.get("scale", 1.0) * factor),
        base_parts=tuple(map(primitive, spec.base_parts)), movable_parts=tuple(map(primitive, spec.movable_parts)),
        handle_parts=tuple(map(primitive, spec.handle_parts)), handle_point=factor * spec.handle_point,
        hook_point=factor * spec.hook_point, joint=JointSpec(joint.type, factor * joint.origin, joint.axis, limits),
        collision_meshes=tuple(map(mesh, spec.collision_meshes)), visual_meshes=tuple(map(mesh, spec.visual_meshes)),
        center_z_range=(spec.center_z_range if spec.category in CENTER_Z
                        else tuple(factor * z for z in spec.center_z_range)),
    )
