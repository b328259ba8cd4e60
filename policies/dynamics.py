"""Rollout models for MPPI behind one ``Dynamics`` protocol.

``KinematicDynamics`` (the default) predicts K input sequences at once:

* the robot integrates its velocity inputs exactly (base inputs in the base frame);
* forward kinematics give the finger-tip pose and the robot's collision spheres;
* the finger (a row of 8 mm spheres) pushes the movable part quasi-statically:
  whenever it would penetrate the door, drawer or handle, the joint value moves
  (a few secant steps on the penetration depth) until it does not, within the
  joint limits;
* the clearance between the robot's spheres (the finger's included: a finger
  sweeping through the part while reaching would push it) and the object
  geometry, and between the spheres above the mobile base and the floor, feeds
  the collision cost (used while reaching only).

It is built only from the :class:`~agent_aware_envs.ObjectModel` and the
:class:`~policies.robot_model.RobotModel`, never from simulator state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from agent_aware_envs.objects.geometry import Box, bounds
from agent_aware_envs.objects.model import ObjectModel
from policies.costs import Rollout
from policies.geometry import PrimitiveSet, min_signed_distance
from policies.robot_model import RobotModel, link_points


@dataclass
class State:
    """What a rollout starts from.

    Attributes:
        q: (n_q,) robot joint values.
        object_q: object joint value.
        qd: (n_q,) current robot velocity in input coordinates (base velocities in the base
            frame), or None for rest.
    """

    q: torch.Tensor
    object_q: float
    qd: torch.Tensor | None = None


CLEARANCE_EXACT_WITHIN = 0.1
"""Robot-object distances are exact up to this (m); beyond it only a lower bound (the collision cost needs the sign)."""


class Dynamics(Protocol):
    def rollout(self, state: State, inputs: torch.Tensor, step_s: float, interacting: bool) -> Rollout:
        """Predict input sequences (K, T, n_u) from ``state``; ``interacting`` enables object motion."""
        ...


def rotate_about(points: torch.Tensor, axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotate points (..., P, 3) about the unit ``axis`` (3,) through the origin by ``angle`` (...)."""
    c, s = torch.cos(angle)[..., None, None], torch.sin(angle)[..., None, None]
    along = (points @ axis)[..., None] * axis
    return points * c + torch.cross(axis.expand_as(points), points, dim=-1) * s + along * (1 - c)


