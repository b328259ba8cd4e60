"""URDF/SRDF generation for the finger robots.

The Panda arm comes from the URDF and meshes shipped inside the ``mani-skill``
wheel; the gripper is replaced by one fixed cylindrical finger and, for the
mobile robot, a holonomic base made of three virtual joints (x, y, yaw) is put
under it. The generated files are written once into a cache directory keyed by
their content, so every process loads the same file and nothing is downloaded.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from mani_skill import PACKAGE_ASSET_DIR

from agent_aware_envs.native import cache_dir

PANDA_DIR = Path(PACKAGE_ASSET_DIR) / "robots" / "panda"
PANDA_URDF = PANDA_DIR / "panda_v2.urdf"
PANDA_SRDF = PANDA_DIR / "panda_v2.srdf"

FINGER_RADIUS = 0.008
"""Radius of the cylindrical finger (m), as in the paper's hardware."""
FINGER_LENGTH = 0.07
"""Length of the finger beyond the Panda flange (m)."""
FINGER_MOUNT_RADIUS = 0.03
FINGER_MOUNT_THICKNESS = 0.01

FLOAT_SLIDE_MASS = 2.5
"""Mass (kg) of each of the floating finger's three slide links, and FLOAT_TURN_INERTIA (kg m^2) of each of its
three turn links: virtual links, standing for the arm's inertia at its hand. The PI controller's gains are scaled by
the joints' inertia and its integral is bounded, so a joint can push only about inertia x k_i x the bound; with links
of 0.2 kg (slides) and 1e-3 kg m^2 (turns) the slides pushed at most 47 N and the turns held under 1 N m, and a door's
reaction turned the finger off a handle (docs/experiments/2026-12-25-floating-finger-strength.md). With these each
joint reaches its effort limit (200 N, 20 N m)."""
FLOAT_TURN_INERTIA = 0.1

BASE_SIZE = (0.6, 0.5, 0.35)
"""Mobile base box (x, y, z) in metres; its bottom floats 5 cm above the floor."""
BASE_CLEARANCE = 0.05
BASE_MASS = 40.0
ARM_MOUNT_X = 0.12
"""Forward offset of the Panda's link0 on the base top (m)."""

ARM_LINKS = [f"panda_link{i}" for i in range(9)]
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 9)]


def _cache_dir() -> Path:
    path = cache_dir() / "robots"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _inertial(mass: float, ixx: float, iyy: float, izz: float, xyz="0 0 0") -> ET.Element:
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz=xyz, rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{mass}")
    ET.SubElement(
        inertial, "inertia", ixx=f"{ixx}", ixy="0", ixz="0", iyy=f"{iyy}", iyz="0", izz=f"{izz}"
    )
    return inertial


def _shape(tag: str, geometry: ET.Element, xyz: str, color: str | None = None) -> ET.Element:
    element = ET.Element(tag)
    ET.SubElement(element, "origin", xyz=xyz, rpy="0 0 0")
    wrapper = ET.SubElement(element, "geometry")
    wrapper.append(geometry)
    if color is not None:
        material = ET.SubElement(element, "material", name=f"m_{color.replace(' ', '_')}")
        ET.SubElement(material, "color", rgba=color)
    return element


def _link(name: str, inertial: ET.Element | None = None, shapes=()) -> ET.Element:
    link = ET.Element("link", name=name)
    if inertial is not None:
        link.append(inertial)
    for shape in shapes:
        link.append(shape)
    return link


def _joint(name, kind, parent, child, xyz="0 0 0", axis=None, limit=None, rpy="0 0 0") -> ET.Element:
    joint = ET.Element("joint", name=name, type=kind)
    ET.SubElement(joint, "origin", xyz=xyz, rpy=rpy)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    if axis is not None:
        ET.SubElement(joint, "axis", xyz=axis)
    if limit is not None:
        ET.SubElement(joint, "limit", **{k: f"{v}" for k, v in limit.items()})
    return joint


