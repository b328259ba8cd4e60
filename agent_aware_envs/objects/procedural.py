"""Procedural one-DoF articulated objects for the five categories of the paper.

Every object is one fixed base body plus one movable part on a revolute or
prismatic joint, described as an :class:`ObjectSpec`: boxes and cylinders in the
object frame. The object frame has its origin at the centre of the closed
object's bounding box, x pointing out of the front face (towards the robot), z up.
Sizes are absolute, in metres, within the ranges of real appliances.

Joint value 0 is closed. Revolute parts open by +90 degrees; drawers slide out
along +x over most of their depth.

Joint physics: a generated object carries the default preset's
(:mod:`agent_aware_envs.objects.physics`), which an env's ``joint_physics=``
replaces: a holding Coulomb friction, a viscous damping, and whether the movable
part is counterbalanced.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agent_aware_envs.objects.geometry import (
    Y_AXIS_CYLINDER,
    Z_AXIS_CYLINDER,
    Box,
    Cylinder,
    MeshFile,
    Primitive,
    bounds,
    rotation_about,
    transform,
)
from agent_aware_envs.objects.physics import DEFAULT_JOINT_PHYSICS, JointPhysics, preset

CATEGORIES = ("oven", "dishwasher", "safe", "table", "washing_machine")
REVOLUTE_RANGE = math.pi / 2
"""Paper setting: the articulation joint moves over 90 degrees."""
FLOOR_CLEARANCE = 0.005
"""The movable part must stay this far (m) above the floor over its whole range."""


REVOLUTE_PHYSICS = preset(DEFAULT_JOINT_PHYSICS).revolute
PRISMATIC_PHYSICS = preset(DEFAULT_JOINT_PHYSICS).prismatic
"""A generated object's joint physics (an env's ``joint_physics=`` replaces them)."""


@dataclass(frozen=True)
class JointSpec:
    """The movable part's joint, in the object frame.

    Attributes:
        type: "revolute" or "prismatic".
        origin: (3,) a point on the joint axis.
        axis: (3,) unit axis; positive motion opens.
        limits: (closed, open) joint values (rad or m).
    """

    type: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float]

    @property
    def range(self) -> float:
        """Length of the joint's travel, open limit minus closed limit (rad or m)."""
        return self.limits[1] - self.limits[0]

    def motion(self, q: float) -> np.ndarray:
        """Transform (4, 4) of the movable part at joint value ``q`` relative to its closed placement."""
        if self.type == "prismatic":
            return transform(self.axis * q)
        rotation = rotation_about(self.axis, q)
        return transform(self.origin - rotation @ self.origin, rotation)


