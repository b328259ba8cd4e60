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
from pathlib import Path

import numpy as np
import trimesh

from agent_aware_envs.objects.geometry import (
    Box,
    Cylinder,
    MeshFile,
    Primitive,
    bounds,
    frame_with_x_axis,
    primitive_mesh,
    rpy_matrix,
    transform,
)
from agent_aware_envs.objects.procedural import (
    CATEGORIES,
    PRISMATIC_PHYSICS,
    REVOLUTE_PHYSICS,
    REVOLUTE_RANGE,
    JointPhysics,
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


def _rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation matrix (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pitch = math.asin(-max(-1.0, min(1.0, rotation[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        return math.atan2(rotation[2, 1], rotation[2, 2]), pitch, math.atan2(rotation[1, 0], rotation[0, 0])
    return math.atan2(-rotation[1, 2], rotation[1, 1]), pitch, 0.0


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
        hook_point=list(spec.hook_point), hook_direction=list(spec.hook_direction), center_z_range=list(spec.center_z_range),
        physics=dict(friction=spec.physics.friction, damping=spec.physics.damping,
                     stiction_damping=spec.physics.stiction_damping),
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
    """The model directories found (:func:`list_models`) of ``category`` for ``asset_ids=split`` (:data:`SPLIT_NAMES`)."""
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


def _read_urdf(path: Path):
    """The collision meshes, visual meshes and joints of a URDF, as (links, visuals, joints).

    ``links`` is {name: [(mesh path, (4, 4) pose in the link, scale (3,), element name)]} of collision meshes,
    ``visuals`` is {name: [(mesh path, pose, scale)]} of visual meshes, and ``joints`` is [dict].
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
        meshes = []
        # PartNet-Mobility names its visuals ("handle-12"), not always the collisions that share their meshes
        visual_names = {v.find("geometry/mesh").get("filename"): v.get("name") for v in link.findall("visual")
                        if v.find("geometry/mesh") is not None and v.get("name")}
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                shape = collision.find("geometry")
                found = None if shape is None or len(shape) == 0 else shape[0].tag
                raise AssetError(f"{path}: link {link.get('name')!r} has a <{found}> collision; only <mesh> collisions are read")
            file, origin, scale = _mesh_file(path, link, collision)
            name = collision.get("name") or visual_names.get(mesh.get("filename"), "")
            meshes.append((file, origin, scale, name))
        links[link.get("name")] = meshes
    joints = []
    for joint in root.iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise AssetError(f"{path}: joint {joint.get('name')!r} lacks a <parent> or <child>")
        axis = joint.find("axis")
        limit = joint.find("limit")
        joints.append(dict(
            name=joint.get("name"), type=joint.get("type"), parent=parent.get("link"), child=child.get("link"),
            origin=_origin(joint), axis=np.array([float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()]),
            limits=None if limit is None or limit.get("lower") is None else (float(limit.get("lower")), float(limit.get("upper"))),
        ))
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
    path = Path(directory) / "meta.json"
    if not path.is_file():
        raise AssetError(f"{path}: missing (it names the model's category)")
    try:
        name = json.loads(path.read_text()).get("model_cat")
    except json.JSONDecodeError as error:
        raise AssetError(f"{path}: malformed JSON ({error})") from None
    ours = {v: k for k, v in CATEGORY_NAMES.items()}
    if name not in ours:
        raise AssetError(f"{path}: unknown category {name!r}; known: {sorted(ours)}")
    return ours[name]


def _pick_joint(path: Path, joints, labels, joint_type: str | None, joint_name: str | None) -> dict:
    movable = [j for j in joints if j["type"] in ("revolute", "continuous", "prismatic")]
    if joint_name is not None:
        chosen = [j for j in movable if j["name"] == joint_name]
        if not chosen:
            raise AssetError(f"{path}: no movable joint {joint_name!r}; movable joints: {[j['name'] for j in movable]}")
        return chosen[0]
    if not movable:
        raise AssetError(f"{path}: no movable (revolute, continuous or prismatic) joint")

    def kind(j):
        return "prismatic" if j["type"] == "prismatic" else "revolute"

    candidates = [j for j in movable if joint_type is None or kind(j) == joint_type]
    if labels:
        labelled = [j for j in candidates if labels.get(j["child"], ("", ""))[1] in MOVABLE_LABELS[kind(j)]]
        candidates = labelled or candidates
    if not candidates:
        raise AssetError(f"{path}: no {joint_type} joint; movable joints: {[(j['name'], j['type']) for j in movable]}")
    if len(candidates) > 1:
        raise AssetError(f"{path}: {len(candidates)} joints could move ({[j['name'] for j in candidates]}); choose one with joint= (asset_joint= on an env)")
    return candidates[0]


def _sphere_radius(pieces) -> float:
    """Radius of the sphere about the middle of the bounds that holds every piece's vertices (V, 3)."""
    everything = np.concatenate([vertices for vertices, _, _ in pieces])
    centre = (everything.min(0) + everything.max(0)) / 2
    return float(np.linalg.norm(everything - centre, axis=1).max())


def _fit(vertices: np.ndarray, name: str) -> Primitive:
    """A box (oriented bounding box), or a cylinder where the mesh looks like one, around mesh vertices (V, 3)."""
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
            return Cylinder(float(extents[others].mean() / 2), float(extents[axis] / 2), transform(pose[:3, 3], rotation), name)
    return Box(tuple(float(e / 2) for e in extents), pose, name)


def load_object(source: str | Path, category: str | None = None, *, joint: str | None = None,
                scale: float | None = None) -> ObjectSpec:
    """An :class:`ObjectSpec` from a model directory (PartNet-Mobility layout) or a single URDF file.

    Args:
        source: the directory, or a URDF with one movable joint (a user's own model).
        category: our category; default: the directory's ``meta.json`` (required for a bare URDF).
        joint: the name of the joint to move where several match the category's part labels.
        scale: length factor applied to the model. Default: the exporter's (``aae.json``, 1: its objects
            are life-size); for another model directory the paper's (:data:`PAPER_SCALE` of the model
            normalized to a unit bounding sphere; ``params["scale_jitter"]`` then holds the range an env
            draws a further factor from per episode); for a bare URDF 1 (a CAD model is life-size).
    """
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
    links, visuals, joints = _read_urdf(urdf)
    labels = _semantics(directory) if source.is_dir() else {}
    # tables have drawers or doors; the other categories' parts turn
    wanted = None if category == "table" or joint is not None else "revolute"
    chosen = _pick_joint(urdf, joints, labels, wanted, joint)
    # link poses with every joint at zero (all frozen there but the chosen one, whose zero is "closed")
    by_child = {j["child"]: j for j in joints}
    roots = [name for name in links if name not in by_child]
    if len(roots) != 1:
        raise AssetError(f"{urdf}: expected one root link, found {roots}")
    poses, moving = {roots[0]: np.eye(4)}, {roots[0]: False}
    pending = list(joints)
    while pending:
        ready = [j for j in pending if j["parent"] in poses]
        if not ready:
            raise AssetError(f"{urdf}: joints {[j['name'] for j in pending]} hang off no link of the tree")
        for j in ready:
            poses[j["child"]] = poses[j["parent"]] @ j["origin"]
            moving[j["child"]] = moving[j["parent"]] or j is chosen
            pending.remove(j)
    handle_files = set(extra.get("handle_objs", ()))
    pieces = []  # (vertices in the root frame, name, role), one per connected piece of a collision mesh
    files = []  # (path, pose in the root frame, per-axis scale, role)
    for link, meshes in links.items():
        for file, pose, mesh_scale, name in meshes:
            try:
                mesh = trimesh.load(file, force="mesh")
            except Exception as error:  # trimesh raises many kinds on a bad file
                raise AssetError(f"{file}: unreadable mesh ({error})") from None
            if len(mesh.vertices) < 4:
                raise AssetError(f"{file}: a mesh with {len(mesh.vertices)} vertices encloses nothing")
            world = poses[link] @ pose
            # PartNet-Mobility names a handle's meshes "handle-<id>"; the exporter lists its own
            handle = file.name in handle_files or name.split("-")[0] == "handle"
            role = "handle" if handle else "movable" if moving[link] else "base"
            files.append((file, world, mesh_scale, role))
            # one convex shape per connected piece, as the simulator builds them (a decomposed mesh holds many)
            for piece in mesh.split(only_watertight=False) or [mesh]:
                vertices = (np.asarray(piece.vertices) * mesh_scale) @ world[:3, :3].T + world[:3, 3]
                pieces.append((vertices, name, role))
    jitter = None
    if scale is None:
        if "scale" in extra or not source.is_dir():
            scale = float(extra.get("scale", 1.0))
        else:
            scale, jitter = PAPER_SCALE[category] / _sphere_radius(pieces), PAPER_SCALE_JITTER.get(category)
    parts: dict[str, list[Primitive]] = {"base": [], "movable": [], "handle": []}
    for vertices, name, role in pieces:
        parts[role].append(_fit(vertices * scale, name or role))
    scaling = np.diag([scale, scale, scale, 1.0])
    def scaled(file, world, mesh_scale, part):
        return MeshFile(str(file), scaling @ world @ np.linalg.inv(scaling), tuple(float(v) for v in mesh_scale * scale), part)

    collision = [scaled(file, world, mesh_scale, "base" if role == "base" else "movable")
                 for file, world, mesh_scale, role in files]
    visual = [scaled(file, poses[link] @ pose, mesh_scale, "movable" if moving[link] else "base")
              for link, meshes in visuals.items() for file, pose, mesh_scale in meshes]
    if not parts["movable"] and not parts["handle"]:
        raise AssetError(f"{urdf}: the moving joint {chosen['name']!r} carries no collision mesh")
    if not parts["base"]:
        raise AssetError(f"{urdf}: nothing stays fixed (no collision mesh off the moving joint {chosen['name']!r})")
    frame = poses[chosen["parent"]] @ chosen["origin"]
    frame[:3, 3] *= scale
    if not extra:
        # a model of unknown origin: the object frame goes to the middle of its bounds, as the generators' is
        centre = np.mean(bounds(parts["base"] + parts["movable"] + parts["handle"]), axis=0)
        shift = transform(-centre)
        parts = {role: [p.moved(shift) for p in items] for role, items in parts.items()}
        collision = [mesh.moved(shift) for mesh in collision]
        visual = [mesh.moved(shift) for mesh in visual]
        frame = shift @ frame
    axis = frame[:3, :3] @ (chosen["axis"] / np.linalg.norm(chosen["axis"]))
    kind = "prismatic" if chosen["type"] == "prismatic" else "revolute"
    lower, upper = chosen["limits"] if chosen["limits"] is not None else (0.0, REVOLUTE_RANGE)
    if kind == "revolute" and upper - lower > REVOLUTE_RANGE - 1e-3:
        upper = lower + REVOLUTE_RANGE  # the paper's 90 deg range (a URDF's "1.5708" counts as 90 deg)
    else:
        lower, upper = lower * scale, upper * scale
    joint_spec = JointSpec(kind, frame[:3, 3], axis, (float(lower), float(upper)))
    everything = parts["base"] + parts["movable"] + parts["handle"]
    low, high = bounds(everything)
    handle = parts["handle"] or parts["movable"]
    h_low, h_high = bounds(handle)
    default_point = np.array([h_high[0], (h_low[1] + h_high[1]) / 2, (h_low[2] + h_high[2]) / 2])
    floor = (high[2] - low[2]) / 2
    spec = ObjectSpec(
        category=category, params=dict(extra.get("params", {}), source=str(source), scale=scale, scale_jitter=jitter),
        base_parts=tuple(parts["base"]), movable_parts=tuple(parts["movable"]), handle_parts=tuple(parts["handle"]),
        handle_point=np.asarray(extra.get("handle_point", default_point), dtype=float),
        handle_normal=np.asarray(extra.get("handle_normal", (1.0, 0.0, 0.0)), dtype=float),
        hook_point=np.asarray(extra.get("hook_point", default_point), dtype=float),
        hook_direction=np.asarray(extra.get("hook_direction", (0.0, 0.0, -1.0)), dtype=float),
        joint=joint_spec,
        physics=JointPhysics(**extra["physics"]) if "physics" in extra else (
            REVOLUTE_PHYSICS if kind == "revolute" else PRISMATIC_PHYSICS),
        center_z_range=tuple(extra.get("center_z_range", CENTER_Z.get(category, (floor, floor)))),
        collision_meshes=tuple(collision),
        visual_meshes=tuple(visual),
    )
    try:
        spec.validate()
    except ValueError as error:
        raise AssetError(f"{source}: {error}") from None
    return spec


@functools.cache
def cached_object(source: str, category: str | None, joint: str | None) -> ObjectSpec:
    """:func:`load_object`, once per (source, category, joint) in a process: an env reloads its models every reset."""
    return load_object(source, category, joint=joint)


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
        center_z_range=spec.center_z_range if spec.category in CENTER_Z else tuple(factor * z for z in spec.center_z_range),
    )