def _finger_links(parent: str, rpy: str = "0 0 0") -> list[ET.Element]:
    """Mount disk + cylinder finger (along its link's z) + a massless tip frame ``finger_tip``, under ``parent``."""
    mount = ET.Element("cylinder", radius=f"{FINGER_MOUNT_RADIUS}", length=f"{FINGER_MOUNT_THICKNESS}")
    finger = ET.Element("cylinder", radius=f"{FINGER_RADIUS}", length=f"{FINGER_LENGTH}")
    half_mount = FINGER_MOUNT_THICKNESS / 2
    shapes = []
    for tag in ("visual", "collision"):
        color = "0.3 0.3 0.3 1" if tag == "visual" else None
        shapes.append(_shape(tag, mount, f"0 0 {half_mount}", color))
        shapes.append(_shape(tag, finger, f"0 0 {FINGER_MOUNT_THICKNESS + FINGER_LENGTH / 2}", color))
    tip_z = FINGER_MOUNT_THICKNESS + FINGER_LENGTH
    return [
        _link("finger", _inertial(0.1, 1e-4, 1e-4, 5e-5, xyz=f"0 0 {tip_z / 2}"), shapes),
        _joint("finger_joint", "fixed", parent, "finger", rpy=rpy),
        _link("finger_tip"),
        _joint("finger_tip_joint", "fixed", "finger", "finger_tip", xyz=f"0 0 {tip_z}"),
    ]


def _panda_arm() -> list[ET.Element]:
    """Panda links 0-8 and joints 1-8 from the wheel's URDF, mesh paths made absolute."""
    root = ET.parse(PANDA_URDF).getroot()
    elements = []
    for child in root:
        name = child.get("name")
        if (child.tag == "link" and name in ARM_LINKS) or (child.tag == "joint" and name in ARM_JOINTS):
            for mesh in child.iter("mesh"):
                mesh.set("filename", str(PANDA_DIR / mesh.get("filename")))
            elements.append(child)
    return elements


def _panda_collision_pairs(extra_links: set[str]) -> list[tuple[str, str]]:
    kept = set(ARM_LINKS) | extra_links
    pairs = []
    for element in ET.parse(PANDA_SRDF).getroot().iter("disable_collisions"):
        a, b = element.get("link1"), element.get("link2")
        if a in kept and b in kept:
            pairs.append((a, b))
    return pairs


def mobile_panda_finger_urdf() -> list[ET.Element]:
    """Links and joints of the mobile robot: virtual x, y, yaw base joints, the base box, the Panda arm, the finger."""
    sx, sy, sz = BASE_SIZE
    base_box = ET.Element("box", size=f"{sx} {sy} {sz}")
    base_center = f"0 0 {BASE_CLEARANCE + sz / 2}"
    base_shapes = [
        _shape("visual", base_box, base_center, "0.85 0.85 0.85 1"),
        _shape("collision", base_box, base_center),
    ]
    base_inertia = BASE_MASS / 12.0
    virtual = _inertial(1.0, 0.01, 0.01, 0.01)
    elements = [
        _link("root"),
        _link("base_x_link", virtual),
        _link("base_y_link", _inertial(1.0, 0.01, 0.01, 0.01)),
        _link(
            "base_link",
            _inertial(
                BASE_MASS,
                base_inertia * (sy**2 + sz**2),
                base_inertia * (sx**2 + sz**2),
                base_inertia * (sx**2 + sy**2),
                xyz=base_center,
            ),
            base_shapes,
        ),
        _joint("base_x_joint", "prismatic", "root", "base_x_link", axis="1 0 0",
               limit=dict(lower=-20, upper=20, effort=2000, velocity=1.0)),
        _joint("base_y_joint", "prismatic", "base_x_link", "base_y_link", axis="0 1 0",
               limit=dict(lower=-20, upper=20, effort=2000, velocity=1.0)),
        _joint("base_yaw_joint", "continuous", "base_y_link", "base_link", axis="0 0 1",
               limit=dict(effort=500, velocity=1.5)),
        *_panda_arm(),
        _joint("arm_mount_joint", "fixed", "base_link", "panda_link0",
               xyz=f"{ARM_MOUNT_X} 0 {BASE_CLEARANCE + sz}"),
        *_finger_links("panda_link8"),
    ]
    return elements