@dataclass(frozen=True)
class ObjectSpec:
    """A procedural object variant.

    Attributes:
        category: one of :data:`CATEGORIES`.
        params: the sampled variant parameters (JSON-serialisable).
        base_parts: primitives of the fixed body (object frame).
        movable_parts: primitives of the movable panel/drawer at joint value 0 (object frame).
        handle_parts: primitives of the handle at joint value 0 (object frame), part of the movable link.
        handle_point: (3,) centre of the handle's front face at joint value 0.
        handle_normal: (3,) outward normal at ``handle_point``.
        hook_point: (3,) free space behind the handle where the finger fits to pull it (joint value 0).
        hook_direction: (3,) unit direction along which the finger enters that space.
        joint: the articulation joint.
        physics: the joint's resistance.
        center_z_range: (low, high) of the object's centre height above the floor (m).
        movable_density: density of the movable part (kg/m^3).
        base_density: density of the base (kg/m^3).
        collision_meshes: where given (a loaded model), the simulator's collision shapes are the convex
            pieces of these files instead of the primitives, which then stand for them in the controller.
        visual_meshes: where given (a loaded model), what a render device draws and a SAPIEN camera sees:
            these files as they are, with their materials and textures, instead of the primitives.
    """

    category: str
    params: dict
    base_parts: tuple[Primitive, ...]
    movable_parts: tuple[Primitive, ...]
    handle_parts: tuple[Primitive, ...]
    handle_point: np.ndarray
    handle_normal: np.ndarray
    hook_point: np.ndarray
    hook_direction: np.ndarray
    joint: JointSpec
    physics: JointPhysics
    center_z_range: tuple[float, float]
    movable_density: float = 400.0
    base_density: float = 800.0
    collision_meshes: tuple[MeshFile, ...] = ()
    visual_meshes: tuple[MeshFile, ...] = ()
    size: np.ndarray = field(init=False)

    def __post_init__(self):
        low, high = bounds(self.base_parts + self.movable_parts + self.handle_parts)
        object.__setattr__(self, "size", high - low)

    @property
    def variant_key(self) -> tuple:
        """Hashable identity of the variant (its parameters rounded to 0.1 mm; not the joint physics an env gave it)."""
        return tuple(
            (k, round(v, 4) if isinstance(v, float) else v) for k, v in sorted(self.params.items())
            if k != "joint_physics"
        )

    def validate(self) -> None:
        """Raise ValueError if the variant is not a physically sensible object."""
        for part in self.base_parts + self.movable_parts + self.handle_parts:
            dims = part.half_size if isinstance(part, Box) else (part.radius, part.half_length)
            if min(dims) <= 0:
                raise ValueError(f"{self.category}: part {part.name!r} has non-positive size {dims}")
        if self.joint.type not in ("revolute", "prismatic"):
            raise ValueError(f"{self.category}: joint type {self.joint.type!r}")
        if self.joint.type == "revolute" and not math.isclose(self.joint.range, REVOLUTE_RANGE):
            raise ValueError(f"{self.category}: revolute range {self.joint.range} != 90 deg")
        if self.joint.range <= 0:
            raise ValueError(f"{self.category}: empty joint range {self.joint.limits}")
        if not math.isclose(float(np.linalg.norm(self.joint.axis)), 1.0, rel_tol=1e-6):
            raise ValueError(f"{self.category}: joint axis is not a unit vector")
        lo, hi = bounds(self.movable_parts)
        if not np.all((self.handle_point[1:] >= lo[1:] - 0.02) & (self.handle_point[1:] <= hi[1:] + 0.02)):
            raise ValueError(f"{self.category}: handle point {self.handle_point} off the movable part {lo}..{hi}")
        if np.any(self.size < 0.1) or np.any(self.size > 2.0):
            raise ValueError(f"{self.category}: implausible size {self.size}")
        if self.center_z_range[0] < self.size[2] / 2 - 1e-6:
            raise ValueError(f"{self.category}: object would sink into the floor")
        if self.lowest_moving_point() < FLOOR_CLEARANCE:
            raise ValueError(f"{self.category}: the movable part hits the floor within its range")

    def lowest_moving_point(self) -> float:
        """Lowest height above the floor the movable part reaches anywhere in its range (object lowest placement)."""
        parts = self.movable_parts + self.handle_parts
        lowest = min(
            bounds([p.moved(self.joint.motion(q)) for p in parts])[0][2]
            for q in np.linspace(*self.joint.limits, 7)
        )
        return self.center_z_range[0] + lowest


# --------------------------------------------------------------------------- parts


def _hollow_body(depth, width, height, wall, name="body", with_top=True) -> list[Box]:
    """Five walls of a box open at the front (+x face), centred at the origin."""
    d, w, h, t = depth / 2, width / 2, height / 2, wall / 2
    parts = [
        Box((t, w, h), transform((-d + t, 0, 0)), f"{name}_back"),
        Box((d, t, h), transform((0, -w + t, 0)), f"{name}_left"),
        Box((d, t, h), transform((0, w - t, 0)), f"{name}_right"),
        Box((d, w, t), transform((0, 0, -h + t)), f"{name}_bottom"),
    ]
    if with_top:
        parts.append(Box((d, w, t), transform((0, 0, h - t)), f"{name}_top"))
    return parts


