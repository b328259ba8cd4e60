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

The inputs are integrated at every step; kinematics, contacts and costs are
evaluated every ``cost_stride``-th step (:func:`evaluated_steps`), each such step
standing for the ones since the last: at the robot's speeds a contact or a
cost changes little over 0.06 s, and the evaluation is where the time goes.

The clearance and the push run in small C kernels (:mod:`policies.native`) where a
C compiler builds them: per sphere and per primitive they skip what cannot be near,
where the torch code here (their definition, and the fallback) can only skip per
batch. :meth:`KinematicDynamics.fused_cost` goes further: the whole rollout and the
controller's mode cost in one native call, as MPPI evaluates them.

The object's joint physics enters as the quasi-static push assumes it: the part
moves only where the finger pushes it and stays where it is left, as the task's
holding friction makes it (:mod:`agent_aware_envs.objects.physics`). How hard the
finger must push (friction, damping, the part's weight) is left to the robot's
low-level controller. A part that does not hold itself (its weight's torque above
its friction, as under the ``damping-weighted`` preset) falls in the simulator and
not here: the ``physx`` model (:mod:`policies.physx_dynamics`) simulates the
task's joint physics whole.

It is built only from the :class:`~agent_aware_envs.ObjectModel` and the
:class:`~policies.robot_model.RobotModel`, never from simulator state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from agent_aware_envs.objects.geometry import bounds
from agent_aware_envs.objects.model import ObjectModel
from policies import native
from policies.costs import INTERACTING, REACHING, Reference, Rollout, mode_cost_parameters
from policies.geometry import PrimitiveSet, min_signed_distance
from policies.kinematics import NativeFrames, link_pose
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


def evaluated_steps(num_steps: int, stride: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Indices (T',) of the steps a rollout evaluates and how many steps each stands for (T',).

    The evaluated steps are every ``stride``-th and always the last; the counts sum to ``num_steps``.
    """
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    index = torch.arange(stride - 1, num_steps, stride)
    if len(index) == 0 or int(index[-1]) != num_steps - 1:
        index = torch.cat([index, torch.tensor([num_steps - 1])])
    return index, torch.diff(index, prepend=torch.tensor([-1]))


CLEARANCE_EXACT_WITHIN = 0.05
"""Robot-object distances are exact up to this (m); beyond it only a lower bound (the collision cost needs the sign)."""


class Dynamics(Protocol):
    """A rollout model: predicts rollouts of input sequences from a state."""

    def rollout(self, state: State, inputs: torch.Tensor, step_s: float, interacting: bool) -> Rollout:
        """Predict input sequences (K, T, n_u) from ``state``; ``interacting`` enables object motion.

        ``interacting`` also leaves out the clearance: that mode has no collision cost.
        """
        ...


class ObjectGeometry:
    """Torch view of an :class:`ObjectModel`: signed distances to its base and (moved) movable part."""

    def __init__(self, model: ObjectModel, dtype=torch.float32):
        spec = model.spec
        self.joint_type = spec.joint.type
        self.lower, self.upper = spec.joint.limits
        self.axis = torch.tensor(spec.joint.axis, dtype=dtype)
        self.origin = torch.tensor(spec.joint.origin, dtype=dtype)
        a = spec.joint.axis
        hat = torch.tensor([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]], dtype=dtype)
        self._rodrigues = (torch.eye(3, dtype=dtype), hat, hat @ hat)
        self.world_axis = torch.tensor(model.axis, dtype=dtype)
        self.world_origin = torch.tensor(model.origin, dtype=dtype)
        inverse = np.linalg.inv(model.pose)
        self.world_rotation = torch.tensor(inverse[:3, :3], dtype=dtype)
        self.world_offset = torch.tensor(inverse[:3, 3], dtype=dtype)
        self.base = [PrimitiveSet.from_primitives(spec.base_parts, kind, dtype) for kind in ("box", "cylinder")]
        movable = spec.movable_parts + spec.handle_parts
        self.movable = [PrimitiveSet.from_primitives(movable, kind, dtype) for kind in ("box", "cylinder")]
        # a box around the base (object frame) and one around the movable part (its closed placement): a
        # point's gaps to them bound its distance from below, and only points near a box need its primitives
        self.boxes = []
        for parts in (spec.base_parts, movable):
            lower, upper = bounds(parts)
            self.boxes.append((torch.tensor((upper + lower) / 2, dtype=dtype),
                               torch.tensor((upper - lower) / 2, dtype=dtype)))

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
        """World-frame points (..., 3) expressed in the object frame."""
        return points @ self.world_rotation.T + self.world_offset

    def closed_part_transform(self, value: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(rotation (..., 3, 3), offset (..., 3)) taking object-frame points into the movable part's closed placement.

        The transform is x' = rotation x + offset, with the part at joint value (...).
        """
        eye, hat, hat_squared = self._rodrigues
        if self.joint_type == "prismatic":
            return eye.expand(*value.shape, 3, 3), -value[..., None] * self.axis
        c, s = torch.cos(value)[..., None, None], torch.sin(value)[..., None, None]
        rotation = eye - s * hat + (1 - c) * hat_squared  # Rodrigues for the angle -value
        return rotation, self.origin - rotation @ self.origin

    def to_closed_part(self, object_points: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """Object-frame points (..., P, 3) expressed in the movable part's closed placement at joint value (...)."""
        rotation, offset = self.closed_part_transform(value)
        return torch.einsum("...ij,...pj->...pi", rotation, object_points) + offset[..., None, :]

    def movable_distance(self, object_points: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """Signed distance (..., P) of object-frame points to the movable part at joint value (...)."""
        return min_signed_distance(self.movable, self.to_closed_part(object_points, value))

    def base_distance(self, object_points: torch.Tensor) -> torch.Tensor:
        """Signed distance (..., P) of object-frame points (..., P, 3) to the base."""
        return min_signed_distance(self.base, object_points)

    @staticmethod
    def _gap(points: torch.Tensor, box) -> torch.Tensor:
        """Largest per-axis gap (...) from points (..., 3) to ``box`` (centre, half size) (negative inside).

        It is a lower bound on the distance to anything in the box, as cheap as a distance gets.
        """
        centre, half_size = box
        return ((points - centre).abs() - half_size).amax(-1)

    def box_gap(self, object_points: torch.Tensor, closed_points: torch.Tensor) -> torch.Tensor:
        """A lower bound (...) on the distance of points to the object.

        It is the smaller gap to the base's box, of the points (..., 3) in the object frame, and to the movable
        part's box, of the same points (..., 3) in the part's closed placement (:meth:`closed_part_transform`).
        """
        base_box, movable_box = self.boxes
        return torch.minimum(self._gap(object_points, base_box), self._gap(closed_points, movable_box))

    def distance_in_frames(self, object_points: torch.Tensor, closed_points: torch.Tensor,
                           exact_within) -> torch.Tensor:
        """Signed distance (..., P) to the whole object of points given in two frames.

        The points are given in the object frame (..., P, 3) and in the movable part's closed placement
        (:meth:`to_closed_part`).

        Exact where the point is within ``exact_within`` (m, a float or (P,)) of the box
        around the base or around the movable part; elsewhere the gap to that box, a
        lower bound that already exceeds ``exact_within``: most of the robot then skips
        the per-primitive work.
        """
        base_box, movable_box = self.boxes
        parts = []
        for points, box, primitives in ((object_points, base_box, self.base),
                                        (closed_points, movable_box, self.movable)):
            coarse = self._gap(points, box)
            near = coarse < exact_within
            if bool(near.any()):
                coarse = coarse.masked_scatter(near, min_signed_distance(primitives, points[near]))
            parts.append(coarse)
        return torch.minimum(*parts)


class KinematicDynamics:
    """The default rollout model (see the module docstring).

    Args:
        robot: the robot model.
        object_model: the object snapshot (geometry and pose; the joint value comes with each state).
        cost_stride: evaluate kinematics, contacts and costs every this many steps (see the module docstring).
        push_iterations: distance evaluations per evaluated step that resolve finger penetration (the first
            carries the part along with the finger, each further one is a secant step).
        use_native: run the clearance and the push in the native kernels (``policies.native``) where they
            build and the robot model is float32; False: always the torch code here.
    """

    def __init__(self, robot: RobotModel, object_model: ObjectModel, cost_stride: int = 4,
                 push_iterations: int = 3, use_native: bool = True):
        self.robot = robot
        self.object = ObjectGeometry(object_model, robot.dtype)
        self.cost_stride = cost_stride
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
        self.finger_radius = float(robot.spheres.radii[rod].max())
        # per link: its spheres, the radius of a ball about the link origin that holds them all, and whether
        # the floor stops it; a link whose ball is far from object and floor skips the per-sphere work
        self._sphere_links = [(link, local, radii, float((local.norm(dim=-1) + radii).max()), link >= first_above_base)
                              for link, local, radii in robot.sphere_groups]
        self._native = native.library() if use_native and robot.dtype == torch.float32 else None
        if self._native is not None:
            self._pack_native()

    def _pack_native(self) -> None:
        """The constant inputs of the native kernels, as contiguous float32 / int32 tensors."""
        geometry, f32 = self.object, torch.float32
        self._native_base = native.pack_primitives(geometry.base)
        self._native_movable = native.pack_primitives(geometry.movable)
        self._native_boxes = torch.cat([torch.cat(box) for box in geometry.boxes]).to(f32).reshape(2, 6).contiguous()
        self._native_links = torch.tensor([link for link, *_ in self._sphere_links], dtype=torch.int32)
        self._native_spheres = (
            torch.cat([torch.full((len(radii),), i, dtype=torch.int32)
                       for i, (_, _, radii, _, _) in enumerate(self._sphere_links)]),
            torch.cat([local for _, local, _, _, _ in self._sphere_links]).to(f32).contiguous(),
            torch.cat([radii for _, _, radii, _, _ in self._sphere_links]).to(f32).contiguous(),
        )
        self._native_balls = torch.tensor([ball for *_, ball, _ in self._sphere_links], dtype=f32)
        self._native_floor = torch.tensor([on_floor for *_, on_floor in self._sphere_links], dtype=torch.int32)
        self._native_joint = (geometry.axis.to(f32).contiguous(), geometry.origin.to(f32).contiguous())
        chain, robot = self.robot.chain, self.robot
        self._native_world = tuple(x.to(f32).contiguous() for x in (geometry.world_rotation, geometry.world_offset,
                                                                     geometry.world_axis, geometry.world_origin))
        self._native_finger = self._finger_local.to(f32).contiguous()
        self._native_acceleration = (None if robot.acceleration_limit is None
                                     else robot.acceleration_limit.to(f32).contiguous())
        ptr = native.pointer
        world_rotation, world_offset, world_axis, world_origin = self._native_world
        spheres = self._native_spheres
        self._native_scene = (
            [len(chain.joints), *map(ptr, chain._native_chain), robot.ee_index,
             -1 if robot.shoulder_index is None else robot.shoulder_index,
             len(self._native_links), ptr(self._native_links), ptr(self._native_balls), ptr(self._native_floor),
             len(spheres[2]), *map(ptr, spheres), ptr(self._native_boxes), ptr(self._native_base),
             len(self._native_base), ptr(self._native_movable), len(self._native_movable), ptr(world_rotation),
             ptr(world_offset), int(geometry.joint_type == "revolute"), *map(ptr, self._native_joint),
             float(geometry.lower), float(geometry.upper), ptr(world_axis), ptr(world_origin)],
            [self._finger_link, len(self._native_finger), ptr(self._native_finger), self.finger_radius,
             self.push_iterations],
        )
        self._native_steps: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}

    def fused_cost(self, state: State, inputs: torch.Tensor, step_s: float, interacting: bool, cost,
                   reference: Reference) -> torch.Tensor | None:
        """Costs (K,) of input sequences (K, T, n) in one native call, or None where that call does not apply.

        The costs are ``cost(rollout, reference')`` of :meth:`rollout`, where ``reference'`` is ``reference`` while
        reaching and, while interacting, its pose carried with the part to each step's predicted joint value (as
        :class:`~policies.policy.MPPIPolicy` asks). It applies with the native kernels built, float32 inputs without
        gradients, a :func:`~policies.costs.mode_cost` cost of the matching mode (its own joint limits are used),
        one (4, 4) reference pose, and a robot of at most ``native.MAX_INTEGRATED_JOINTS`` joints.
        """
        if (self._native is None or inputs.dtype != torch.float32 or inputs.requires_grad
                or reference.pose.shape != (4, 4)):
            return None
        packed = mode_cost_parameters(cost, reference.object_target)
        if packed is None or packed[0] != (INTERACTING if interacting else REACHING):
            return None
        if self.robot.n > native.MAX_INTEGRATED_JOINTS:
            return None
        _, parameters, limits = packed
        steps = inputs.shape[1]
        if steps not in self._native_steps:
            index, weight = evaluated_steps(steps, self.cost_stride)
            self._native_steps[steps] = (index.to(torch.int32), weight.to(torch.float32))
        base = None if self.robot.base_index is None else self.robot.base_index[0]
        return native.rollout_cost(self._native, self._native_scene, state.q, state.qd, inputs, step_s,
                                   self._native_acceleration, base, self._native_steps[steps], state.object_q,
                                   interacting, reference.pose, parameters, limits.lower, limits.upper)

    def push(self, finger_points: torch.Tensor, finger_motion: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """Joint values (K,) after the finger pushes the part from ``value`` (K,).

        ``finger_points`` (K, P, 3) are the finger's sphere centres (object frame) now,
        ``finger_motion`` (K, 3) their displacement over the last step. A penetrated
        part gives way in the direction the finger pushes it (the sign of the finger's
        motion along the part's surface velocity at the contact). It first follows the
        finger, by the finger's motion along that velocity but at most the penetration
        (so a finger that keeps pushing, or pulls on a hook, carries the part along
        and never sinks into it), then secant steps on the depth resolve what is left.
        """
        step = 1e-2 if self.object.joint_type == "revolute" else 3e-3
        depth, contact = (self.finger_radius - self.object.movable_distance(finger_points, value)).max(-1)
        if not bool((depth > 0).any()):
            return value
        point = finger_points[torch.arange(len(value)), contact]
        if self.object.joint_type == "revolute":
            surface_velocity = torch.cross(self.object.axis.expand_as(point), point - self.object.origin, dim=-1)
        else:
            surface_velocity = self.object.axis.expand_as(point)
        along = (finger_motion * surface_velocity).sum(-1)
        direction = torch.where(along == 0, torch.ones_like(along), torch.sign(along))
        speed = surface_velocity.norm(dim=-1).clamp_min(1e-6)  # contact motion per unit joint value
        carry = torch.minimum(along.abs() / speed, depth.clamp_min(0.0)) / speed
        value = torch.where(depth > 0, value + direction * carry, value).clamp(self.object.lower, self.object.upper)
        K = len(value)
        both_points = torch.cat([finger_points, finger_points])
        for _ in range(self.push_iterations - 1):
            # the depth at the value and a small step further, in one call
            distance = self.object.movable_distance(both_points, torch.cat([value, value + direction * step]))
            depth, moved = (self.finger_radius - distance).max(-1).values.split(K)
            if not bool((depth > 0).any()):
                break
            slope = (depth - moved).clamp_min(1e-3) / step
            move = (depth.clamp_min(0.0) / slope).clamp_max(0.25)
            value = torch.where(depth > 0, value + direction * move, value).clamp(self.object.lower, self.object.upper)
        return value

    def rollout(self, state: State, inputs: torch.Tensor, step_s: float, interacting: bool) -> Rollout:
        """Predict input sequences (K, T, n_u) from ``state`` at the evaluated steps (see the module docstring)."""
        K, T, _ = inputs.shape
        index, weight = evaluated_steps(T, self.cost_stride)
        q = self.robot.integrate(state.q.to(inputs.dtype), inputs, step_s, state.qd)[:, index]
        frames = self.robot.chain.frames(q)
        value = torch.full((K,), float(state.object_q), dtype=inputs.dtype)
        object_q = value.expand(len(index), K).T.clone()
        if interacting:
            finger = self.object.to_object_frame(link_points(frames, self._finger_link,
                                                             self._finger_local))  # (K, T', P, 3)
            start_frames = self.robot.chain.frames(state.q.to(inputs.dtype))
            start = self.object.to_object_frame(link_points(start_frames, self._finger_link, self._finger_local))
            motion = torch.diff(finger.mean(-2), dim=1, prepend=start.mean(-2).expand(K, 1, 3))  # (K, T', 3)
            if self._native is not None:
                object_q = self._native_push(finger, motion, value).to(inputs.dtype)
            else:
                values = []
                for t in range(len(index)):
                    value = self.push(finger[:, t], motion[:, t], value)
                    values.append(value)
                object_q = torch.stack(values, dim=1)
        return Rollout(q=q, ee_pose=self.robot.ee_pose(frames), object_q=object_q,
                       clearance=None if interacting else self.frame_clearance(frames, object_q, exact_within=0.0),
                       reach=self.robot.reach(frames), step_weight=weight.to(inputs.dtype))

    def _native_push(self, finger: torch.Tensor, motion: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        """:meth:`push` along all evaluated steps in the native kernel.

        Finger points (K, T', P, 3), their motions (K, T', 3), start values (K,) -> joint values (K, T').
        """
        axis, origin = self._native_joint
        box = self._native_boxes[1]
        return native.push(self._native, finger, motion, value, revolute=self.object.joint_type == "revolute",
                           axis=axis, origin=origin, lower=self.object.lower, upper=self.object.upper,
                           finger_radius=self.finger_radius, iterations=self.push_iterations,
                           movable=self._native_movable, box=box)

    def frame_clearance(self, frames, object_q: torch.Tensor,
                        exact_within: float = CLEARANCE_EXACT_WITHIN) -> torch.Tensor:
        """Clearance (...) from chain frames (``KinematicChain.frames`` of (...) joint values) and object values.

        The object values are broadcast to (...). The clearance is exact below ``exact_within`` (m), elsewhere a
        lower bound of at least that.

        Rollouts ask for exact values below 0 only: the collision cost needs no more, and
        far fewer spheres need their exact distance.
        """
        geometry = self.object
        to_object = geometry.world_rotation, geometry.world_offset
        # world -> the movable part's closed placement, per joint value: links are moved there, not points
        closed_rotation, closed_offset = geometry.closed_part_transform(object_q)
        to_closed = (closed_rotation @ to_object[0], (closed_rotation @ to_object[1]) + closed_offset)
        if self._native is not None:
            batch = frames[0][1].shape[:-1]
            poses = frames.poses if isinstance(frames, NativeFrames) else torch.stack(
                [link_pose(frames, link) for link in range(len(frames))], dim=-3)
            closed = [part.expand(*batch, *part.shape[object_q.dim():]).reshape(-1, *part.shape[object_q.dim():])
                      for part in to_closed]
            value = native.clearance(
                self._native, poses.reshape(-1, *poses.shape[-3:]), self._native_links,
                to_object[0].float().contiguous(), to_object[1].float().contiguous(), *closed, self._native_balls,
                self._native_floor, *self._native_spheres, self._native_boxes, self._native_base,
                self._native_movable, exact_within)
            return value.reshape(batch).to(frames[0][1].dtype)
        near = exact_within
        clearance = None
        for link, local, radii, ball, on_floor in self._sphere_links:
            columns, position = frames[link]
            # lower bounds for every sphere of the link, from its origin and ball alone
            origins = [torch.einsum("...ij,...j->...i", r, position) + t for r, t in (to_object, to_closed)]
            bound = geometry.box_gap(*origins) - ball
            floor_bound = position[..., 2] - ball
            needed = bool((bound < near).any()) or (on_floor and bool((floor_bound < near).any()))
            if needed:
                # the finger counts too: while reaching, a finger that sweeps through the part would push it
                centres = [link_points(frames, link, local, r, t) for r, t in (to_object, to_closed)]
                bound = (geometry.distance_in_frames(*centres, near + radii) - radii).min(-1).values
                if on_floor:
                    row = torch.stack([column[..., 2] for column in columns], dim=-1)  # world z of the link axes
                    height = position[..., 2:3] + torch.einsum("...j,pj->...p", row, local)
                    floor_bound = (height - radii).min(-1).values
            if on_floor:
                bound = torch.minimum(bound, floor_bound)
            clearance = bound if clearance is None else torch.minimum(clearance, bound)
        return clearance

    def clearance(self, q: torch.Tensor, object_q: torch.Tensor | float) -> torch.Tensor:
        """Smallest robot-object (and floor) distance (...) (m) at joint values ``q`` (..., n).

        The object values are ``object_q`` (...); the distance is exact below ``CLEARANCE_EXACT_WITHIN``, a lower
        bound above.
        """
        return self.frame_clearance(self.robot.chain.frames(q), torch.as_tensor(object_q, dtype=q.dtype))