def _translation(position: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = position
    return matrix


class ObjectGeometry:
    """Torch view of an :class:`ObjectModel`: signed distances to its base and (moved) movable part."""

    def __init__(self, model: ObjectModel, dtype=torch.float32):
        spec = model.spec
        self.joint_type = spec.joint.type
        self.lower, self.upper = spec.joint.limits
        self.axis = torch.tensor(spec.joint.axis, dtype=dtype)
        self.origin = torch.tensor(spec.joint.origin, dtype=dtype)
        self.world_axis = torch.tensor(model.axis, dtype=dtype)
        self.world_origin = torch.tensor(model.origin, dtype=dtype)
        inverse = np.linalg.inv(model.pose)
        self.world_rotation = torch.tensor(inverse[:3, :3], dtype=dtype)
        self.world_offset = torch.tensor(inverse[:3, 3], dtype=dtype)
        self.base = [PrimitiveSet.from_primitives(spec.base_parts, kind, dtype) for kind in ("box", "cylinder")]
        movable = spec.movable_parts + spec.handle_parts
        self.movable = [PrimitiveSet.from_primitives(movable, kind, dtype) for kind in ("box", "cylinder")]
        # one box around everything the object can occupy (base, and the movable part over its whole
        # range, sampled every 5 degrees plus a margin for the arcs in between): a cheap first test
        sweep = np.linspace(self.lower, self.upper, 19)
        parts = list(spec.base_parts) + [p.moved(spec.joint.motion(v)) for v in sweep for p in movable]
        lower, upper = bounds(parts)
        self.bounding_box = PrimitiveSet.from_primitives([Box(tuple((upper - lower) / 2 + 0.01),
                                                              _translation((upper + lower) / 2))], "box", dtype)

    def part_motion(self, change: torch.Tensor) -> torch.Tensor:
        """World transforms (..., 4, 4) that carry the movable part through a joint change (...) (rad or m).

        A one-parameter motion (rotation about, or translation along, the fixed joint axis),
        so it does not depend on where the joint starts.
        """
        motion = torch.zeros(*change.shape, 4, 4, dtype=change.dtype)
        motion[..., 3, 3] = 1.0
        if self.joint_type == "prismatic":
            motion[..., :3, :3] = torch.eye(3, dtype=change.dtype)
            motion[..., :3, 3] = change[..., None] * self.world_axis
            return motion
        a = self.world_axis
        hat = torch.tensor([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]], dtype=change.dtype)
        c, s = torch.cos(change)[..., None, None], torch.sin(change)[..., None, None]
        rotation = torch.eye(3, dtype=change.dtype) + s * hat + (1 - c) * (hat @ hat)
        motion[..., :3, :3] = rotation
        motion[..., :3, 3] = self.world_origin - (rotation @ self.world_origin[:, None])[..., 0]
        return motion

    def to_object_frame(self, points: torch.Tensor) -> torch.Tensor:
        return points @ self.world_rotation.T + self.world_offset

    def to_closed_part(self, object_points: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """Object-frame points (..., P, 3) expressed in the movable part's closed placement at joint value (...)."""
        if self.joint_type == "prismatic":
            return object_points - value[..., None, None] * self.axis
        return rotate_about(object_points - self.origin, self.axis, -value) + self.origin

    def movable_distance(self, object_points: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """Signed distance (..., P) of object-frame points to the movable part at joint value (...)."""
        return min_signed_distance(self.movable, self.to_closed_part(object_points, value))

    def base_distance(self, object_points: torch.Tensor) -> torch.Tensor:
        return min_signed_distance(self.base, object_points)

    def distance(self, object_points: torch.Tensor, value: torch.Tensor, exact_within: float) -> torch.Tensor:
        """Signed distance (..., P) of object-frame points to the whole object at joint value (...).

        Exact where the point is within ``exact_within`` (m) of the object's bounding box;
        farther points get their distance to that box, a lower bound that already
        exceeds ``exact_within``, which saves the per-primitive work for most of the robot.
        """
        coarse = self.bounding_box.signed_distance(object_points)[..., 0]
        near = coarse < exact_within
        if not bool(near.any()):
            return coarse
        values = value[..., None].expand_as(coarse)[near]
        points = object_points[near]
        fine = torch.minimum(self.movable_distance(points[:, None], values), self.base_distance(points[:, None]))
        return coarse.masked_scatter(near, fine[:, 0])


class KinematicDynamics:
    """The default rollout model (see the module docstring).

    Args:
        robot: the robot model.
        object_model: the object snapshot (geometry and pose; the joint value comes with each state).
        collision_stride: evaluate robot-object clearance every this many steps (held in between).
        push_iterations: secant steps per time step that resolve finger penetration.
    """

    def __init__(self, robot: RobotModel, object_model: ObjectModel, collision_stride: int = 4,
                 push_iterations: int = 3):
        self.robot = robot
        self.object = ObjectGeometry(object_model, robot.dtype)
        self.collision_stride = collision_stride
        self.push_iterations = push_iterations
        self._finger_link = robot.chain.link_index("finger")
        rod = (robot.spheres.link_index == self._finger_link) & (robot.spheres.radii < 0.02)
        self._finger_local = robot.spheres.centres[rod]
        # the floor too is an obstacle, for every sphere but those of a mobile base (which stands on it)
        first_above_base = 0
        if robot.base_index is not None:
            yaw_joint = robot.chain.active_joint_names[max(robot.base_index)]
            base_link = next(j.child for j in robot.chain.joints if j.name == yaw_joint)
            first_above_base = robot.chain.link_index(base_link) + 1
        self._floor_spheres = robot.spheres.link_index >= first_above_base
        self.finger_radius = float(robot.spheres.radii[rod].max())

    def push(self, finger_points: torch.Tensor, finger_motion: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """Joint values (K,) after the finger pushes the part from ``value`` (K,).

        ``finger_points`` (K, P, 3) are the finger's sphere centres (object frame) now,
        ``finger_motion`` (K, 3) their displacement over the last step. A penetrated
        part gives way in the direction the finger pushes it (the sign of the finger's
        motion along the part's surface velocity at the contact), by secant steps on
        the penetration depth.
        """
        step = 1e-2 if self.object.joint_type == "revolute" else 3e-3
        for _ in range(self.push_iterations):
            distance = self.object.movable_distance(finger_points, value)
            depth, contact = (self.finger_radius - distance).max(-1)
            if not bool((depth > 0).any()):
                break
            point = finger_points[torch.arange(len(value)), contact]
            if self.object.joint_type == "revolute":
                surface_velocity = torch.cross(self.object.axis.expand_as(point), point - self.object.origin, dim=-1)
            else:
                surface_velocity = self.object.axis.expand_as(point)
            direction = torch.sign((finger_motion * surface_velocity).sum(-1))
            direction = torch.where(direction == 0, torch.ones_like(direction), direction)
            moved = self.finger_radius - self.object.movable_distance(finger_points, value + direction * step).max(-1).values
            slope = (depth - moved).clamp_min(1e-3) / step
            move = (depth.clamp_min(0.0) / slope).clamp_max(0.25)
            value = torch.where(depth > 0, value + direction * move, value)
            value = value.clamp(self.object.lower, self.object.upper)
        return value

    def rollout(self, state: State, inputs: torch.Tensor, step_s: float, interacting: bool) -> Rollout:
        K, T, _ = inputs.shape
        q = self.robot.integrate(state.q.to(inputs.dtype), inputs, step_s, state.qd)
        frames = self.robot.chain.frames(q)
        value = torch.full((K,), float(state.object_q), dtype=inputs.dtype)
        object_q = value.expand(T, K).T.clone()
        if interacting:
            finger = self.object.to_object_frame(link_points(frames, self._finger_link, self._finger_local))  # (K, T, P, 3)
            start_frames = self.robot.chain.frames(state.q.to(inputs.dtype))
            start = self.object.to_object_frame(link_points(start_frames, self._finger_link, self._finger_local))
            motion = torch.diff(finger.mean(-2), dim=1, prepend=start.mean(-2).expand(K, 1, 3))  # (K, T, 3)
            values = []
            for t in range(T):
                value = self.push(finger[:, t], motion[:, t], value)
                values.append(value)
            object_q = torch.stack(values, dim=1)
        return Rollout(q=q, ee_pose=self.robot.ee_pose(frames), object_q=object_q,
                       clearance=self.strided_clearance(frames, object_q), reach=self.robot.reach(frames))

    def strided_clearance(self, frames, object_q: torch.Tensor) -> torch.Tensor:
        """Clearance (K, T) of trajectories (chain frames of (K, T) joint values, object values (K, T)),
        evaluated every ``collision_stride`` steps and held in between (contacts change slowly at these speeds)."""
        T = object_q.shape[1]
        strided = torch.arange(0, T, self.collision_stride)
        clearance = self._clearance(self.robot.sphere_centres(frames, strided), object_q[:, strided])
        return clearance.repeat_interleave(self.collision_stride, dim=1)[:, :T]

    def clearance(self, q: torch.Tensor, object_q: torch.Tensor) -> torch.Tensor:
        """Smallest robot-object (and floor) distance (...) (m) at joint values ``q`` (..., n) and object values
        ``object_q`` (...); exact below ``CLEARANCE_EXACT_WITHIN``, a lower bound above."""
        return self._clearance(self.robot.sphere_centres(self.robot.chain.frames(q)), object_q)

    def _clearance(self, centres: torch.Tensor, object_q: torch.Tensor) -> torch.Tensor:
        # the finger counts too: while reaching, a finger that sweeps through the part would push it
        # (interacting, where touching is the point, has no collision cost)
        radii = self.robot.spheres.radii
        to_object = (self.object.distance(self.object.to_object_frame(centres), object_q, CLEARANCE_EXACT_WITHIN + radii)
                     - radii).min(-1).values
        to_floor = (centres[..., self._floor_spheres, 2] - radii[self._floor_spheres]).min(-1).values
        return torch.minimum(to_object, to_floor)