# Every handle builder returns (primitives, front point, hook point, hook direction): the hook
# point is free space behind the handle where a finger fits, entered along the hook direction,
# from which pulling outward (+x) pulls the handle.
FINGER_CLEARANCE = 0.025
"""Smallest gap behind a handle (m): the 16 mm finger plus margin."""


def _bar_handle(center, length, along: str, radius, standoff, flat: bool = False):
    """A bar held ``standoff`` in front of a face at ``center`` (x = face) by two posts.

    The bar is round (a cylinder of ``radius``) or flat (a slat 1.2 ``radius`` deep and 3 ``radius`` wide).
    """
    cx, cy, cz = center
    bar_x = cx + standoff
    if flat:
        depth = 0.6 * radius  # half extent toward the face
        half = (depth, length / 2, 1.5 * radius) if along == "y" else (depth, 1.5 * radius, length / 2)
        bar: Primitive = Box(half, transform((bar_x, cy, cz)), "handle_bar")
    else:
        depth = radius
        bar = Cylinder(radius, length / 2,
                       transform((bar_x, cy, cz), Y_AXIS_CYLINDER if along == "y" else Z_AXIS_CYLINDER),
                       "handle_bar")
    parts: list[Primitive] = [bar]
    post_half = (standoff / 2, radius * 0.8, radius * 0.8)
    for sign in (-1, 1):
        offset = np.array([0.0, sign * (length / 2 - radius), 0.0]) if along == "y" else np.array(
            [0.0, 0.0, sign * (length / 2 - radius)]
        )
        parts.append(Box(post_half, transform((cx + standoff / 2, cy + offset[1], cz + offset[2])), "handle_post"))
    # the gap between face and bar is open across the bar: from above for a horizontal bar, from the side otherwise
    hook = np.array([cx + (standoff - depth) / 2, cy, cz])
    entry = np.array([0.0, 0.0, -1.0]) if along == "y" else np.array([0.0, -1.0, 0.0])
    return parts, np.array([bar_x + depth, cy, cz]), hook, entry


def _lip_handle(center, length, along: str, thickness, reach, depth):
    """A pull lip: a plate ``reach`` in front of the face, joined to it along one edge (an L profile)."""
    cx, cy, cz = center
    plate_x = cx + reach + thickness / 2
    if along == "y":  # joined along the top edge, the gap opens downward
        plate = Box((thickness / 2, length / 2, depth / 2), transform((plate_x, cy, cz)), "handle_lip")
        strip = Box((reach / 2, length / 2, thickness / 2),
                    transform((cx + reach / 2, cy, cz + depth / 2 - thickness / 2)),
                    "handle_lip_strip")
        entry = np.array([0.0, 0.0, 1.0])
    else:  # joined along the +y edge, the gap opens toward -y
        plate = Box((thickness / 2, depth / 2, length / 2), transform((plate_x, cy, cz)), "handle_lip")
        strip = Box((reach / 2, thickness / 2, length / 2),
                    transform((cx + reach / 2, cy + depth / 2 - thickness / 2, cz)),
                    "handle_lip_strip")
        entry = np.array([0.0, 1.0, 0.0])
    hook = np.array([cx + reach / 2, cy, cz]) - entry * (depth / 2 - thickness) / 2
    return [plate, strip], np.array([cx + reach + thickness, cy, cz]), hook, entry