def floating_finger_urdf() -> list[ET.Element]:
    """x, y, z prismatic joints, then yaw (z), pitch (y), roll (x); the finger points along the last x.

    With the finger along x the horizontal poses used to approach a front face are
    far from the chain's singularity (pitch = +-90 deg, finger vertical).
    """
    elements = [_link("root")]
    parent = "root"
    axes = [("x", "prismatic", "1 0 0"), ("y", "prismatic", "0 1 0"), ("z", "prismatic", "0 0 1"),
            ("yaw", "continuous", "0 0 1"), ("pitch", "continuous", "0 1 0"), ("roll", "continuous", "1 0 0")]
    for name, kind, axis in axes:
        child = f"float_{name}_link"
        limit = dict(lower=-20, upper=20, effort=500, velocity=1.0) if kind == "prismatic" else dict(
            effort=50, velocity=3.0)
        elements += [
            _link(child, _inertial(FLOAT_SLIDE_MASS, 1e-3, 1e-3, 1e-3) if kind == "prismatic" else _inertial(
                0.05, FLOAT_TURN_INERTIA, FLOAT_TURN_INERTIA, FLOAT_TURN_INERTIA)),
            _joint(f"float_{name}_joint", kind, parent, child, axis=axis, limit=limit),
        ]
        parent = child
    elements += _finger_links(parent, rpy=f"0 {math.pi / 2} 0")
    return elements


def _robot_texts(name: str, elements: list[ET.Element], ignore_pairs: list[tuple[str, str]],
                 visual: bool) -> tuple[str, str]:
    """The URDF and SRDF texts of robot ``name`` (the SRDF lists the collision pairs to ignore).

    With ``visual=False`` every ``<visual>`` is dropped: SAPIEN raises on any visual
    shape or render material when there is no render device.
    """
    robot = ET.Element("robot", name=name)
    robot.extend(elements)
    if not visual:
        for link in robot.iter("link"):
            for element in link.findall("visual"):
                link.remove(element)
    srdf = ET.Element("robot", name=name)
    for a, b in ignore_pairs:
        ET.SubElement(srdf, "disable_collisions", link1=a, link2=b, reason="Adjacent")
    return ET.tostring(robot, encoding="unicode"), ET.tostring(srdf, encoding="unicode")


def _written(name: str, urdf_text: str, srdf_text: str) -> str:
    """The cache's ``<name>-<hash>.urdf`` of these texts, its ``.srdf`` beside it, written where missing; its path."""
    digest = hashlib.sha1((urdf_text + srdf_text).encode()).hexdigest()[:12]
    urdf_path = _cache_dir() / f"{name}-{digest}.urdf"
    if not urdf_path.exists():
        # write-then-rename so concurrent workers never read a half-written file
        for path, text in ((urdf_path.with_suffix(".srdf"), srdf_text), (urdf_path, urdf_text)):
            tmp = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
            tmp.write_text(text)
            tmp.replace(path)
    return str(urdf_path)


@functools.cache
def _mobile_panda_finger_texts(visual: bool) -> tuple[str, str]:
    # made once per process: an env builds its robot anew at every reset to a new object
    pairs = _panda_collision_pairs(set())
    pairs += [("base_link", "panda_link0"), ("base_link", "panda_link1"), ("base_link", "panda_link2"),
              ("finger", "panda_link7"), ("finger", "panda_link6"), ("finger", "panda_link5")]
    return _robot_texts("mobile_panda_finger", mobile_panda_finger_urdf(), pairs, visual)


@functools.cache
def _floating_finger_texts(visual: bool) -> tuple[str, str]:
    return _robot_texts("floating_finger", floating_finger_urdf(), [], visual)


def mobile_panda_finger_path(visual: bool) -> str:
    """Path of the mobile robot's generated URDF (with visual shapes when ``visual``), its SRDF beside it."""
    return _written("mobile_panda_finger", *_mobile_panda_finger_texts(visual))


def floating_finger_path(visual: bool) -> str:
    """Path of the floating finger's generated URDF (with visual shapes when ``visual``), its SRDF beside it."""
    return _written("floating_finger", *_floating_finger_texts(visual))