def _knob_handle(center, stem_radius, stem_length, cap_radius, cap_thickness):
    """A mushroom knob: a stem and a wider cap, so a finger can hook behind the cap."""
    cx, cy, cz = center
    stem = Cylinder(stem_radius, stem_length / 2, transform((cx + stem_length / 2, cy, cz)), "handle_knob_stem")
    cap_x = cx + stem_length + cap_thickness / 2
    cap = Cylinder(cap_radius, cap_thickness / 2, transform((cap_x, cy, cz)), "handle_knob_cap")
    # behind the cap, just above the stem (finger radius + 4 mm), entered from above
    hook = np.array([cx + stem_length / 2, cy, cz + stem_radius + 0.012])
    return [stem, cap], np.array([cap_x + cap_thickness / 2, cy, cz]), hook, np.array([0.0, 0.0, -1.0])


def _handle(kind: str, rng: np.random.Generator, center, span: float, along: str, params: dict,
            standoff=(0.04, 0.07)):
    """Sample a handle of ``kind`` on a face at ``center``; records its parameters in ``params``.

    Every handle leaves at least FINGER_CLEARANCE of free space behind it for the
    finger: bars stand ``standoff`` (bar axis to face, >= 4 cm for a bar of up to
    3 cm diameter) off the face, lips and knob caps stand off at least that far.
    """
    params["handle_type"] = kind
    if kind in ("bar", "flat_bar"):
        params["handle_length"] = float(span * rng.uniform(0.5, 0.85))
        params["handle_radius"] = float(rng.uniform(0.008, 0.015))
        params["handle_standoff"] = float(rng.uniform(*standoff))
        return _bar_handle(center, params["handle_length"], along, params["handle_radius"], params["handle_standoff"],
                           flat=kind == "flat_bar")
    if kind == "lip":
        params["handle_length"] = float(span * rng.uniform(0.4, 0.8))
        params["handle_thickness"] = float(rng.uniform(0.008, 0.012))
        params["handle_reach"] = float(rng.uniform(FINGER_CLEARANCE, 0.04))
        params["handle_depth"] = float(rng.uniform(0.04, 0.06))
        return _lip_handle(center, params["handle_length"], along, params["handle_thickness"], params["handle_reach"],
                           params["handle_depth"])
    params["handle_stem_radius"] = float(rng.uniform(0.006, 0.01))
    # the cap overhangs the finger hooked above the stem
    params["handle_radius"] = float(rng.uniform(params["handle_stem_radius"] + 0.025, 0.04))
    params["handle_length"] = float(rng.uniform(FINGER_CLEARANCE + 0.005, 0.045))
    params["handle_cap"] = float(rng.uniform(0.012, 0.02))
    return _knob_handle(center, params["handle_stem_radius"], params["handle_length"], params["handle_radius"],
                        params["handle_cap"])


def _side_hinge(params, rng, width_y: float, center_y: float, face_x: float, center_z: float):
    """Side hinge at one vertical edge of a door spanning ``width_y``: (origin, axis, free-edge y)."""
    side = str(rng.choice(["left", "right"]))
    params["hinge_side"] = side
    # hinge on +y ("left" seen from the robot facing -x) opens about +z, on -y about -z
    sign = 1.0 if side == "left" else -1.0
    origin = np.array([face_x, center_y + sign * width_y / 2, center_z])
    return origin, np.array([0.0, 0.0, sign]), center_y - sign * width_y / 2


# --------------------------------------------------------------------------- categories


def _front_door_appliance(rng, params, width, depth, height, door_bottom, door_top, handle_kinds, z_range, category,
                          door_thickness=(0.035, 0.06), standoff=(0.04, 0.07)):
    """Box body with a bottom-hinged front door (ovens, dishwashers)."""
    wall = float(rng.uniform(0.02, 0.03))
    door_t = float(rng.uniform(*door_thickness))
    params.update(width=width, depth=depth, height=height, wall=wall, door_thickness=door_t)
    body = _hollow_body(depth, width, height, wall)
    # the door sits in front of the body; panels above/below it are part of the base
    front = depth / 2
    if door_top < height / 2 - 1e-6:
        body.append(Box((door_t / 2, width / 2, (height / 2 - door_top) / 2),
                        transform((front + door_t / 2, 0, (height / 2 + door_top) / 2)), "control_panel"))
    if door_bottom > -height / 2 + 1e-6:
        body.append(Box((door_t / 2, width / 2, (door_bottom + height / 2) / 2),
                        transform((front + door_t / 2, 0, (door_bottom - height / 2) / 2)), "kick_panel"))
    door_h = door_top - door_bottom
    door = Box((door_t / 2, width / 2 - 0.002, door_h / 2),
               transform((front + door_t / 2, 0, door_bottom + door_h / 2)), "door")
    handle_z = door_bottom + door_h * float(rng.uniform(0.82, 0.93))
    params["handle_height"] = handle_z - door_bottom
    kind = str(rng.choice(handle_kinds))
    handle, point, hook, entry = _handle(kind, rng, (front + door_t, 0.0, handle_z), width, "y", params, standoff)
    joint = JointSpec("revolute", np.array([front, 0.0, door_bottom]), np.array([0.0, 1.0, 0.0]), (0.0, REVOLUTE_RANGE))
    return ObjectSpec(category, params, tuple(body), (door,), tuple(handle), point, np.array([1.0, 0, 0]),
                      hook, entry, joint, REVOLUTE_PHYSICS, z_range)


def sample_oven(rng: np.random.Generator) -> ObjectSpec:
    """Wall oven at counter height: bottom-hinged door, a round or flat bar handle near its top.

    Bars only, as on the dishwasher: a lip on a bottom-hinged door opens
    downward, and the finger, entering it from below, could not reach in past the door.
    """
    width, depth, height = (float(rng.uniform(*r)) for r in ((0.55, 0.76), (0.48, 0.62), (0.45, 0.70)))
    panel = float(rng.uniform(0.0, 0.12))
    params: dict = dict(control_panel=panel)
    z = (0.75, 0.95)
    return _front_door_appliance(rng, params, width, depth, height, -height / 2, height / 2 - panel,
                                 ["bar", "flat_bar"], z, "oven")


def sample_dishwasher(rng: np.random.Generator) -> ObjectSpec:
    """Compact (countertop) dishwasher: a base strip below a thin bottom-hinged door, a bar handle at the top.

    Placed as the paper places its dishwashers: at 45-55% of the unit-sphere
    size, centre 0.75-0.95 m up (a full-size floor-standing door opened flat
    lies 5-10 cm above the floor, where no arm reaches under it to close it).
    """
    width, depth, height = (float(rng.uniform(*r)) for r in ((0.50, 0.60), (0.45, 0.55), (0.44, 0.60)))
    kick = float(rng.uniform(0.03, 0.06))
    panel = float(rng.uniform(0.0, 0.04))
    params: dict = dict(kick=kick, control_panel=panel)
    z = (0.75, 0.95)
    return _front_door_appliance(rng, params, width, depth, height, -height / 2 + kick, height / 2 - panel,
                                 ["bar", "flat_bar"], z, "dishwasher", door_thickness=(0.03, 0.045),
                                 standoff=(0.035, 0.05))


def sample_safe(rng: np.random.Generator) -> ObjectSpec:
    """Thick-walled safe on a stand: side-hinged door with a knob, bar or lever handle."""
    width, depth, height = (float(rng.uniform(*r)) for r in ((0.35, 0.65), (0.35, 0.6), (0.35, 0.7)))
    wall = float(rng.uniform(0.03, 0.05))
    door_t = float(rng.uniform(0.04, 0.08))
    params: dict = dict(width=width, depth=depth, height=height, wall=wall, door_thickness=door_t)
    body = _hollow_body(depth, width, height, wall)
    front = depth / 2
    door = Box((door_t / 2, width / 2 - 0.002, height / 2 - 0.002), transform((front + door_t / 2, 0, 0)), "door")
    origin, axis, free_y = _side_hinge(params, rng, width, 0.0, front, 0.0)
    handle_y = free_y + (1 if free_y < 0 else -1) * width * float(rng.uniform(0.1, 0.2))
    handle_z = height * float(rng.uniform(-0.1, 0.1))
    params["handle_offset"] = abs(handle_y - free_y)
    kind = str(rng.choice(["knob", "bar", "lever"]))
    if kind == "lever":
        params["handle_type"] = "lever"
        params["handle_length"] = float(rng.uniform(0.1, 0.18))
        params["handle_radius"] = float(rng.uniform(0.01, 0.015))
        params["handle_standoff"] = float(rng.uniform(0.04, 0.06))
        handle, point, hook, entry = _bar_handle((front + door_t, handle_y, handle_z), params["handle_length"], "y",
                                                 params["handle_radius"], params["handle_standoff"])
    else:
        handle, point, hook, entry = _handle(kind, rng, (front + door_t, handle_y, handle_z), height * 0.6, "z", params)
    z = (max(0.55, height / 2), 0.9)
    joint = JointSpec("revolute", origin, axis, (0.0, REVOLUTE_RANGE))
    return ObjectSpec("safe", params, tuple(body), (door,), tuple(handle), point, np.array([1.0, 0, 0]),
                      hook, entry, joint, REVOLUTE_PHYSICS, z)


def sample_washing_machine(rng: np.random.Generator) -> ObjectSpec:
    """Front-loading washing machine: round porthole door hinged at one side."""
    width, depth, height = (float(rng.uniform(*r)) for r in ((0.58, 0.62), (0.5, 0.62), (0.82, 0.88)))
    radius = float(rng.uniform(0.16, 0.22))
    door_t = float(rng.uniform(0.05, 0.09))
    door_z = float(rng.uniform(-0.08, 0.02))
    params: dict = dict(width=width, depth=depth, height=height, door_radius=radius, door_thickness=door_t,
                        door_z=door_z)
    body = [Box((depth / 2, width / 2, height / 2), transform(), "body")]
    front = depth / 2
    door = Cylinder(radius, door_t / 2, transform((front + door_t / 2, 0.0, door_z)), "door")
    origin, axis, free_y = _side_hinge(params, rng, 2 * radius, 0.0, front, door_z)
    handle_y = free_y + (1 if free_y < 0 else -1) * radius * 0.25
    kind = str(rng.choice(["bar", "lip"]))
    handle, point, hook, entry = _handle(kind, rng, (front + door_t, handle_y, door_z), radius * 0.9, "z", params)
    joint = JointSpec("revolute", origin, axis, (0.0, REVOLUTE_RANGE))
    return ObjectSpec("washing_machine", params, tuple(body), (door,), tuple(handle), point,
                      np.array([1.0, 0, 0]), hook, entry, joint, REVOLUTE_PHYSICS, (height / 2, height / 2))


def _table_frame(width, depth, height, top_t, leg) -> list[Box]:
    parts = [Box((depth / 2, width / 2, top_t / 2), transform((0, 0, height / 2 - top_t / 2)), "top")]
    leg_h = height - top_t
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(Box((leg / 2, leg / 2, leg_h / 2),
                             transform((sx * (depth / 2 - leg / 2), sy * (width / 2 - leg / 2), -top_t / 2)), "leg"))
    return parts


def sample_table(rng: np.random.Generator) -> ObjectSpec:
    """Table with a drawer under the top (prismatic) or a side-hinged cabinet door (revolute)."""
    width, depth, height = (float(rng.uniform(*r)) for r in ((0.8, 1.4), (0.5, 0.8), (0.7, 0.8)))
    top_t = float(rng.uniform(0.025, 0.04))
    leg = float(rng.uniform(0.04, 0.06))
    variant = str(rng.choice(["drawer", "door"]))
    params: dict = dict(width=width, depth=depth, height=height, top=top_t, leg=leg, variant=variant)
    parts = _table_frame(width, depth, height, top_t, leg)
    wall = 0.015
    front = depth / 2
    bay_w = float(rng.uniform(0.35, min(0.6, width - 2 * leg - 0.05)))
    bay_y = float(rng.uniform(-1, 1)) * (width / 2 - leg - bay_w / 2)
    params.update(bay_width=bay_w, bay_y=bay_y)
    top_under = height / 2 - top_t
    if variant == "drawer":
        bay_h = float(rng.uniform(0.12, 0.18))
        params["bay_height"] = bay_h
        bay_d = depth - 0.04
        housing = _hollow_body(bay_d, bay_w, bay_h, wall, "housing", with_top=False)
        bay_z = top_under - bay_h / 2
        parts += [p.moved(transform((front - bay_d / 2, bay_y, bay_z))) for p in housing]
        drawer_d = bay_d * float(rng.uniform(0.75, 0.9))
        params["drawer_depth"] = drawer_d
        front_t = 0.02
        tray_w, tray_h = bay_w - 2 * wall - 0.01, bay_h - wall - 0.02
        tray_z = bay_z - bay_h / 2 + wall + 0.003 + tray_h / 2
        tray = _hollow_body(drawer_d, tray_w, tray_h, 0.012, "drawer", with_top=False)
        movable = [p.moved(transform((front - drawer_d / 2, bay_y, tray_z))) for p in tray]
        movable.append(Box((front_t / 2, bay_w / 2 - 0.003, bay_h / 2 - 0.003),
                           transform((front + front_t / 2, bay_y, bay_z)), "drawer_front"))
        kind = str(rng.choice(["bar", "knob", "lip"]))
        handle, point, hook, entry = _handle(kind, rng, (front + front_t, bay_y, bay_z), bay_w * 0.7, "y", params)
        joint = JointSpec("prismatic", np.array([front, bay_y, bay_z]), np.array([1.0, 0.0, 0.0]),
                          (0.0, 0.85 * drawer_d))
        physics = PRISMATIC_PHYSICS
    else:
        bay_h = float(rng.uniform(0.4, height - top_t - 0.1))
        params["bay_height"] = bay_h
        bay_d = depth - 0.04
        housing = _hollow_body(bay_d, bay_w, bay_h, wall, "cabinet", with_top=False)
        bay_z = top_under - bay_h / 2
        parts += [p.moved(transform((front - bay_d / 2, bay_y, bay_z))) for p in housing]
        door_t = 0.02
        movable = [Box((door_t / 2, bay_w / 2 - 0.003, bay_h / 2 - 0.003),
                       transform((front + door_t / 2, bay_y, bay_z)), "door")]
        origin, axis, free_y = _side_hinge(params, rng, bay_w, bay_y, front, bay_z)
        handle_y = free_y + (1 if free_y < bay_y else -1) * bay_w * 0.12
        kind = str(rng.choice(["bar", "knob"]))
        handle, point, hook, entry = _handle(kind, rng, (front + door_t, handle_y, bay_z), bay_h * 0.6, "z", params)
        joint = JointSpec("revolute", origin, axis, (0.0, REVOLUTE_RANGE))
        physics = REVOLUTE_PHYSICS
    return ObjectSpec("table", params, tuple(parts), tuple(movable), tuple(handle), point,
                      np.array([1.0, 0, 0]), hook, entry, joint, physics, (height / 2, height / 2))


GENERATORS: dict[str, Callable[[np.random.Generator], ObjectSpec]] = dict(
    oven=sample_oven,
    dishwasher=sample_dishwasher,
    safe=sample_safe,
    table=sample_table,
    washing_machine=sample_washing_machine,
)


def sample_object(category: str, rng: np.random.Generator) -> ObjectSpec:
    """Sample and validate one variant of ``category``."""
    if category not in GENERATORS:
        raise ValueError(f"unknown object category {category!r}; valid categories: {list(GENERATORS)}")
    spec = GENERATORS[category](rng)
    spec.validate()
    return spec
